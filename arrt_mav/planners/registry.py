"""Planners by name. Each planner module registers itself when imported; the OMPL peers' module
(which loads OMPL, tens of MB) only when one of them is asked for, so planning with our own
planners never loads it."""

from __future__ import annotations

import importlib
import importlib.util

from arrt_mav.planners.base import Planner, PlannerFactory

_FACTORIES: dict[str, PlannerFactory] = {}

# Modules that call register() when imported. Optional ones (OMPL) may fail to import; they are
# imported only for the names they register (tests/planners/test_ompl_peers.py checks the list).
_PLANNER_MODULES = (
    "arrt_mav.planners.adapted_rrt",
    "arrt_mav.planners.waypoint_meta",
    "arrt_mav.planners.rrt_family",
    "arrt_mav.planners.visibility",
)
_OPTIONAL_MODULES = {
    "arrt_mav.planners.ompl_peers": ("ompl", ("ompl-rrtconnect", "ompl-rrtstar", "ompl-informed-rrtstar", "ompl-bitstar")),
}
_loaded = False


class UnknownPlannerError(KeyError):
    def __init__(self, name: str, known: list[str]) -> None:
        super().__init__(name)
        self.name = name
        self.known = known

    def __str__(self) -> str:
        return f"unknown algorithm {self.name!r}; choose one of: {', '.join(self.known)}"


def register(name: str, factory: PlannerFactory) -> None:
    _FACTORIES[name] = factory


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _PLANNER_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:  # a real import error inside the module
                raise


def _optional_names() -> list[str]:
    """The optional planners whose package is installed (found without importing it)."""
    return [name for package, names in _OPTIONAL_MODULES.values() if importlib.util.find_spec(package) is not None
            for name in names]


def _load_optional(name: str) -> None:
    for module, (_package, names) in _OPTIONAL_MODULES.items():
        if name in names and name not in _FACTORIES:
            try:
                importlib.import_module(module)
            except ImportError:
                pass


def available() -> list[str]:
    _load()
    return sorted({*_FACTORIES, *_optional_names()})


def get(name: str) -> Planner:
    _load()
    _load_optional(name)
    if name not in _FACTORIES:
        raise UnknownPlannerError(name, available())
    return _FACTORIES[name]()
