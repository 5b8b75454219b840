"""Print the gated figures: every spec's committed work counts, values and timing minimum.

python -m uavbench.perf.show [--markdown]
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from uavbench.perf.registry import SPECS
from uavbench.perf.workcounts import TIMINGS_PATH, WORKCOUNTS_PATH, load_baseline


def rows() -> list[tuple[str, str, str, str]]:
    counts = load_baseline(WORKCOUNTS_PATH)["specs"]
    assert isinstance(counts, dict)
    timings: dict[str, Any] = json.loads(TIMINGS_PATH.read_text(encoding="utf-8")) if TIMINGS_PATH.is_file() else {}
    minima = {b["param"]: b["stats"]["min"] for b in timings.get("benchmarks", [])}
    out = []
    for spec in SPECS:
        entry = counts.get(spec.name, {})
        work = ", ".join(f"{k} {v}" for k, v in entry.get("counts", {}).items()) or "-"
        values = ", ".join(f"{k} {v:.10g}" for k, v in entry.get("values", {}).items())
        status = entry.get("status", "no baseline")
        timing = f"{minima[spec.name]:.4g}" if spec.name in minima else "-"
        out.append((spec.name, f"{status}; {work}", values or "-", timing))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavbench.perf.show", description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", action="store_true", help="a markdown table")
    args = ap.parse_args(argv)
    table = rows()
    if args.markdown:
        print("| spec | status; work counts (exact) | values (1e-7 rel.) | timing min (reference units) |")
        print("|---|---|---|---|")
        for r in table:
            print("| " + " | ".join(r) + " |")
    else:
        for name, work, values, timing in table:
            print(f"{name:36s} {timing:>9s}  {work}  [{values}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
