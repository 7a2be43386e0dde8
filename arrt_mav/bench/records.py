"""What a benchmark grid produces: one RunRecord per run and the BenchResult of the whole grid.

Plain values shared by the runner (which makes them) and the tables, figures and outputs
(which read them), so none of those needs the runner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arrt_mav.world import Mission

Config = tuple[int, int]  # (population, iterations)


@dataclass(frozen=True)
class RunRecord:
    map_name: str
    vehicle_id: str
    algorithm: str
    population: int
    iterations: int
    run: int
    seed: int
    status: str  # "ok" | "no_path" | "error"
    cost_m: float  # Eq. 3 length of the returned path, recomputed here; inf without a path
    cost_reported_m: float  # what the planner said
    time_s: float  # wall-clock time of solve(), measured here
    collision_free: bool  # path_collision_free() on the returned path (False without a path)
    endpoints_ok: bool  # first station = start, last = goal
    path_points: int
    refine: bool | None
    time_limit_s: float | None
    convergence: tuple[float, ...] = ()
    path_m: tuple[tuple[float, float, float], ...] = ()
    error: str = ""
    optimum_m: float = math.nan

    @property
    def valid(self) -> bool:
        """A path was returned, it is collision-free and it joins start to goal."""
        return self.status == "ok" and self.collision_free and self.endpoints_ok and math.isfinite(self.cost_m)

    @property
    def ratio(self) -> float:
        """Cost over the reference optimum (nan if either is unknown)."""
        if not (self.valid and math.isfinite(self.optimum_m) and self.optimum_m > 0):
            return math.nan
        return self.cost_m / self.optimum_m

    @property
    def case(self) -> tuple[str, str]:
        return (self.map_name, self.vehicle_id)

    @property
    def config(self) -> Config:
        return (self.population, self.iterations)


@dataclass
class BenchResult:
    records: list[RunRecord]
    optima_m: dict[tuple[str, str], float]  # (map, vehicle) -> reference optimum
    maps: list[str]  # in the order given
    vehicles: dict[str, list[str]]  # map -> vehicle ids, in mission order
    missions: dict[str, Mission]  # map -> mission
    algorithms: list[str]
    configs: list[Config]
    runs: int
    jobs: int
    refine: bool | None
    time_limits_s: dict[tuple[str, str, str, int, int], float] = field(default_factory=dict)  # time-budget runs
    time_limit_note: str = ""
    wall_time_s: float = 0.0
    load_avg_1min: tuple[float, float] = (math.nan, math.nan)  # at start and end: other work on the machine skews times
    out_dir: Path | None = None
    files: list[Path] = field(default_factory=list)

    def select(self, **where: Any) -> list[RunRecord]:
        """Records whose attributes equal the given values, e.g. select(map_name="small")."""
        return [r for r in self.records if all(getattr(r, k) == v for k, v in where.items())]
