"""Where the tests find the authors' reference cases: the copies in ``tests/data/reference``."""

from __future__ import annotations

from pathlib import Path

REFERENCE_DIR = Path(__file__).resolve().parent / "data" / "reference"
#: the authors' K = 8 Benders case (T_coef.dat, E_coef.dat)
BENDERS_CASE = REFERENCE_DIR / "BDforUavPath"
#: the authors' one-pass SCA case (.mat files)
SCA_CASE = REFERENCE_DIR / "AoIEnergyUAVTraOpt"
