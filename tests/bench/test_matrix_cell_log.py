"""A matrix cell's stored log keeps what its solver printed (the CLI captures it, a cell does not):
real worker processes through the real runner."""

from __future__ import annotations

from uavbench.matrix.config import parse_config
from uavbench.matrix.runner import RunOptions, run_matrix

CONFIG = """
name = "cell-log"
time_limit_s = 30
lambdas = [0.5]
formulations = ["flow-strong", "benders-bc"]
solvers = ["highs", "mathopt-scip"]

[[instances]]
name = "tiny"
sensors = 4
seeds = [1]
"""


def test_solved_cells_store_the_solver_output_in_their_log(tmp_path):
    cfg = parse_config(CONFIG, "cell-log.toml", tmp_path)
    report = run_matrix(cfg, tmp_path / "log.sqlite", RunOptions(jobs=2, progress=False, revision="cell-log-test"))
    by_route = {(r["formulation"], r["solver"]): r for r in report.rows}
    assert by_route[("flow-strong", "highs")]["status"] == "optimal"
    # MathOpt's SCIP prints two ERROR lines on every solve with a callback (the CLI hides them)
    lazy = by_route[("benders-bc", "mathopt-scip")]
    assert lazy["status"] == "optimal" and "SCIPcatchEvent" in (lazy["log_tail"] or "")
