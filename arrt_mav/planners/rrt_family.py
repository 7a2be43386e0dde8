"""Sampling baselines the paper compares against: RRT*, a bidirectional biased RRT* standing in
for BPIB-RRT*, and a greedy goal-biased RRT standing in for tGSRT (docs/baselines.md).

Neither BPIB-RRT* (Wu et al. 2019) nor tGSRT (Cao et al. 2019) is in the paper's reference
code; these are written from the published descriptions (DESIGN.md §4 decision 10), and the
docs say where they depart.

Budget: the paper runs every method at (population, iterations) = (25, 40), (50, 100),
(100, 100). A sampling planner here draws `population x iterations` samples, and one
"iteration" of its convergence record is a block of `population` samples, so a 25x40 run
reports 40 best-so-far costs after 1000 samples, like a 25-wolf, 40-iteration pack that
evaluates 1000 paths. The termination (`settings.time_limit_s`, `settings.work_budget`: one step a
block) stops the sampling at the end of the block that crosses it (the remaining convergence
entries repeat the last best).

Defaults, all overridable in `settings.options` (`SamplingOptions`):

- `steer_step_m`: the paper's r (Eq. 19), |D - S| / (stations + 1); Section 2.1 has RRT bound
  "the maximum length between two points" by r.
- `goal_bias`: 0.05 (rrt-star), 0.10 (tgsrt).
- `rewire_factor`: 1.1. The RRT* radius is Karaman & Frazzoli's (2011)
  r_n = min(gamma (log n / n)^(1/d), eta), gamma = rewire_factor * (2 (1 + 1/d))^(1/d)
  (mu(X_free) / zeta_d)^(1/d), d = 3, with mu(X_free) = map volume minus the clipped box
  volumes and zeta_3 = 4/3 pi. n is taken at the start of each
  block of samples (the radius shrinks by < 1 % within a block).

RRT* and the bidirectional search run one block of samples per call of a compiled (numba)
kernel over flat tree arrays (`tree_kernels.py`): exact brute-force nearest / near queries,
and exact segment checks through the world checker's broad phase (`checker.world_checker`).
The greedy RRT stops at its first solution and stays in numpy, with `checker.EdgeChecker`,
which the OMPL peers use too. Every planner ends in `finish.finish_plan` (refine, the final
check with both independent checkers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrt_mav.planners.base import PlannerSettings, PlanResult, Problem, no_path
from arrt_mav.planners.checker import EdgeChecker, WorldChecker
from arrt_mav.planners.finish import finish_plan, problem_checker
from arrt_mav.planners.registry import register
from arrt_mav.planners.termination import Termination
from arrt_mav.planners.tree_kernels import COST_EPS_M, Forest, GrowingTree, bidirectional_block, rrt_star_block
from arrt_mav.prism_geometry import signed_area_m2
from arrt_mav.world import World

DIMENSION = 3
UNIT_BALL_VOLUME_3D = 4.0 / 3.0 * math.pi
PUSH_OUT_MARGIN_STEPS = 0.01  # bpib: how far beyond a face an invalid sample lands, in steer steps


# ------------------------------------------------------------------------ budget and clock


@dataclass(frozen=True)
class SamplingBudget:
    """Samples to draw, grouped in blocks of `block` per reported iteration."""

    samples: int
    block: int

    @classmethod
    def from_settings(cls, settings: PlannerSettings) -> "SamplingBudget":
        return cls(settings.population * settings.iterations, settings.population)

    @property
    def iterations(self) -> int:
        return self.samples // self.block

    def blocks(self) -> range:
        return range(0, self.samples, self.block)


# ---------------------------------------------------------------------- shared geometry


def uniform_in_bounds(world: World, rng: np.random.Generator, count: int) -> np.ndarray:
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    return lo + (hi - lo) * rng.random((count, 3))


def free_volume_m3(world: World) -> float:
    """Map volume minus the obstacle volumes clipped to the map (overlaps are not handled; a prism
    counts its whole footprint's area times its height within the map)."""
    lo_b, hi_b = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    total = float(np.prod(hi_b - lo_b))
    lo, hi = world.box_arrays()
    if len(lo):
        sizes = np.clip(np.minimum(hi, hi_b) - np.maximum(lo, lo_b), 0.0, None)
        total -= float(np.prod(sizes, axis=1).sum())
    for prism in world.prisms:
        height = max(0.0, min(prism.z_max_m, hi_b[2]) - max(prism.z_min_m, lo_b[2]))
        total -= height * (abs(signed_area_m2(prism.polygon_m)) - sum(abs(signed_area_m2(h)) for h in prism.holes_m))
    return max(total, 1e-3 * float(np.prod(hi_b - lo_b)))


def rrt_star_gamma(world: World, rewire_factor: float) -> float:
    """gamma = factor * (2 (1 + 1/d))^(1/d) (mu(X_free) / zeta_d)^(1/d), d = 3 (K&F's RRT* bound)."""
    d = DIMENSION
    return rewire_factor * (2.0 * (1.0 + 1.0 / d) * free_volume_m3(world) / UNIT_BALL_VOLUME_3D) ** (1.0 / d)


def rewire_radius_m(gamma: float, n_vertices: int, step_m: float) -> float:
    """Karaman & Frazzoli: min(gamma (log n / n)^(1/d), eta)."""
    n = max(3, n_vertices)
    return min(gamma * (math.log(n) / n) ** (1.0 / DIMENSION), step_m)


# --------------------------------------------------------------------- options and result


@dataclass(frozen=True)
class SamplingOptions:
    """Knobs read from `PlannerSettings.options`; unknown keys raise."""

    steer_step_m: float
    goal_bias: float
    rewire_factor: float = 1.1
    bias_probability: float = 0.3  # bpib: share of samples drawn between the two trees' fronts
    push_out: bool = True  # bpib: move samples that fall inside a box out through its nearest face
    gravity_gain: float = 0.5  # tgsrt: pull of the goal on every extension direction
    max_greedy_steps: int = 50  # tgsrt: steps of one greedy extension
    anytime: bool = False  # tgsrt: keep sampling after the first solution

    @classmethod
    def from_settings(cls, problem: Problem, settings: PlannerSettings, goal_bias: float) -> "SamplingOptions":
        raw = dict(settings.options)
        unknown = sorted(set(raw) - set(cls.__dataclass_fields__))
        if unknown:
            known = ", ".join(sorted(cls.__dataclass_fields__))
            raise ValueError(f"unknown option {unknown[0]!r} for a sampling planner; known: {known}")
        eq19_r = float(np.linalg.norm(problem.goal_m - problem.start_m)) / (settings.stations + 1)
        raw.setdefault("steer_step_m", eq19_r)
        raw.setdefault("goal_bias", goal_bias)
        options = cls(**raw)
        options.check()
        return options

    def check(self) -> None:
        if not self.steer_step_m > 0:
            raise ValueError(f"steer_step_m must be > 0, got {self.steer_step_m}")
        for name in ("goal_bias", "bias_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be within [0, 1], got {value}")
        if not self.rewire_factor > 0:
            raise ValueError(f"rewire_factor must be > 0, got {self.rewire_factor}")
        if self.gravity_gain < 0:
            raise ValueError(f"gravity_gain must be >= 0, got {self.gravity_gain}")
        if self.max_greedy_steps < 1:
            raise ValueError(f"max_greedy_steps must be >= 1, got {self.max_greedy_steps}")


class ConvergenceLog:
    """Best-so-far cost after each block of samples; padded to the planned iterations."""

    def __init__(self, budget: SamplingBudget) -> None:
        self.budget = budget
        self.values: list[float] = []

    def end_block(self, best_cost_m: float) -> None:
        self.values.append(best_cost_m)

    def finish(self, best_cost_m: float) -> tuple[float, ...]:
        values = self.values[: self.budget.iterations]
        return tuple(values + [best_cost_m] * (self.budget.iterations - len(values)))


# ------------------------------------------------------------------------------- RRT*


class RrtStarSearch:
    """Karaman & Frazzoli (2011) RRT*: goal-biased sampling, steer, choose parent, rewire."""

    def __init__(self, problem: Problem, options: SamplingOptions, capacity: int, checker: WorldChecker) -> None:
        self.problem = problem
        self.options = options
        self.forest = Forest(problem.start_m[None], capacity)
        self.grid = checker.planning.grid
        self.gamma = rrt_star_gamma(problem.world, options.rewire_factor)
        self.goal_vertex = -1
        self.counters = np.zeros(2, dtype=np.int64)  # edge checks, samples used

    @property
    def best_cost_m(self) -> float:
        return math.inf if self.goal_vertex < 0 else float(self.forest.cost_m[self.goal_vertex])

    def best_path(self) -> np.ndarray | None:
        return None if self.goal_vertex < 0 else self.forest.path_to(self.goal_vertex)

    def run(self, budget: SamplingBudget, rng: np.random.Generator, termination: Termination) -> ConvergenceLog:
        log = ConvergenceLog(budget)
        forest, step = self.forest, self.options.steer_step_m
        for start in budget.blocks():
            if termination():
                break
            termination.spend()
            count = min(budget.block, budget.samples - start)
            points = uniform_in_bounds(self.problem.world, rng, count)
            to_goal = rng.random(count) < self.options.goal_bias
            points[to_goal] = self.problem.goal_m
            radius = rewire_radius_m(self.gamma, forest.size, step)
            forest.size, self.goal_vertex = rrt_star_block(
                points, to_goal, self.goal_vertex, forest.size, *forest.tree_arrays(), radius, step,
                self.grid, forest.near_idx, forest.near_dist, forest.stack, self.counters)
            log.end_block(self.best_cost_m)
        return log


# ---------------------------------------------------------- bidirectional biased RRT*


class BidirectionalSearch:
    """Two RRT* trees, rooted at S and D, grown from one biased sample stream (our stand-in for
    BPIB-RRT*, Wu et al. 2019; docs/baselines.md says where it departs).

    Each sample: with `bias_probability` it is drawn around the segment joining the newest
    vertices of the two trees (bidirectional biased sampling), otherwise uniformly; a sample
    inside an obstacle is pushed out through its nearest face (a repulsive potential that acts
    only inside the obstacles: a smooth field reaching into free space starved narrow passages
    of samples). It joins the tree offering the cheapest collision-free parent among the near
    vertices of both trees (IB-RRT*'s best-tree choice), or, when no vertex of either tree is
    within the radius, the tree of the nearest vertex after a steer step. That tree is rewired
    around it; then its cheapest free edge to the other tree's near vertices, if it beats the
    best connection, is recorded. Connections are re-costed after every block (rewiring lowers
    them).
    """

    def __init__(self, problem: Problem, options: SamplingOptions, capacity: int, checker: WorldChecker) -> None:
        self.problem = problem
        self.options = options
        self.forest = Forest(np.stack([problem.start_m, problem.goal_m]), capacity)
        self.grid = checker.planning.grid
        self.bounds_lo_m = np.asarray(problem.world.bounds_min_m, dtype=float)
        self.bounds_hi_m = np.asarray(problem.world.bounds_max_m, dtype=float)
        self.gamma = rrt_star_gamma(problem.world, options.rewire_factor)
        self.newest = np.array([0, 1], dtype=np.int64)
        self.links = np.zeros((capacity + 1, 2), dtype=np.int64)  # (start-tree vertex, goal-tree vertex)
        self.link_len_m = np.zeros(capacity + 1)
        self.n_links = 0
        self.best_cost_m = math.inf
        self.counters = np.zeros(2, dtype=np.int64)  # edge checks, samples used

    def _best_link(self) -> tuple[float, int]:
        if self.n_links == 0:
            return math.inf, -1
        a, b = self.links[: self.n_links, 0], self.links[: self.n_links, 1]
        total = self.forest.cost_m[a] + self.link_len_m[: self.n_links] + self.forest.cost_m[b]
        k = int(np.argmin(total))
        return float(total[k]), k

    def best_path(self) -> np.ndarray | None:
        _, k = self._best_link()
        if k < 0:
            return None
        a, b = (int(v) for v in self.links[k])
        return np.vstack([self.forest.path_to(a), self.forest.path_to(b)[::-1]])

    def run(self, budget: SamplingBudget, rng: np.random.Generator, termination: Termination) -> ConvergenceLog:
        log = ConvergenceLog(budget)
        forest, step = self.forest, self.options.steer_step_m
        margin = PUSH_OUT_MARGIN_STEPS * step
        for start in budget.blocks():
            if termination():
                break
            termination.spend()
            count = min(budget.block, budget.samples - start)
            uniform = uniform_in_bounds(self.problem.world, rng, count)
            biased = rng.random(count) < self.options.bias_probability
            along = rng.random(count)
            jitter = rng.uniform(-1.0, 1.0, (count, 3))
            radius = rewire_radius_m(self.gamma, forest.size, step)
            forest.size, self.n_links, _ = bidirectional_block(
                uniform, biased, along, jitter, self.options.push_out, forest.size, self.newest, *forest.tree_arrays(),
                radius, step, self.grid, self.bounds_lo_m, self.bounds_hi_m, margin,
                forest.near_idx, forest.near_dist, forest.stack, self.links, self.link_len_m, self.n_links,
                self.best_cost_m, self.counters)
            self.best_cost_m = self._best_link()[0]
            log.end_block(self.best_cost_m)
        return log


# ------------------------------------------------------------- greedy goal-biased RRT


class GreedyRrtSearch:
    """A goal-biased RRT with goal gravity and greedy extension (our stand-in for tGSRT,
    Cao et al. 2019). Each extension direction is the unit vector to the sample plus
    `gravity_gain` times the unit vector to D; the tree keeps stepping while the steps are
    free (up to `max_greedy_steps`, or until the sample is reached), and every new vertex tries
    the straight leg to D. No rewiring: the first connection is the answer unless `anytime`,
    which keeps sampling and keeps the cheapest connection."""

    def __init__(self, problem: Problem, options: SamplingOptions, capacity: int, checker: WorldChecker) -> None:
        self.problem = problem
        self.options = options
        self.edges = EdgeChecker(checker)
        self.tree = GrowingTree(problem.start_m, min(capacity, 4096) + 2)
        self.best_vertex = -1
        self.best_cost_m = math.inf
        self.samples_used = 0

    def best_path(self) -> np.ndarray | None:
        if self.best_vertex < 0:
            return None
        return np.vstack([self.tree.path_to(self.best_vertex), self.problem.goal_m[None]])

    def _direction(self, from_m: np.ndarray, sample_m: np.ndarray) -> np.ndarray | None:
        to_sample = sample_m - from_m
        to_goal = self.problem.goal_m - from_m
        n_s, n_g = float(np.linalg.norm(to_sample)), float(np.linalg.norm(to_goal))
        if n_s == 0.0:
            return None
        direction = to_sample / n_s
        if n_g > 0.0:
            direction = direction + self.options.gravity_gain * to_goal / n_g
        length = float(np.linalg.norm(direction))
        return None if length == 0.0 else direction / length

    def extend(self, sample_m: np.ndarray) -> None:
        tree, step_m = self.tree, self.options.steer_step_m
        i = tree.nearest(sample_m)
        for _ in range(self.options.max_greedy_steps):
            here = tree.pos_m[i]
            remaining = float(np.linalg.norm(sample_m - here))
            direction = self._direction(here, sample_m)
            if direction is None:
                return
            x_new = self.problem.world.clamp(here + direction * min(step_m, remaining))
            if not self.edges.free(here, x_new):
                return
            i = tree.add(x_new, i, float(tree.cost_m[i]) + float(np.linalg.norm(x_new - here)))
            self._try_goal(i)
            if remaining <= step_m or (self.best_vertex >= 0 and not self.options.anytime):
                return

    def _try_goal(self, i: int) -> None:
        tree, goal = self.tree, self.problem.goal_m
        total = float(tree.cost_m[i]) + float(np.linalg.norm(goal - tree.pos_m[i]))
        if total < self.best_cost_m - COST_EPS_M and self.edges.free(tree.pos_m[i], goal):
            self.best_vertex, self.best_cost_m = i, total

    def run(self, budget: SamplingBudget, rng: np.random.Generator, termination: Termination) -> ConvergenceLog:
        log = ConvergenceLog(budget)
        self._try_goal(0)
        goal = self.problem.goal_m
        for start in budget.blocks():
            if (self.best_vertex >= 0 and not self.options.anytime) or termination():
                return log
            termination.spend()
            count = min(budget.block, budget.samples - start)
            points = uniform_in_bounds(self.problem.world, rng, count)
            to_goal = rng.random(count) < self.options.goal_bias
            for j in range(count):
                if termination.deadline_passed():
                    return log
                self.samples_used += 1
                self.extend(goal if to_goal[j] else points[j])
                if self.best_vertex >= 0 and not self.options.anytime:
                    break
            log.end_block(self.best_cost_m)
        return log


    @property
    def counters(self) -> tuple[int, int]:
        return self.edges.checks, self.samples_used


# ------------------------------------------------------------------------- the planners


SEARCHES = {
    "rrt-star": (RrtStarSearch, 0.05),
    "bpib-rrt-star": (BidirectionalSearch, 0.0),
    "tgsrt": (GreedyRrtSearch, 0.10),
}


class SamplingPlanner:
    """One of the sampling baselines behind the planner seam."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._search_type, self._goal_bias = SEARCHES[name]

    def solve(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator) -> PlanResult:
        termination = Termination.from_settings(settings)
        budget = SamplingBudget.from_settings(settings)
        checker = problem_checker(problem)
        reason = checker.endpoint_problem(problem.start_m, problem.goal_m)
        if reason is not None:
            return no_path(termination.elapsed_s(), (math.inf,) * budget.iterations, reason=reason)
        if np.array_equal(problem.start_m, problem.goal_m):
            path = np.stack([problem.start_m, problem.goal_m])
            return PlanResult("ok", path, 0.0, (0.0,) * budget.iterations, termination.elapsed_s())
        options = SamplingOptions.from_settings(problem, settings, self._goal_bias)
        search = self._search_type(problem, options, budget.samples, checker)
        log = search.run(budget, rng, termination)
        stats = {
            "samples": budget.samples,
            "samples_used": int(search.counters[1]),
            "edge_checks": int(search.counters[0]),
            "steer_step_m": options.steer_step_m,
            "search_time_s": termination.elapsed_s(),
        }
        best = search.best_path()
        return finish_plan(problem, settings, [] if best is None else [best], log.finish(search.best_cost_m), termination, stats, checker)


for _name in SEARCHES:
    register(_name, lambda n=_name: SamplingPlanner(n))
