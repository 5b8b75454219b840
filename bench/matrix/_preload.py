"""Imported once by the fork server, so that every forked cell starts with the common modules loaded
(NumPy, SciPy, the formulations, the checker) and with the package versions and source hash already
computed. No solver library is loaded here: each cell imports its own solver, in its own process."""

from __future__ import annotations

import importlib

for _name in (
    "numpy",
    "scipy.sparse",
    "uavbench.solve",
    "uavbench.normalisation",
    "uavbench.instances.fileformat",
    "uavbench.instances.generate",
    "uavbench.formulations.solvers.base",
    "uavbench.matrix.worker",
):
    try:
        importlib.import_module(_name)
    except Exception:  # a module under construction elsewhere must not stop the fork server
        pass

try:
    from uavbench.formulations import FORMULATION_PATHS

    for _path in FORMULATION_PATHS.values():
        try:
            importlib.import_module(_path.split(":")[0])
        except Exception:  # reported by the cell that uses it
            pass
except Exception:
    pass

try:
    from uavbench.matrix import sysinfo

    sysinfo.package_versions()
    sysinfo.source_hash()
    sysinfo.cpu_model()
except Exception:
    pass
