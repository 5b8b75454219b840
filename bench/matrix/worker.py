"""The process that runs one task of the matrix: ``python -m uavbench.matrix.worker TASK.json RESULT.json``.

Started by :func:`uavbench.matrix.isolation.run_isolated`, one process per task, in a session of its
own. Before anything else it caps its own address space, asks the kernel to kill it if its parent
dies, and starts a watchdog thread that ends its whole process group past the hard deadline or when
the parent is gone (so a runner killed by SIGKILL leaves no solver behind). The answer is written to
RESULT.json atomically (a temporary file renamed into place) and the process then leaves at once with
``os._exit``, so no solver library's teardown can hang it.

Task kinds: ``probe`` (which solvers are installed, what each formulation is), ``prepare`` (one
instance: its normalisation and which routes can take it) and ``cell`` (one solve).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
import traceback
from typing import Any

from uavbench.matrix.tasks import (
    CellTask,
    FrontTask,
    InstanceTask,
    PrepareTask,
    ProbeTask,
    Task,
    TaskSchemaError,
    task_from_dict,
)
from uavbench.status import HAS_ANSWER, Status

_T0 = time.perf_counter()


def _limit_self(task: Task) -> None:
    import resource

    launch = task.launch
    memory_mb = launch.memory_mb if launch is not None else None
    if memory_mb:
        cap = int(memory_mb) * 1024 * 1024
        try:
            resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        except (ValueError, OSError):
            pass
    hard = launch.hard_limit_s if launch is not None else None
    if hard:
        cpu = int(max(1, task.threads) * hard + 30)
        try:
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        except (ValueError, OSError):
            pass
    try:  # Linux: SIGKILL when the thread that started this process ends
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _kill_group() -> None:
    """End this process and, when it leads its own group (as the runner starts it), the group."""
    try:
        if os.getpgid(0) == os.getpid():
            os.killpg(os.getpid(), signal.SIGKILL)
        else:
            os.kill(os.getpid(), signal.SIGKILL)
    finally:
        os._exit(137)


def _watchdog(parent_pid: int | None, hard_limit_s: float | None) -> None:
    if parent_pid is None:
        parent_pid = os.getppid()
    deadline = None if not hard_limit_s else time.monotonic() + hard_limit_s + 2.0
    while True:
        time.sleep(0.2)
        if parent_pid is not None and os.getppid() != parent_pid:
            _kill_group()
        if deadline is not None and time.monotonic() > deadline:
            _kill_group()


def register_extra_solvers(extra: dict[str, str]) -> None:
    """Make test or user adapters known by name: "module:Class" or "/path/file.py:Class"."""
    import importlib.util

    from uavbench.formulations.solvers import SOLVER_PATHS

    for name, path in extra.items():
        module, _, cls = path.rpartition(":")
        if module.endswith(".py"):
            modname = "uavbench_extra_solver_" + "".join(c if c.isalnum() else "_" for c in name)
            if modname not in sys.modules:
                spec = importlib.util.spec_from_file_location(modname, module)
                if spec is None or spec.loader is None:
                    continue
                mod = importlib.util.module_from_spec(spec)
                sys.modules[modname] = mod
                spec.loader.exec_module(mod)
            module = modname
        SOLVER_PATHS[name] = f"{module}:{cls}"


def _instance(task: InstanceTask) -> Any:
    from uavbench.instances.fileformat import instance_from_dict

    instance = instance_from_dict(task.instance, name=task.instance_name)
    expected = task.instance_hash
    if expected and instance.content_hash() != expected:
        raise RuntimeError(
            f"instance {instance.name} arrived with hash {instance.content_hash()[:12]}, expected {expected[:12]}"
        )
    return instance


# --------------------------------------------------------------------------- probe


def probe(task: ProbeTask) -> dict[str, Any]:
    from uavbench.formulations import formulation_names, get_formulation
    from uavbench.formulations.solvers import get_solver, solver_names
    from uavbench.matrix import sysinfo

    forms: dict[str, Any] = {}
    for name in formulation_names():
        try:
            form = get_formulation(name)
        except Exception as exc:  # a formulation module that does not import is reported, not fatal
            forms[name] = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
            continue
        info = form.info
        kind = form.route_kind
        forms[name] = {
            "kind": kind,
            "mode": info.mode,
            "energy_only": bool(info.energy_only),
            "uses_lazy_constraints": bool(getattr(info, "uses_lazy_constraints", False)),
            "needs_solver": kind in ("milp", "decomposition"),
            "description": info.description,
        }
    solvers: dict[str, Any] = {}
    for name in solver_names():
        adapter = get_solver(name)
        availability = adapter.probe()
        solvers[name] = {
            "available": availability.available,
            "version": availability.version,
            "reason": availability.reason,
            "capabilities": sorted(c.value for c in adapter.capabilities),
        }
    conic: dict[str, Any] = {}
    for name in task.conic_solvers:
        try:
            from uavbench.formulations.refinement.conic import conic_solver_info

            conic_info = conic_solver_info(name)
            conic[name] = {"available": conic_info.available, "reason": conic_info.reason}
        except Exception as exc:  # no SCA module, or an unknown conic solver
            conic[name] = {"available": False, "reason": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    return {
        "formulations": forms,
        "solvers": solvers,
        "conic_solvers": conic,
        "machine": sysinfo.machine_info(),
        "packages": sysinfo.package_versions(),
        "code_revision": sysinfo.code_revision(),
    }


# --------------------------------------------------------------------------- prepare


def _formulation_reason(form: Any, adapter: Any, built: Any) -> str | None:
    from uavbench.formulations.base import DecompositionFormulation, MilpFormulation
    from uavbench.formulations.solvers import Capability

    if isinstance(form, MilpFormulation):
        reason: str | None = adapter.can_solve(built.model, lazy=built.separator is not None)
        return reason
    if isinstance(form, DecompositionFormulation):
        own = getattr(form, "can_use", None)
        if callable(own):
            verdict: str | None = own(adapter)
            return verdict
        needed = set(getattr(form, "required_capabilities", ()) or ())
        if getattr(form.info, "uses_lazy_constraints", False):
            needed.add(Capability.LAZY_CONSTRAINTS)
        missing = sorted(Capability(c).value for c in needed if Capability(c) not in adapter.capabilities)
        if missing:
            return f"{adapter.name} lacks {', '.join(missing)}, which {form.info.name} needs"
    return None


def prepare(task: PrepareTask) -> dict[str, Any]:
    """Normalisation of one instance (if any lambda needs it) and which (formulation, solver) pairs
    cannot take it, with the reason."""
    from uavbench.formulations import FormulationError, get_formulation
    from uavbench.formulations.base import MilpFormulation
    from uavbench.formulations.solvers import SolveOptions, get_solver
    from uavbench.instances.evaluation import Weights
    from uavbench.normalisation import compute_normalisation

    instance = _instance(task)
    out: dict[str, Any] = {"normalisation": None, "normalisation_error": None, "applicability": {}, "models": {}}
    if task.need_normalisation:
        try:
            name = task.normalisation_solver
            adapter = get_solver(name) if (name and instance.num_sensors > 12) else None
            options = SolveOptions(time_limit_s=task.time_limit_s, threads=task.threads)
            norm = compute_normalisation(instance, None, adapter, options, task.normalisation_method)
            out["normalisation"] = norm.to_dict()
        except Exception as exc:  # recorded with every lambda cell of this instance
            out["normalisation_error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    adapters: dict[str, Any] = {}
    for solver in task.solvers:
        adapter = get_solver(solver)
        availability = adapter.probe()
        adapters[solver] = adapter if availability.available else availability.reason or "not available"
    for fname, solvers in task.routes.items():
        built = None
        try:
            form = get_formulation(fname)
            if isinstance(form, MilpFormulation):
                t0 = time.perf_counter()
                built = form.build(instance, Weights(1.0, 1.0))
                m = built.model
                out["models"][fname] = {
                    "variables": m.num_vars,
                    "integer": m.num_integer,
                    "rows": m.num_rows,
                    "nonzeros": int(m.matrix.nnz),
                    "lazy": built.separator is not None,
                    "build_s": time.perf_counter() - t0,
                }
        except FormulationError as exc:
            for solver in solvers:
                out["applicability"][f"{fname}|{solver}"] = str(exc)
            continue
        for solver in solvers:
            adapter = adapters.get(solver)
            if isinstance(adapter, str):
                reason: str | None = f"solver {solver} is not available: {adapter}"
            elif adapter is None:
                reason = None
            else:
                try:
                    reason = _formulation_reason(form, adapter, built)
                except Exception as exc:  # a capability check that fails says why
                    reason = f"capability check failed: {type(exc).__name__}: {exc}".splitlines()[0]
            out["applicability"][f"{fname}|{solver}"] = reason
    return out


# --------------------------------------------------------------------------- cell


def _refine_cell(task: CellTask, instance: Any, base: Any) -> dict[str, Any]:
    """SCA refinement of the base route's trips; the refined route is checked independently."""
    from uavbench.formulations.refinement.errors import RefinementError
    from uavbench.formulations.refinement.route import refine_route

    result = base.to_dict()
    refine = task.refine
    assert refine is not None
    base_summary = {
        k: result.get(k)
        for k in (
            "formulation",
            "solver",
            "status",
            "objective",
            "energy_j",
            "avg_aoi_s",
            "solve_time_s",
            "build_time_s",
            "trips",
        )
    }
    result["formulation"] = "sca"
    result["solver"] = refine.solver
    result["extra"] = {"base_route": base_summary}
    result["build_time_s"] = 0.0
    result["bound"] = result["gap"] = result["nodes"] = None
    if base.trips is None or base.status not in HAS_ANSWER:
        result["status"] = Status.ERROR.value
        result["message"] = f"the base route {refine.route} ended {base.status}: {base.message}"
        return result
    if instance.layout is None:
        result["status"] = Status.NOT_APPLICABLE.value
        result["message"] = "SCA refinement needs a physical layout; this instance holds only arc matrices"
        return result
    w = base.weights
    try:
        ref = refine_route(
            instance.layout,
            base.trips,
            w["energy"],
            w["aoi_sum"],
            energy_before_j=base.energy_j,
            avg_aoi_before_s=base.avg_aoi_s,
            objective_constant=w.get("constant", 0.0),
            solver=refine.solver,
        )
    except RefinementError as exc:
        result["status"] = Status.MISMATCH.value
        result["message"] = str(exc)
        return result
    data = ref.to_dict(include_history=True)
    passes = data.pop("passes")
    assert isinstance(passes, list)
    result["trace"] = [
        {
            "sensor": p.get("sensor"),
            "status": p.get("status"),
            "iterations": p.get("iterations"),
            "objective": p.get("objective"),
            "initial_objective": p.get("initial_objective"),
            "history": p.get("history", []),
        }
        for p in passes
    ]
    result["status"] = Status.FEASIBLE.value
    result["objective"] = ref.objective_after
    result["energy_j"] = ref.energy_after_j
    result["avg_aoi_s"] = ref.avg_aoi_after_s
    result["aoi_sum_s"] = ref.avg_aoi_after_s * instance.num_sensors
    result["solve_time_s"] = ref.solve_time_s
    result["build_time_s"] = ref.compile_time_s
    result["message"] = "SCA is a local method: its answer is checked, never proven optimal"
    result["extra"].update({"refinement": {k: v for k, v in data.items() if k != "trips"}})
    return result


def cell(task: CellTask) -> dict[str, Any]:
    from uavbench.errors import UserError
    from uavbench.normalisation import Normalisation
    from uavbench.solve import run_solve

    instance = _instance(task)
    norm = Normalisation(**task.normalisation) if task.normalisation else None
    lam = task.lam
    weights = task.weights_ab or ()
    kwargs: dict[str, Any] = {"lam": lam, "normalisation": norm} if lam is not None else {"weights": tuple(weights)}
    refine = task.refine
    formulation = refine.route if refine else task.formulation
    solver = refine.route_solver if refine else task.solver
    try:
        result = run_solve(
            instance,
            formulation,
            solver if solver not in (None, "none") else None,
            time_limit_s=task.time_limit_s,
            threads=int(task.threads),
            **kwargs,
        )
    except UserError as exc:
        return {"result": None, "status": "error", "message": str(exc)}
    if refine:
        return {"result": _refine_cell(task, instance, result)}
    data = result.to_dict()
    extra = data.get("extra", {})
    if isinstance(extra.get("iterations"), list):  # a method's per-iteration trace (classic Benders)
        data["trace"] = extra.pop("iterations")
    return {"result": data}


# --------------------------------------------------------------------------- main


def _write(path: str, payload: dict[str, Any]) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(payload, fh, default=_jsonable)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _jsonable(value: Any) -> Any:
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:
        pass
    if isinstance(value, (set, tuple)):
        return list(value)
    return repr(value)


def front(task: FrontTask) -> dict[str, Any]:
    from uavbench.matrix.fronts import front_task

    return front_task(task)


def run_task(task: Task) -> dict[str, Any]:
    """The worker's answer to one task (its kind decides what runs)."""
    if isinstance(task, ProbeTask):
        return probe(task)
    if isinstance(task, PrepareTask):
        return prepare(task)
    if isinstance(task, CellTask):
        return cell(task)
    if isinstance(task, FrontTask):
        return front(task)
    raise TaskSchemaError(f"no worker for matrix task kind {task.kind!r}")


def _max_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def forked_entry(task_path: str, result_path: str, log_path: str) -> None:
    """Entry of a worker forked from the fork server: a session of its own (so its whole group can
    be killed), output to the log, then the same as a spawned worker."""
    global _T0
    _T0 = time.perf_counter()
    os.setsid()
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    import faulthandler

    faulthandler.enable(file=sys.stderr, all_threads=True)
    try:
        with open(task_path) as fh:
            threads = str(int(json.load(fh).get("threads", 1)))
    except (OSError, ValueError):
        threads = "1"
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        os.environ[var] = threads
    main([task_path, result_path])


def _answer(task: Task | None, schema_error: str | None) -> dict[str, Any]:
    """Run the task; every failure becomes an answer of its own (``error`` or ``memory``)."""
    if task is None:
        return {"status": "error", "message": schema_error}
    try:
        if task.extra_solvers:
            register_extra_solvers(task.extra_solvers)
        payload = run_task(task)
        payload.setdefault("status", "ok")
        return payload
    except MemoryError:
        return {"status": Status.MEMORY.value, "message": "the task ran out of memory (MemoryError)"}
    except BaseException as exc:  # everything else becomes an 'error' with its traceback tail
        tb = traceback.format_exc()
        return {"status": "error", "message": f"{type(exc).__name__}: {exc}".splitlines()[0], "traceback": tb[-4000:]}


def _add_context(payload: dict[str, Any]) -> None:
    """Where the answer was computed: machine, packages, source revision."""
    try:
        from uavbench.matrix import sysinfo

        payload["machine"] = sysinfo.machine_info()
        payload["packages"] = sysinfo.package_versions()
        payload["code_revision"] = sysinfo.code_revision()
    except Exception:  # never lose a result over its context
        pass


def main(argv: list[str]) -> None:
    from uavbench.formulations.solvers.native_output import set_mode

    set_mode("inherit")  # fd 1 and 2 are the cell's log: solver output is stored there, not captured
    task_path, result_path = argv[0], argv[1]
    with open(task_path) as fh:
        raw = json.load(fh)
    task: Task | None = None
    schema_error = None
    try:
        task = task_from_dict(raw)
    except TaskSchemaError as exc:  # answered at once, in one line
        schema_error = str(exc)
    if task is not None:
        _limit_self(task)
        launch = task.launch
        threading.Thread(
            target=_watchdog,
            args=(launch.parent_pid if launch else None, launch.hard_limit_s if launch else None),
            daemon=True,
        ).start()
    started = time.perf_counter()
    payload = _answer(task, schema_error)
    isolation = task.launch.isolation if task is not None and task.launch is not None else None
    payload["worker_timing"] = {
        "startup_s": started - _T0,
        "task_s": time.perf_counter() - started,
        "max_rss_mb": _max_rss_mb(),
        "isolation": isolation,
    }
    _add_context(payload)
    try:
        _write(result_path, payload)
    except MemoryError:
        _write(result_path, {"status": Status.MEMORY.value, "message": "out of memory while writing the result"})
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1:])
