import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arrt_mav.frames import enu_to_geodetic, enu_to_ned
from arrt_mav.mission import (
    CMD_NAV_LAND,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_LOCAL_NED,
    FRAME_MISSION,
    EndAction,
    ItemOptions,
    MissionItemsError,
    PlanFileError,
    commands_summary,
    has_home_item,
    items_to_stations,
    parse_plan,
    plan_document,
    plan_json,
    read_plan,
    stations_to_items,
    validate_items,
    write_plan,
)
from arrt_mav.world import PX4_SITL_HOME, Origin

# start on the ground, 5 stations, goal in the air (the paper's small map, UAV 1)
PATH = np.array(
    [
        [0.0, 0.0, 0.0],
        [8.0, 6.0, 8.0],
        [15.0, 18.0, 14.0],
        [24.0, 22.0, 25.0],
        [33.0, 35.0, 31.0],
        [42.0, 41.0, 44.0],
        [50.0, 50.0, 50.0],
    ]
)
HOME = PX4_SITL_HOME


def e7(deg):
    return int(round(float(deg) * 1e7))


def latlon_e7(point_enu):
    lat, lon, _ = enu_to_geodetic(np.asarray(point_enu, dtype=float), HOME)
    return e7(lat), e7(lon)


# ------------------------------------------------------------------ stations -> items


def test_five_station_path_items():
    items = stations_to_items(PATH, HOME)
    assert len(items) == 1 + (len(PATH) - 1) + 1  # takeoff, a waypoint per station after the start, land
    assert [i.command for i in items] == [CMD_NAV_TAKEOFF] + [CMD_NAV_WAYPOINT] * 6 + [CMD_NAV_LAND]
    assert commands_summary(items) == ["TAKEOFF"] + ["WAYPOINT"] * 6 + ["LAND"]
    assert [i.seq for i in items] == list(range(len(items)))
    assert [i.seq for i in items if i.current] == [0]
    assert all(i.frame == FRAME_GLOBAL_RELATIVE_ALT_INT for i in items)
    assert all(i.autocontinue == 1 and i.mission_type == 0 for i in items)
    assert all(isinstance(i.x, int) and isinstance(i.y, int) for i in items)

    takeoff = items[0]
    assert (takeoff.x, takeoff.y) == latlon_e7(PATH[0])  # climbs above the start
    assert takeoff.z == pytest.approx(PATH[1][2], abs=1e-3)  # up to the first station's altitude
    assert math.isnan(takeoff.param4)  # yaw: autopilot default
    for item, station in zip(items[1:-1], PATH[1:]):
        assert (item.x, item.y) == latlon_e7(station)
        assert item.z == pytest.approx(station[2], abs=1e-3)
        assert (item.param1, item.param2, item.param3) == (0.0, 1.0, 0.0)  # hold, acceptance radius, pass radius
        assert math.isnan(item.param4)
    land = items[-1]
    assert (land.x, land.y) == latlon_e7(PATH[-1])
    assert land.z == 0.0
    validate_items(items)


def test_params_and_altitudes_are_float32_values():
    items = stations_to_items(PATH + [0, 0, 0.123456789], HOME, ItemOptions(acceptance_radius_m=0.3))
    for item in items:
        for v in (item.param1, item.param2, item.param3, item.param4, item.z):
            assert math.isnan(v) or float(np.float32(v)) == v


def test_acceptance_radius_option():
    items = stations_to_items(PATH, HOME, ItemOptions(acceptance_radius_m=2.5))
    assert {i.param2 for i in items if i.command == CMD_NAV_WAYPOINT} == {2.5}


@pytest.mark.parametrize(
    ("start_z", "options", "expect_takeoff"),
    [
        (0.0, ItemOptions(), True),
        (0.4, ItemOptions(), True),  # within 0.5 m of the ground
        (0.6, ItemOptions(), False),
        (10.0, ItemOptions(), False),  # already flying
        (5.2, ItemOptions(ground_z_m=5.0), True),  # ground at bounds min z = 5
        (0.0, ItemOptions(takeoff=False), False),
        (10.0, ItemOptions(takeoff=True), True),
    ],
)
def test_takeoff_detection(start_z, options, expect_takeoff):
    path = PATH.copy()
    path[0, 2] = start_z
    items = stations_to_items(path, HOME, options)
    assert (items[0].command == CMD_NAV_TAKEOFF) == expect_takeoff
    assert len(items) == len(path) - 1 + 1 + int(expect_takeoff)
    assert items[0].current == 1
    if not expect_takeoff:
        assert (items[0].x, items[0].y) == latlon_e7(path[1])  # straight on to the first station


def test_takeoff_altitude_default_minimum_and_override():
    low = PATH.copy()
    low[1, 2] = 1.0  # first station barely above the ground
    assert stations_to_items(low, HOME)[0].z == pytest.approx(2.5, abs=1e-3)
    assert stations_to_items(PATH, HOME, ItemOptions(takeoff_alt_m=12.0))[0].z == pytest.approx(12.0, abs=1e-3)
    roof = PATH.copy()
    roof[0, 2] = 5.0  # start on a roof at z = 5 (ground_z_m 5): the climb is above the start
    items = stations_to_items(roof, HOME, ItemOptions(ground_z_m=5.0, takeoff_alt_m=4.0))
    assert items[0].z == pytest.approx(9.0, abs=1e-3)


def test_ardupilot_home_item():
    items = stations_to_items(PATH, HOME, ItemOptions(ardupilot_home=True))
    home = items[0]
    assert (home.seq, home.frame, home.command, home.current) == (0, FRAME_GLOBAL_INT, CMD_NAV_WAYPOINT, 0)
    assert (home.x, home.y, home.z) == (e7(HOME.lat_deg), e7(HOME.lon_deg), HOME.alt_amsl_m)
    assert has_home_item(items) and not has_home_item(stations_to_items(PATH, HOME))
    assert items[1].command == CMD_NAV_TAKEOFF and items[1].current == 1  # as MAVSDK numbers it
    assert [i.seq for i in items] == list(range(len(items)))
    assert items[1:] == [replace(i, seq=i.seq + 1) for i in stations_to_items(PATH, HOME)]
    np.testing.assert_allclose(items_to_stations(items, HOME), items_to_stations(stations_to_items(PATH, HOME), HOME))


@pytest.mark.parametrize("end_action", list(EndAction) + ["rtl"])
def test_end_actions(end_action):
    items = stations_to_items(PATH, HOME, ItemOptions(end_action=end_action))
    end_action = EndAction(end_action)
    last = items[-1]
    goal_latlon = latlon_e7(PATH[-1])
    if end_action is EndAction.LAND:
        assert last.command == CMD_NAV_LAND and (last.x, last.y) == goal_latlon and last.z == 0.0
    elif end_action is EndAction.LOITER:
        assert last.command == CMD_NAV_LOITER_UNLIM and (last.x, last.y) == goal_latlon
        assert last.z == pytest.approx(PATH[-1][2], abs=1e-3)
    elif end_action is EndAction.RTL:
        assert last.command == CMD_NAV_RETURN_TO_LAUNCH
        assert last.frame == FRAME_MISSION  # the only frame PX4 takes RTL in
        assert (last.x, last.y, last.z) == (0, 0, 0.0)
    else:
        assert last.command == CMD_NAV_WAYPOINT and (last.x, last.y) == goal_latlon
    validate_items(items)


def test_local_ned_export_values():
    items = stations_to_items(PATH, HOME, ItemOptions(frame="local-ned"))
    assert all(i.frame == FRAME_LOCAL_NED for i in items)
    assert (items[0].x, items[0].y, items[0].z) == (0.0, 0.0, -8.0)  # takeoff: 8 m up above the start
    for item, station in zip(items[1:-1], PATH[1:]):
        north, east, down = enu_to_ned(station)
        assert (item.x, item.y) == (north, east)
        assert item.z == pytest.approx(down, abs=1e-5)
    assert (items[-1].x, items[-1].y, items[-1].z) == (50.0, 50.0, 0.0)
    validate_items(items)
    np.testing.assert_allclose(items_to_stations(items, HOME)[1:-1], PATH[1:], atol=1e-5)


def test_flown_legs_include_takeoff_climb_and_landing():
    rows = items_to_stations(stations_to_items(PATH, HOME), HOME)
    expected = np.vstack([[PATH[0, 0], PATH[0, 1], PATH[1, 2]], PATH[1:], [PATH[-1, 0], PATH[-1, 1], 0.0]])
    assert rows.shape == expected.shape
    assert np.max(np.linalg.norm(rows - expected, axis=1)) < 0.01


station_xy = st.floats(-2_000.0, 2_000.0, allow_nan=False)
station_z = st.floats(1.0, 300.0, allow_nan=False)
paths = st.lists(st.tuples(station_xy, station_xy, station_z), min_size=2, max_size=12).map(np.array)


@settings(max_examples=60, deadline=None)
@given(paths, st.sampled_from(["global-relative", "local-ned"]), st.booleans())
def test_items_to_stations_round_trip_within_1_cm(path, frame, ardupilot_home):
    options = ItemOptions(frame=frame, takeoff=False, end_action=EndAction.NONE, ardupilot_home=ardupilot_home)
    items = stations_to_items(path, HOME, options)
    back = items_to_stations(items, HOME)
    assert back.shape == (len(path) - 1, 3)
    assert np.max(np.linalg.norm(back - path[1:], axis=1)) < 0.01


def test_bad_stations_and_options():
    with pytest.raises(ValueError, match="N >= 2"):
        stations_to_items(PATH[:1], HOME)
    with pytest.raises(ValueError, match="finite"):
        stations_to_items(np.array([[0, 0, 0], [1, np.nan, 1]]), HOME)
    with pytest.raises(ValueError, match="frame"):
        ItemOptions(frame="enu")
    with pytest.raises(ValueError, match="end_action"):
        ItemOptions(end_action="crash")
    with pytest.raises(ValueError, match="takeoff_alt_m"):
        ItemOptions(takeoff_alt_m=-1.0)


# ------------------------------------------------------------------ validation


def _good():
    return stations_to_items(PATH, HOME)


def _with(items, index, **changes):
    items = list(items)
    items[index] = replace(items[index], **changes)
    return items


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: _with(_good(), 3, seq=4), r"seq is 4 at position 3"),
        (lambda: _good()[1:], r"seq is 1 at position 0"),
        (lambda: _good() + [replace(_good()[-1], seq=99)], r"seq is 99"),
        (lambda: _with(_good(), 2, current=1), r"more than one current item \(seq \[0, 2\]\)"),
        (lambda: _with(_good(), 2, current=2), r"current must be 0 or 1"),
        (lambda: _with(_good(), 2, autocontinue=5), r"autocontinue must be 0 or 1"),
        (lambda: _with(_good(), 2, z=math.nan), r"mission item 2: z must be a finite number"),
        (lambda: _with(_good(), 2, x=math.nan), r"x must be a finite number"),
        (lambda: _with(_good(), 2, param2=math.inf), r"param2 must be a finite number or NaN"),
        (lambda: _with(_good(), 2, x=91 * 10**7), r"latitude 91.0 deg is out of range"),
        (lambda: _with(_good(), 2, y=-181 * 10**7), r"longitude -181.0 deg is out of range"),
        (lambda: _with(_good(), 2, x=47.39), r"x must be an int \(degrees x 1e7\)"),
        (lambda: _with(_good(), 2, frame=FRAME_GLOBAL_RELATIVE_ALT, x=47.0, y=200.0), r"longitude 200.0 deg"),
        (lambda: _with(_good(), 2, frame=42), r"unknown MAV_FRAME 42"),
        (lambda: _with(_good(), 2, command=65000), r"unknown MAV_CMD 65000"),
        (lambda: _with(_good(), 2, mission_type=7), r"mission_type must be"),
        (lambda: [*_good()[:2], "waypoint"], r"expected a MissionItem"),
    ],
)
def test_validate_items_rejects(make, match):
    with pytest.raises(MissionItemsError, match=match) as info:
        validate_items(make())
    assert isinstance(info.value, ValueError)


def test_validate_items_count_limit_and_accepts_good():
    items = _good()
    validate_items(items, max_items=len(items))
    with pytest.raises(MissionItemsError, match=f"{len(items)} items exceed the vehicle's limit of 3") as info:
        validate_items(items, max_items=3)
    assert info.value.seq is None
    validate_items([])  # an empty list clears a mission


def test_items_compare_nan_params_equal_and_hash():
    a, b = _good()[1], replace(_good()[1], param4=float("nan"))
    assert a == b and hash(a) == hash(b)
    assert a != replace(a, param4=0.0)
    assert len({*_good(), *_good()}) == len(_good())


# ------------------------------------------------------------------ .plan


def test_plan_document_fields():
    items = stations_to_items(PATH, HOME)
    doc = plan_document(items, HOME)
    assert (doc["fileType"], doc["version"]) == ("Plan", 1)
    assert doc["geoFence"] == {"version": 2, "polygons": [], "circles": []}
    assert doc["rallyPoints"] == {"version": 2, "points": []}
    mission = doc["mission"]
    assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, 12, 2)
    assert mission["plannedHomePosition"] == [HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m]
    assert mission["cruiseSpeed"] > 0 and mission["hoverSpeed"] > 0
    plan_items = mission["items"]
    assert [p["doJumpId"] for p in plan_items] == list(range(1, len(items) + 1))
    assert [p["command"] for p in plan_items] == [i.command for i in items]
    for p, item in zip(plan_items, items):
        assert p["type"] == "SimpleItem" and p["autoContinue"] is True
        assert p["frame"] == FRAME_GLOBAL_RELATIVE_ALT
        assert len(p["params"]) == 7 and p["params"][3] is None  # NaN yaw is written as null
        assert p["params"][4] == pytest.approx(item.x / 1e7, abs=1e-12)
        assert p["params"][5] == pytest.approx(item.y / 1e7, abs=1e-12)
        assert p["params"][6] == p["Altitude"] == item.z
    assert plan_items[0]["params"][6] == pytest.approx(8.0)  # takeoff altitude in param7
    text = plan_json(doc)
    assert "NaN" not in text and json.loads(text) == doc

    ardu = plan_document(stations_to_items(PATH, HOME, ItemOptions(ardupilot_home=True)), HOME, firmware="ardupilot")
    assert ardu["mission"]["firmwareType"] == 3
    assert len(ardu["mission"]["items"]) == len(items)  # home stays in plannedHomePosition
    with pytest.raises(ValueError, match="firmware"):
        plan_document(items, HOME, firmware="betaflight")
    with pytest.raises(ValueError, match="hover_speed_m_s"):
        plan_document(items, HOME, hover_speed_m_s=0.0)


@pytest.mark.parametrize(
    "options",
    [ItemOptions(), ItemOptions(end_action=EndAction.RTL), ItemOptions(end_action="loiter", acceptance_radius_m=0.5)],
)
def test_plan_write_read_round_trip(tmp_path, options):
    items = stations_to_items(PATH, HOME, options)
    path = tmp_path / "mission.plan"
    write_plan(path, plan_document(items, HOME))
    back, home = read_plan(path)
    assert back == items
    assert home == HOME
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_plan_round_trip_ardupilot_re_adds_home(tmp_path):
    items = stations_to_items(PATH, HOME, ItemOptions(ardupilot_home=True))
    path = tmp_path / "ardu.plan"
    write_plan(path, plan_document(items, HOME, firmware="ardupilot"))
    back, _ = read_plan(path)
    assert back == items
    assert read_plan(path, ardupilot_home=False)[0] == [replace(i, seq=i.seq - 1, current=int(i.seq == 1)) for i in items[1:]]


def test_plan_from_local_ned_items_keeps_positions(tmp_path):
    local = stations_to_items(PATH, HOME, ItemOptions(frame="local-ned"))
    path = tmp_path / "local.plan"
    write_plan(path, plan_document(local, HOME))
    back, _ = read_plan(path)
    assert all(i.frame == FRAME_GLOBAL_RELATIVE_ALT_INT for i in back)
    diff = items_to_stations(back, HOME) - items_to_stations(local, HOME)
    assert np.max(np.linalg.norm(diff, axis=1)) < 0.01


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", r"malformed JSON at line 1"),
        ('{"fileType": "Mission"}', r"fileType"),
        ('{"fileType": "Plan", "mission": {"plannedHomePosition": [1, 2], "items": []}}', r"plannedHomePosition"),
        (
            '{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], "items": [{"type": "ComplexItem"}]}}',
            r"items\[0\]\.type: only SimpleItem",
        ),
        (
            '{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], "items": '
            '[{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 47, 8]}]}}',
            r"items\[0\]\.params: expected 7 values",
        ),
        (
            '{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], "items": '
            '[{"type": "SimpleItem", "command": 16, "frame": 1, "params": [0, 0, 0, 0, 1, 2, 3]}]}}',
            r"items\[0\]\.frame: unsupported frame 1",
        ),
        ('{"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 400], "items": []}}', r"no mission items"),
    ],
)
def test_read_plan_errors_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.plan"
    path.write_text(text)
    with pytest.raises(PlanFileError, match=match) as info:
        read_plan(path)
    assert str(path) in str(info.value)
    with pytest.raises(PlanFileError, match="file not found"):
        read_plan(tmp_path / "missing.plan")
    with pytest.raises(PlanFileError, match="is a folder, not a .plan file"):
        read_plan(tmp_path)


def test_parse_plan_written_by_qgc():
    """A plan as QGroundControl saves it: frame 2 commands, null params, RTL."""
    doc = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": 12,
            "vehicleType": 2,
            "cruiseSpeed": 15,
            "hoverSpeed": 5,
            "plannedHomePosition": [47.3977419, 8.5455938, 487.989],
            "items": [
                {"type": "SimpleItem", "command": 22, "frame": 3, "params": [15, 0, 0, None, 47.3985099, 8.5451002, 50],
                 "autoContinue": True, "doJumpId": 1},
                {"type": "SimpleItem", "command": 178, "frame": 2, "params": [1, 5, -1, 0, 0, 0, 0],
                 "autoContinue": True, "doJumpId": 2},
                {"type": "SimpleItem", "command": 20, "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0],
                 "autoContinue": True, "doJumpId": 3},
            ],
        },
    }
    items, home = parse_plan(doc)
    assert home == Origin(47.3977419, 8.5455938, 487.989)
    assert [i.command for i in items] == [22, 178, 20]
    assert [i.frame for i in items] == [FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_MISSION, FRAME_MISSION]
    assert (items[0].x, items[0].y, items[0].z, items[0].param1) == (473985099, 85451002, 50.0, 15.0)
    assert items[1].param2 == 5.0
    assert len(items_to_stations(items, home)) == 1  # only the takeoff has a position


# ------------------------------------------------------------------ MAVSDK's QGC importer


def _assert_matches_mavsdk(ours, theirs):
    assert len(theirs) == len(ours)
    for a, b in zip(ours, theirs):
        # MAVSDK keeps the plan's frame 3 (with MISSION_ITEM_INT's int lat/lon); we upload frame 6
        expected_frame = {FRAME_GLOBAL_RELATIVE_ALT_INT: FRAME_GLOBAL_RELATIVE_ALT}.get(a.frame, a.frame)
        assert (b.seq, b.frame, b.command, b.current, b.autocontinue) == (a.seq, expected_frame, a.command, a.current, a.autocontinue)
        assert (b.x, b.y) == (a.x, a.y)
        assert b.z == a.z
        for n in (1, 2, 3, 4):
            pa, pb = getattr(a, f"param{n}"), getattr(b, f"param{n}")
            assert (math.isnan(pa) and math.isnan(pb)) or pa == pb, (a.seq, n, pa, pb)
        assert b.mission_type == a.mission_type


@pytest.mark.parametrize("end_action", list(EndAction))
def test_mavsdk_importer_accepts_plan(mavsdk_importer, end_action):
    items = stations_to_items(PATH, HOME, ItemOptions(end_action=end_action))
    imported = mavsdk_importer["px4"].import_qgroundcontrol_mission_from_string(plan_json(plan_document(items, HOME)))
    _assert_matches_mavsdk(items, imported.mission_items)
    assert imported.geofence_items == [] and imported.rally_items == []


def test_mavsdk_importer_ardupilot_home_matches(mavsdk_importer):
    items = stations_to_items(PATH, HOME, ItemOptions(ardupilot_home=True))
    doc = plan_document(items, HOME, firmware="ardupilot")
    imported = mavsdk_importer["ardupilot"].import_qgroundcontrol_mission_from_string(plan_json(doc))
    _assert_matches_mavsdk(items, imported.mission_items)  # MAVSDK re-creates the same home at seq 0


def test_mavsdk_importer_reads_written_file(mavsdk_importer, tmp_path):
    items = stations_to_items(PATH, HOME, ItemOptions(frame="local-ned"))
    path = tmp_path / "local.plan"
    write_plan(path, plan_document(items, HOME))
    imported = mavsdk_importer["px4"].import_qgroundcontrol_mission(str(path))
    ours, _ = read_plan(path)
    _assert_matches_mavsdk(ours, imported.mission_items)


def test_mavsdk_importer_rejects_garbage(mavsdk_importer):
    from mavsdk.plugins.mission_raw import MissionRawError, MissionRawResult

    with pytest.raises(MissionRawError) as info:
        mavsdk_importer["px4"].import_qgroundcontrol_mission_from_string("{not a plan")
    assert info.value.result == MissionRawResult.FAILED_TO_PARSE_QGC_PLAN
