"""Compile every numba kernel the planners use before the first request or timed search.

numba compiles a kernel the first time it is called with a given set of argument types and
keeps the machine code in its cache (``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the
sources); a later process only loads it (~1 s for all of them). A compile inside a request
would eat its deadline, and inside a timed search would cut the search short, so the daemon
runs the steps of its planner in the worker before ``READY=1``, ``arrt-mav warm`` runs them all
after install, and `plan` runs its planner's before it starts the clock.

Each step solves small problems that reach every compiled path of some planners with the types
real problems use: a one-box map (the mend, growth and refine kernels, the global stage's exact
rounds and sliding, the visibility graph), a map of 49 pillars (the whole-world coarse search by
lazy A*, the grid broad phase), and the sampling trees. `compiled_signatures()` lists what is
compiled in this process, so a test can check that planning after the warm-up compiles nothing.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from arrt_mav.planners.base import PlannerSettings, Problem
from arrt_mav.world import Box, World

_SMALL = PlannerSettings(population=4, iterations=2, stations=2)


def _one_box() -> World:
    return World((0.0, 0.0, 0.0), (10.0, 10.0, 10.0), (Box("warm-up", (4.0, 4.0, 0.0), (6.0, 6.0, 6.0)),), 0.0)


def _pillars() -> World:
    """49 floor-to-ceiling pillars on a 10 m grid: more than the broad phase's brute-force limit
    and the global stage's COARSE_ABOVE_BOXES."""
    boxes = tuple(Box(f"p{i}-{j}", (10.0 * i + 4.0, 10.0 * j + 4.0, 0.0), (10.0 * i + 6.0, 10.0 * j + 6.0, 10.0))
                  for i in range(7) for j in range(7))
    return World((0.0, 0.0, 0.0), (70.0, 70.0, 10.0), boxes, 0.2)


def _solve(name: str, world: World, start: tuple, goal: tuple, settings: PlannerSettings = _SMALL) -> None:
    from arrt_mav.planners import registry

    registry.get(name).solve(Problem(world, start, goal), settings, np.random.default_rng(0))


def _adapted_rrt() -> None:
    world = _one_box()
    for clearance in (0.0, 0.3):  # a clearance takes the inflated-box paths of the checker
        _solve("adapted-rrt-exgwo", world.with_clearance(clearance), (1.0, 1.0, 1.0), (9.0, 9.0, 1.0))
    _solve("straight-mended", world, (1.0, 5.0, 3.0), (9.0, 5.0, 3.0))


def _dense_maps() -> None:
    from arrt_mav.planners.global_stage import whole_world_path
    from arrt_mav.planners.visibility import graph_path_m

    world = _pillars()
    start, goal = np.array([1.0, 1.0, 5.0]), np.array([69.0, 69.0, 5.0])
    whole_world_path(world, start, goal)
    graph_path_m(world, start, goal)
    _solve("adapted-rrt-exgwo", world, tuple(start), tuple(goal))


def _sampling() -> None:
    world = _one_box()
    for name in ("rrt-star", "bpib-rrt-star", "tgsrt"):
        for limit in (None, 60.0):
            _solve(name, world, (1.0, 1.0, 1.0), (9.0, 9.0, 1.0), PlannerSettings(population=8, iterations=4,
                                                                                  stations=2, time_limit_s=limit))


def _waypoint_meta() -> None:
    _solve("exgwo", _one_box(), (1.0, 1.0, 1.0), (9.0, 9.0, 1.0))


def _visibility() -> None:
    world = _one_box()
    for limit in (None, 60.0):
        _solve("visibility", world, (1.0, 1.0, 1.0), (9.0, 9.0, 1.0), PlannerSettings(time_limit_s=limit))


@dataclass(frozen=True)
class WarmStep:
    name: str  # what it compiles, in words
    run: Callable[[], None]
    planners: frozenset[str]  # the planners that need it ("*": every planner)


STEPS: tuple[WarmStep, ...] = (
    WarmStep("Adapted-RRT, refine and the global stage", _adapted_rrt, frozenset({"*"})),
    WarmStep("the global stage on dense maps", _dense_maps, frozenset({"*"})),
    WarmStep("the visibility planner", _visibility, frozenset({"visibility"})),
    WarmStep("the sampling planners", _sampling, frozenset({"rrt-star", "bpib-rrt-star", "tgsrt"})),
    WarmStep("the waypoint metaheuristics", _waypoint_meta, frozenset({"gwo", "igwo", "exgwo", "pso", "woa", "iba"})),
)


def steps_for(planner_names: Iterable[str] | None = None) -> tuple[WarmStep, ...]:
    """The steps the named planners need (None: every step)."""
    if planner_names is None:
        return STEPS
    names = set(planner_names)
    return tuple(s for s in STEPS if "*" in s.planners or s.planners & names)


def run_step(index: int) -> float:
    """Run STEPS[index]; the seconds it took. A top-level function: it runs in a worker process."""
    t0 = time.perf_counter()
    STEPS[index].run()
    return time.perf_counter() - t0


def warm(planner_names: Iterable[str] | None = None, progress: Callable[[int, int, str], None] | None = None) -> float:
    """Run the steps the named planners need (None: all) in this process; the seconds it took.
    progress(step number from 1, step count, step name) is called before each step."""
    t0 = time.perf_counter()
    steps = steps_for(planner_names)
    for k, step in enumerate(steps):
        if progress is not None:
            progress(k + 1, len(steps), step.name)
        run_step(STEPS.index(step))
    return time.perf_counter() - t0


def compiled_signatures() -> dict[str, frozenset[str]]:
    """Every numba kernel of arrt_mav loaded in this process -> the signatures compiled (or
    loaded from the cache) for it so far."""
    from numba.core.registry import CPUDispatcher

    out: dict[str, frozenset[str]] = {}
    for module_name, module in list(sys.modules.items()):
        if not module_name.startswith("arrt_mav") or module is None:
            continue
        for attr, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module_name:
                out[f"{module_name}.{attr}"] = frozenset(str(sig) for sig in value.signatures)
    return out
