"""The paper-reproduction script end to end on small settings, and the ``paper`` instance preset."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from uavbench.instances.fileformat import load
from uavbench.instances.generate import generate, paper_instance
from uavbench.paper_figures import mode_ratios, serving_modes


def test_paper_preset_is_the_corner_depot_generator(tmp_path):
    inst = paper_instance(7, seed=4)
    assert inst.name == "paper-K7-s4"
    assert np.allclose(inst.layout.depot_xy, [0.0, 0.0])
    assert inst.content_hash() == generate(7, seed=4, depot="corner").content_hash()
    path = tmp_path / "p.json"
    proc = subprocess.run(
        [sys.executable, "-m", "uavbench", "generate", "-K", "7", "--seed", "4", "--preset", "paper", "-o", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert load(path).content_hash() == inst.content_hash()


def test_serving_modes_are_ordered_as_the_paper_says():
    modes = serving_modes(paper_instance(7, seed=1))
    r = mode_ratios(modes)
    assert r["hamiltonian_vs_tsp_aoi_pct"] <= 1e-9 and r["hamiltonian_vs_tsp_energy_pct"] >= -1e-9
    assert r["multi_vs_hamiltonian_aoi_pct"] < 0 < r["multi_vs_hamiltonian_energy_pct"]
    assert len(modes["tsp"]["trips"]) == len(modes["hamiltonian"]["trips"]) == 1


def test_script_writes_every_output(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavbench.paper_figures",
            "--out",
            str(tmp_path),
            "--fig3-k",
            "6",
            "--fig4-k",
            "5:6",
            "--fig4-seeds",
            "2",
            "--comparison-seeds",
            "2",
            "--closing-note",
            "--closing-k",
            "6",
            "--closing-seeds",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    for name in (
        "fig3_fronts.png",
        "fig4_modes.png",
        "fig4_modes.md",
        "comparison.md",
        "closing_note.md",
        "summary.md",
    ):
        assert (tmp_path / name).stat().st_size > 100, name
    panels = json.loads((tmp_path / "fig3_fronts.json").read_text())
    assert [p["speed"] for p in panels] == ["ME", "MR", "MAX"]
    for p in panels:  # the weighted sum never finds more than the exact front
        assert p["quality"]["recovered"] == p["quality"]["points"] <= p["quality"]["exact_points"]
    assert "every exact method found the same front" in (tmp_path / "closing_note.md").read_text()
