"""The per-vehicle planning stage of a fleet on a Dask cluster (`plan --jobs N`, `plan --scheduler URL`).

Every vehicle of a mission is planned alone first (arrt_mav.planning.plan_vehicle), each with the
seed of its place in the mission, so the stage splits into one task per vehicle whose result does
not depend on where or in which order it runs: the plans are identical to the serial ones. The
mission is sent to every worker once (`scatter(broadcast=True)`): a worker keeps one copy, so its
collision checker is built once (the checkers cache by world) and its numba kernels are loaded
once, by a warm-up run on every worker before the tasks (from the shared on-disk cache when the
workers see the same installation, compiled there otherwise).

`--jobs N` starts a local cluster of N single-threaded worker processes on 127.0.0.1 (no
dashboard); `--scheduler tcp://HOST:PORT` uses a running cluster (`dask scheduler` on one machine,
`dask worker tcp://HOST:PORT` on each, every one with arrt-mav installed at the same version).
The deconfliction that follows is sequential by nature (prioritised planning) and runs here.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Sequence

from arrt_mav.planners.base import PlannerSettings
from arrt_mav.planning import FlightOptions, VehiclePlan, plan_mission, plan_vehicle, vehicle_seeds
from arrt_mav.world import Mission, Vehicle


@contextmanager
def cluster(jobs: int | None, scheduler: str | None) -> Iterator[object | None]:
    """A dask.distributed Client for --scheduler or --jobs > 1, None to plan here."""
    if scheduler is None and (jobs is None or jobs <= 1):
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency; an installation without it says so
        raise ValueError("--jobs / --scheduler need the 'distributed' package (pip install distributed)") from None
    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=40) as local, Client(local) as client:
        yield client


def _warm(mission: Mission, algorithm: str) -> bool:
    """Load (or compile) the planner's kernels on this worker: plan_mission warms up, then plans no vehicle."""
    plan_mission(mission, algorithm, PlannerSettings(), 0, [])
    return True


def _plan_one(mission: Mission, vehicle: Vehicle, algorithm: str, settings: PlannerSettings, seed, flight: FlightOptions) -> VehiclePlan:
    from arrt_mav.planners import registry

    return plan_vehicle(mission, vehicle, registry.get(algorithm), settings, seed, flight)


def plan_vehicles(
    client, mission: Mission, algorithm: str, settings: PlannerSettings, seed: int = 0,
    vehicle_ids: Sequence[str] | None = None, flight: FlightOptions = FlightOptions(),
) -> list[VehiclePlan]:
    """plan_mission's plans, each vehicle a task on the cluster (here when client is None)."""
    if client is None:
        return plan_mission(mission, algorithm, settings, seed, list(vehicle_ids) if vehicle_ids else None, flight)
    client.run(_warm, mission, algorithm)
    shared = client.scatter(mission, broadcast=True)
    seeds = vehicle_seeds(seed, len(mission.vehicles))
    futures = [
        client.submit(_plan_one, shared, vehicle, algorithm, settings, seq, flight, key=f"plan-{k}-{vehicle.id}", pure=False)
        for k, (vehicle, seq) in enumerate(zip(mission.vehicles, seeds))
        if not vehicle_ids or vehicle.id in vehicle_ids
    ]
    return list(client.gather(futures))
