"""Where a certified front's hv gap comes from: bound slack (the lower boundary below the upper
set's own convex hull) plus the upper set's convexity floor (its hull against its staircase), and,
where the record has them, each half-plane's slack against the upper set. Usage:
python decompose.py RECORD.json|RECORD.jsonl (a line of front_figures.py --part certified, or the
diagnostic JSON here)."""

import json
import sys

import numpy as np

from uavbench.formulations.pareto_certified import hv_lower, hv_upper, lower_convex_hull


def main() -> None:
    text = open(sys.argv[1]).read().strip()
    records = [json.loads(line) for line in text.splitlines()] if sys.argv[1].endswith(".jsonl") else [json.loads(text)]
    for r in records:
        k = r["K"]
        U = np.array(r["front"])
        pts = sorted(map(tuple, U))
        ext = r.get("extremes") or {"e_min": pts[0][0], "a_max": pts[0][1], "e_max": pts[-1][0], "a_min": pts[-1][1]}
        hu, hl = hv_upper(U, ext), hv_lower(r["lower_bound_set"], ext)
        hh = hv_lower(lower_convex_hull(pts), ext)
        print(
            f"K={k} seed={r['seed']} points={len(U)} gap {(hl - hu) / hl:.4f} = bound slack {(hl - hh) / hl:.4f}"
            f" + convexity floor of the upper set {(hh - hu) / hl:.4f}"
        )
        if r.get("halfplanes"):
            rows = sorted(
                (
                    wa / we if we else np.inf,
                    (min(we * e + wa * a * k for e, a in U) - b) / min(we * e + wa * a * k for e, a in U),
                )
                for we, wa, b in r["halfplanes"]
            )
            print("  per weight (w_A/w_E: relative slack):", " ".join(f"{x:.3g}:{y:.4f}" for x, y in rows if y > 1e-4))


if __name__ == "__main__":
    main()
