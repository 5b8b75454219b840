"""The matrix task schema: every task kind survives the trips it makes (JSON to a forked or spawned
worker, pickle to a Dask worker) unchanged, and a task of another schema version, kind or field is
refused in one line, by the real worker process too."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import pytest

from uavbench.matrix.tasks import (
    TASK_VERSION,
    CellTask,
    FrontTask,
    Launch,
    PrepareTask,
    ProbeTask,
    RefineRoute,
    TaskSchemaError,
    task_from_dict,
)

INSTANCE = {"name": "tiny", "num_sensors": 1}  # the schema carries the instance's JSON object as it is

TASKS = [
    ProbeTask(conic_solvers=("clarabel", "ecos"), extra_solvers={"x": "pkg.mod:Adapter"}),
    PrepareTask(
        instance=INSTANCE,
        instance_hash="abc",
        instance_name="tiny",
        need_normalisation=True,
        normalisation_solver="highs",
        time_limit_s=5.0,
        threads=2,
        routes={"flow": ["highs", "scip"]},
        solvers=("highs", "scip"),
    ),
    CellTask(instance=INSTANCE, instance_hash="abc", formulation="dp", solver="none", weights_ab=(1.0, 30.0)),
    CellTask(
        instance=INSTANCE,
        instance_hash="abc",
        formulation="sca",
        solver="clarabel",
        lam=0.5,
        normalisation={"e_min": 1.0, "e_max": 2.0, "a_min": 3.0, "a_max": 4.0},
        time_limit_s=60.0,
        refine=RefineRoute(route="flow", route_solver="highs", solver="clarabel"),
        launch=Launch(hard_limit_s=70.0, memory_mb=4096, isolation="fork"),
    ),
    FrontTask(
        instance=INSTANCE,
        instance_hash="abc",
        method="exact",
        solver="highs",
        time_limit_s=30.0,
        lambda_step=0.05,
        launch=Launch(hard_limit_s=40.0, memory_mb=None, isolation="spawn", parent_pid=7),
    ),
]


@pytest.mark.parametrize("task", TASKS, ids=lambda t: t.kind)
def test_every_task_kind_round_trips_through_json_and_pickle(task):
    data = json.loads(json.dumps(task.to_dict()))
    assert data["kind"] == task.kind and data["version"] == TASK_VERSION
    assert task_from_dict(data) == task
    assert pickle.loads(pickle.dumps(task)) == task


def test_a_task_of_another_schema_version_is_refused_in_one_line():
    data = TASKS[2].to_dict()
    for version in (TASK_VERSION + 1, None):
        with pytest.raises(TaskSchemaError) as err:
            task_from_dict(dict(data, version=version))
        message = str(err.value)
        assert "\n" not in message and f"version {version!r}" in message and f"reads version {TASK_VERSION}" in message
    with pytest.raises(TaskSchemaError, match="unknown matrix task kind 'solve'"):
        task_from_dict(dict(data, kind="solve"))
    with pytest.raises(TaskSchemaError, match="unknown field\\(s\\): colour"):
        task_from_dict(dict(data, colour="blue"))
    with pytest.raises(TaskSchemaError, match="formulation"):
        task_from_dict({k: v for k, v in data.items() if k != "formulation"})


def test_the_worker_answers_a_foreign_task_with_one_error_line(tmp_path):
    task_path, result_path = tmp_path / "task.json", tmp_path / "result.json"
    task_path.write_text(json.dumps(dict(TASKS[0].to_dict(), version=TASK_VERSION + 1)))
    done = subprocess.run(
        [sys.executable, "-m", "uavbench.matrix.worker", str(task_path), str(result_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    answer = json.loads(result_path.read_text())
    assert answer["status"] == "error" and "schema version" in answer["message"]
    assert "\n" not in answer["message"] and "traceback" not in answer
