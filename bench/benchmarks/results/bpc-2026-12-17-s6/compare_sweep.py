"""bpc's K = 30 sweep beside position-bc's (auto's) session-5 sweep, per lambda, by CPU s.

python compare_sweep.py ../energy-end-2026-12-17-s5/sweep_final.jsonl sweep30-bpc-core0-4e82dde*.jsonl
"""

import json
import statistics
import sys


def rows_of(path: str) -> list[dict]:
    with open(path) as fh:
        return [json.loads(line) for line in fh]


other = {(r["layout"], r["seed"], r["lam"]): r for r in rows_of(sys.argv[1]) if r.get("section") == "sweep"}
by_lambda: dict[float, list[tuple[bool, float, bool, float]]] = {}
for path in sys.argv[2:]:
    for r in rows_of(path):
        if r.get("section") != "sweep":
            continue
        p = other[(r["layout"], r["seed"], r["lam"])]
        by_lambda.setdefault(r["lam"], []).append(
            (r["status"] == "optimal", r["cpu_s"], p["status"] == "optimal", p["cpu_s"])
        )
print("| lambda | bpc proven <= 60 s | bpc median CPU s | position-bc proven | position-bc median CPU s | bpc faster |")
print("|---|---|---|---|---|---|")
for lam, cases in sorted(by_lambda.items()):
    n = len(cases)
    bpc_ok = sum(ok for ok, _c, _o, _d in cases)
    other_ok = sum(o for _ok, _c, o, _d in cases)
    faster = sum(1 for ok, c, o, d in cases if ok and (not o or c < d))
    bpc_cpu = statistics.median(c for _ok, c, _o, _d in cases)
    other_cpu = statistics.median(d for _ok, _c, _o, d in cases)
    print(f"| {lam} | {bpc_ok}/{n} | {bpc_cpu:.2f} | {other_ok}/{n} | {other_cpu:.2f} | {faster}/{n} |")
