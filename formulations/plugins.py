"""Solvers and formulations added by other installed packages, through entry points.

A package declares ``[project.entry-points."uavbench.solvers"]`` (or ``"uavbench.formulations"``)
with ``name = "module:Class"``, the same form as the built-in registries' paths. Only the metadata is
read, and only when a registry is asked for its names or for a name it does not hold itself: a
plugin's module is imported when its solver or formulation is first used, so a broken plugin never
breaks the import of the CLI, and its failure is told in one line by the registry that loads it.
A built-in name always wins over a plugin of the same name.
"""

from __future__ import annotations

import importlib
import importlib.metadata

SOLVER_GROUP = "uavbench.solvers"
FORMULATION_GROUP = "uavbench.formulations"


def plugin_paths(group: str) -> dict[str, str]:
    """name -> "module:attr" of every installed entry point of ``group`` (first distribution wins)."""
    paths: dict[str, str] = {}
    try:
        entry_points = importlib.metadata.entry_points(group=group)
    except Exception:  # unreadable metadata of some distribution: no plugins rather than no CLI
        return paths
    for entry in entry_points:
        paths.setdefault(entry.name, entry.value)
    return paths


class PluginError(ImportError):
    """A plugin's entry point names something that cannot be loaded; the message is one line."""


def load_plugin(group: str, name: str, path: str) -> object:
    """The object ``path`` ("module:attr") names; any failure becomes one :class:`PluginError` line."""
    module_name, _, attr = path.partition(":")
    try:
        target: object = importlib.import_module(module_name)
        for part in attr.split(".") if attr else []:
            target = getattr(target, part)
    except Exception as exc:  # a third party's code: whatever it raises is a load failure
        text = f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
        raise PluginError(f"plugin {name!r} ({group} = {path!r}) failed to load: {text}") from None
    return target
