"""Home anywhere, request to uploaded items: the request state machine places home in the map,
the job pipeline (thread worker, scripted transport) flies the planned heights relative to it.
Also the airframe's corridor at the pipeline level: tight corners get a smaller radius."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from test_uploader import ScriptedTransport

from arrt_mav.collision import path_collision_free
from arrt_mav.frames import enu_to_geodetic
from arrt_mav.mavlink.daemon_config import DaemonConfig
from arrt_mav.mavlink.job_pipeline import JobContext, JobPipeline
from arrt_mav.mavlink.requests import PlanJob, Reason, RequestConfig, RequestServer, StartJob, VehicleState
from arrt_mav.mavlink.uploader import from_wire
from arrt_mav.mission import CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT
from arrt_mav.sim.storage import storage_for
from arrt_mav.world import Box, Mission, Origin, World, load_mission

ORIGIN = Origin(47.3977419, 8.5455938, 488.0)
ROOF = Box("roof", (20.0, 20.0, 0.0), (30.0, 30.0, 25.0))
TOWER = Box("tower", (5.0, 30.0, 0.0), (12.0, 38.0, 20.0))
MISSION = Mission("rooftop", ORIGIN, World((0.0, 0.0, 0.0), (60.0, 60.0, 50.0), (ROOF, TOWER)), ())
GCS = (255, 190)


def config(**kw):
    base = {"autopilot_url": "udpin://127.0.0.1:1", "gcs_url": "udpin://127.0.0.1:2", "map_path": "unused.yaml",
            "worker": "thread", "planner": "visibility", "upload_deadline_s": 5.0}
    return DaemonConfig(**{**base, **kw})


def request_job(vehicle_enu, home_offset_m, goal_enu_above_home, on_ground=None):
    """The PlanJob the state machine makes of a frame-6 request (goal altitude above home)."""
    srv = RequestServer(MISSION, RequestConfig())
    srv.on_vehicle_link(True, 0.0)
    lat, lon, alt = enu_to_geodetic(np.asarray(vehicle_enu, dtype=float), ORIGIN)
    srv.on_vehicle(VehicleState(float(lat), float(lon), float(alt), time_s=0.0, on_ground=on_ground,
                                home_alt_amsl_m=ORIGIN.alt_amsl_m + home_offset_m))
    glat, glon, galt = enu_to_geodetic(np.asarray(goal_enu_above_home, dtype=float), ORIGIN)
    msg = mavlink.MAVLink_command_int_message(1, 195, 6, mavlink.MAV_CMD_USER_1, 0, 0, 7.0, 0, 0, 0,
                                              int(round(float(glat) * 1e7)), int(round(float(glon) * 1e7)), float(galt))
    actions = srv.on_message(msg, 0.5, src_system=GCS[0], src_component=GCS[1])
    jobs = [a.job for a in actions if isinstance(a, StartJob)]
    assert jobs, actions
    return jobs[0]


def autopilot_readback(kind):
    """A download as `kind` reports what it stored (autopilot_storage), for the scripted transport."""
    storage = storage_for(kind)

    def read(stored):
        kept = [storage.store(w)[1] for w in stored]
        return [storage.report(k, home=(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_amsl_m)) for k in kept]
    return read


def run(job: PlanJob, kind="px4", mission=MISSION, **cfg):
    transport = ScriptedTransport(downloads=[autopilot_readback(kind)] * 10)

    async def go():
        pipeline = JobPipeline(config(**cfg), "visibility")
        ctx = JobContext(mission=mission, autopilot=kind, transport=transport, link_lost=asyncio.Event(),
                         progress=lambda percent, note="": None)
        try:
            return await pipeline.run(job, ctx)
        finally:
            pipeline.close()

    outcome = asyncio.run(go())
    return outcome, [from_wire(w) for w in transport.stored]


def positional(items):
    return [i for i in items if i.command in (CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, CMD_NAV_LAND) and i.seq > 0 or
            (i.seq == 0 and i.frame != mavlink.MAV_FRAME_GLOBAL_INT)]


def test_home_2_m_above_the_origin_on_flat_ground_flies_the_planned_heights():
    # GPS drift: the vehicle stands on the floor but its home is reported 2 m up. Home is the
    # floor, so a goal 10 m above home is 10 m up in the map and its item says 10 m.
    job = request_job((2, 2, 0), 2.0, (50, 10, 10))
    assert job.home_z_m == pytest.approx(0.0, abs=1e-6) and job.takeoff
    outcome, items = run(job)
    assert outcome.reason == Reason.OK, outcome
    takeoff, *_, goal_wp, land = positional(items)
    assert takeoff.command == CMD_NAV_TAKEOFF and takeoff.z == pytest.approx(5.0, abs=0.01)
    assert goal_wp.z == pytest.approx(10.0, abs=0.01) and land.command == CMD_NAV_LAND


@pytest.mark.parametrize("kind", ["px4", "ardupilot"])
def test_home_on_a_roof_25_m_above_the_origin(kind):
    # landed on the roof; GPS puts home 26.5 m up (1.5 m of drift): home is the roof top
    job = request_job((25, 25, 0), 26.5, (50, 10, 10))
    assert job.home_z_m == pytest.approx(25.0, abs=1e-3) and job.start_m[2] == pytest.approx(25.0, abs=1e-3)
    np.testing.assert_allclose(job.goals_m[0], (50, 10, 35), atol=0.01)  # 10 m above home = map z 35
    outcome, items = run(job, kind=kind)
    assert outcome.reason == Reason.OK, outcome
    takeoff, *middle, goal_wp, land = positional(items)
    assert takeoff.z == pytest.approx(5.0, abs=0.01)  # 5 m above the roof, relative to home
    assert goal_wp.z == pytest.approx(10.0, abs=0.01)  # the goal asked for, relative to home
    assert land.z == pytest.approx(-25.0, abs=0.01)  # the floor below the goal, 25 m under home
    # back in the map (item altitude + home's z) the flown route is free, the climb off the roof aside
    flown = np.array([[25.0, 25.0, 25.0]] + [[*_xy(i), i.z + 25.0] for i in [takeoff, *middle, goal_wp, land]])
    assert path_collision_free(MISSION.world, flown[1:])


def _xy(item):
    from arrt_mav.frames import geodetic_to_enu

    e, n, _ = geodetic_to_enu(item.x / 1e7, item.y / 1e7, 0.0, ORIGIN)
    return float(e), float(n)


def test_airborne_with_home_25_m_up_uses_the_amsl_difference():
    # flying 10 m above a home 25 m above the origin: the vehicle is at map z 35
    job = request_job((45, 45, 10), 25.0, (50, 10, 5), on_ground=False)
    assert job.home_z_m == pytest.approx(25.0, abs=1e-3) and not job.takeoff
    np.testing.assert_allclose(job.start_m, (45, 45, 35), atol=0.01)
    outcome, items = run(job)
    assert outcome.reason == Reason.OK, outcome
    assert positional(items)[-2].z == pytest.approx(5.0, abs=0.01)


def test_a_leg_without_room_for_the_airframe_is_refused_with_the_reason():
    # the goal 1 m beside the tower: fine for a point, not for a 0.3 m quadcopter 1 m off its line
    job = PlanJob(1, "command", GCS, 7, (2.0, 2.0, 0.0), ((13.0, 34.0, 10.0),), True, 0.0)
    outcome, items = run(job)
    assert outcome.reason == Reason.NO_PATH and "within 1.30 m of obstacle tower" in outcome.text and not items
    ok, _ = run(job, vehicle_radius_m=0.2, position_uncertainty_m=0.5)
    assert ok.reason == Reason.OK, ok


def test_corners_hugging_a_box_get_a_smaller_acceptance_radius_on_px4_and_a_stop_on_ardupilot():
    # the 1.8 m gap between the wall's end and the map edge holds the 1.3 m corridor (+ 0.1 m
    # margin) but not the extra acceptance radius, so the planner's bends at the wall's corners
    # need radii below 1 m (PX4) or a stop (ArduPilot)
    narrow = Mission("narrow", ORIGIN, World((0.0, 0.0, 0.0), (40.0, 40.0, 20.0), (
        Box("wall", (0.0, 18.0, 0.0), (38.2, 22.0, 20.0)),)), ())
    job = PlanJob(1, "command", GCS, 7, (5.0, 5.0, 10.0), ((5.0, 35.0, 10.0),), False, 0.0)
    outcome, items = run(job, mission=narrow)
    assert outcome.reason == Reason.OK, outcome
    radii = [i.param2 for i in items if i.command == CMD_NAV_WAYPOINT]
    assert min(radii) < 1.0 and max(radii) == pytest.approx(1.0)
    outcome, items = run(job, kind="ardupilot", mission=narrow)
    assert outcome.reason == Reason.OK, outcome
    holds = [i.param1 for i in items if i.command == CMD_NAV_WAYPOINT and i.seq > 0]
    assert max(holds) == pytest.approx(1.0) and min(holds) == 0.0


# ------------------------------------------------------------------ end to end with the mock vehicle

E2E_TIMEOUT_S = 60.0


def _e2e_rig(autopilot, tmp_path, home_offset_m, roof):
    """Mock vehicle (home `home_offset_m` above the paper-small origin, on a roof under home when
    `roof`) + daemon + GCS; the rig's first request (46, 10, 10) must already be ACCEPTED."""
    import yaml
    from test_daemon_e2e import MAP, start_rig

    from arrt_mav.sim.config import DEFAULT_HOME

    map_path = MAP
    if roof:
        doc = yaml.safe_load(MAP.read_text())
        doc["obstacles"] = str((MAP.parent / doc["obstacles"]).resolve())
        doc["name"] = "paper-small-roof"
        doc["vehicles"] = [{"id": "uav1", "start": [0, 10, 0], "goal": [50, 50, 50]}]  # off the roof
        (tmp_path / "obstacles.yaml").write_text(yaml.safe_dump({"boxes": yaml.safe_load(
            Path(doc["obstacles"]).read_text())["boxes"] + [{"name": "roof", "min": [0, 0, 0], "max": [4, 4, 25]}]}))
        doc["obstacles"] = str(tmp_path / "obstacles.yaml")
        map_path = tmp_path / "roof.yaml"
        map_path.write_text(yaml.safe_dump(doc))
    lat, lon, alt = DEFAULT_HOME
    return start_rig(autopilot, tmp_path, map_path=map_path, vehicle_config={"home": (lat, lon, alt + home_offset_m)})


def _goal_wire(rig, goal_xy, alt_above_home_m):
    lat, lon, _ = rig.goal((*goal_xy, 0.0))
    return lat, lon, alt_above_home_m


@pytest.mark.parametrize("autopilot, home_offset_m, roof, home_z_m", [
    ("px4", 2.0, False, 0.0),  # GPS drift on flat ground: home is the floor
    ("ardupilot", 25.0, True, 25.0),  # a home on a 25 m roof
    ("px4", 25.0, True, 25.0),
])
def test_e2e_home_above_the_origin_ends_accepted_with_the_right_altitudes(tmp_path, autopilot, home_offset_m, roof,
                                                                          home_z_m):
    from test_daemon_e2e import stop_rig

    from arrt_mav.mission import items_to_stations
    from arrt_mav.mavlink.uploader import from_wire

    rig = _e2e_rig(autopilot, tmp_path, home_offset_m, roof)  # its first request was ACCEPTED
    try:
        r = rig.gcs.request_plan(_goal_wire(rig, (15, 40), 20.0), timeout_s=E2E_TIMEOUT_S)
        assert r.accepted, (r, rig.log_path.read_text()[-2000:])
        stored = [from_wire(w) for w in rig.vehicle.stored_items()]
        real = stored[1:] if autopilot == "ardupilot" else stored  # ArduPilot's seq 0 is home
        assert real[0].command == CMD_NAV_TAKEOFF and real[0].z == pytest.approx(5.0, abs=0.01)
        goal_wp = [i for i in real if i.command == CMD_NAV_WAYPOINT][-1]
        assert goal_wp.z == pytest.approx(20.0, abs=0.01)  # what was asked: 20 m above home
        # in the map: item altitudes + home's map z, every point inside the map
        rows = items_to_stations(real, ORIGIN_PAPER) + np.array([0.0, 0.0, home_z_m])
        assert rows[0][2] == pytest.approx(home_z_m + 5.0, abs=0.01)  # 5 m above the roof (or floor)
        world = load_mission(tmp_path / "roof.yaml" if roof else MAP_PAPER).world
        assert path_collision_free(world, np.clip(rows, world.bounds_min_m, world.bounds_max_m))
        events = [e for e in rig.log_events() if e.get("event") == "request_accepted"]
        assert events[-1]["home_z_m"] == pytest.approx(home_z_m, abs=0.01)
        # the state file's .plan puts QGroundControl's home where the vehicle's is
        plan = json.loads((rig.state_dir / "last-mission.plan").read_text())
        assert plan["mission"]["plannedHomePosition"][2] == pytest.approx(ORIGIN_PAPER.alt_amsl_m + home_z_m, abs=0.01)
    finally:
        stop_rig(rig)


ORIGIN_PAPER = Origin(47.3977419, 8.5455938, 488.0)  # missions/paper-small.yaml's origin
MAP_PAPER = Path(__file__).resolve().parents[2] / "missions" / "paper-small.yaml"
