from pathlib import Path

import numpy as np
import pytest

from arrt_mav.world import MissionError, World, Box, check_free_endpoint, load_mission, load_obstacles, parse_mission

PAPER = ["small", "medium", "crowded", "large"]
ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = """
name: t
bounds: {min: [0, 0, 0], max: [10, 10, 10]}
obstacles: [{name: b, min: [4, 4, 4], max: [6, 6, 6]}]
vehicles: [{id: u, start: [0, 0, 0], goal: [10, 10, 10]}]
"""


@pytest.mark.parametrize("name", PAPER)
def test_paper_missions_load_with_table_counts(name):
    mission = load_mission(ROOT / f"missions/paper-{name}.yaml")
    assert len(mission.vehicles) == 3
    assert len(mission.world.boxes) == {"small": 4, "medium": 8, "crowded": 12, "large": 12}[name]
    assert mission.map_name == name
    for box in mission.world.boxes:
        assert all(lo <= hi for lo, hi in zip(box.min_m, box.max_m))


def test_reversed_box_is_normalised_and_plate_kept():
    boxes = {b.name: b for b in load_obstacles(ROOT / "obstacles/paper-medium.yaml")}
    assert boxes["b6"].min_m == (15, 0, 0) and boxes["b6"].max_m == (16, 5, 100)
    assert boxes["b5"].min_m[1] == boxes["b5"].max_m[1] == 5  # zero-thickness plate


def test_good_mission_defaults(tmp_path):
    mission = load_mission(write(tmp_path, GOOD))
    assert mission.planner.algorithm == "adapted-rrt-exgwo"
    assert (mission.planner.population, mission.planner.iterations, mission.planner.stations) == (25, 40, 5)
    assert mission.origin.lat_deg == pytest.approx(47.3977419)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("name: [unclosed", "malformed YAML"),
        (GOOD.replace("name: t\n", ""), "name: missing"),
        (GOOD.replace("max: [10, 10, 10]}", "max: [10, 10]}"), "bounds.max"),
        (GOOD.replace("max: [10, 10, 10]}", "max: [10, 10, -1]}"), "bounds.min[2]"),
        (GOOD.replace("goal: [10, 10, 10]", "goal: [10, 10, .nan]"), "must be finite"),
        (GOOD.replace("goal: [10, 10, 10]", "goal: [10, 10, .inf]"), "must be finite"),
        (GOOD.replace("goal: [10, 10, 10]", "goal: [10, 10, 11]"), "outside the map bounds"),
        (GOOD.replace("goal: [10, 10, 10]", "goal: [5, 5, 5]"), "inside obstacle 'b'"),
        (GOOD.replace("goal: [10, 10, 10]", "goal: [4, 4, 4]"), "inside obstacle 'b'"),  # closed boxes
        (GOOD.replace("goal: [10, 10, 10]", 'goal: [1, "x", 2]'), "expected a number"),
        (GOOD.replace("{id: u, ", "{"), "vehicles[0].id: missing"),
        (GOOD.replace("obstacles: [{name: b, min: [4, 4, 4], max: [6, 6, 6]}]", "obstacles: missing.yaml"), "obstacles: obstacle file"),
        (GOOD + "planner: {population: 2}\n", "planner.population"),
        (GOOD + "planner: {colour: red}\n", "planner.colour: unknown key"),
        (GOOD + "planner: {clearance_m: -1}\n", "planner.clearance_m"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message


def test_clearance_makes_start_near_box_invalid(tmp_path):
    text = GOOD.replace("start: [0, 0, 0]", "start: [3.6, 5, 5]") + "planner: {clearance_m: 0.5}\n"
    with pytest.raises(MissionError, match="with clearance 0.5 m"):
        load_mission(write(tmp_path, text))


def test_world_helpers():
    world = World((0, 0, 0), (10, 10, 10), (Box("b", (1, 1, 1), (2, 2, 2)),), clearance_m=0.5)
    lo, hi = world.box_arrays()
    np.testing.assert_allclose(lo, [[0.5, 0.5, 0.5]])
    np.testing.assert_allclose(hi, [[2.5, 2.5, 2.5]])
    assert world.boxes_containing(np.array([0.5, 0.5, 0.5]))
    assert not world.boxes_containing(np.array([0.49, 0.5, 0.5]))
    assert world.in_bounds(np.array([10, 0, 0])) and not world.in_bounds(np.array([10.1, 0, 0]))


# ---------------------------------------------------------------- unknown keys, limits, located messages


@pytest.mark.parametrize(
    "text, fragment",
    [
        (GOOD + "clearence: 2\n", "clearence: unknown key (did you mean 'planner.clearance_m'?)"),
        (GOOD.replace("{name: b, min:", "{name: b, mn:"), "obstacles[0].mn: unknown key (did you mean 'min'?)"),
        (GOOD.replace("goal: [10, 10, 10]}", "goal: [10, 10, 10], sped: 3}"),
         "vehicles[0].sped: unknown key (did you mean 'speed_mps'?)"),
        (GOOD + "planner: {stattions: 4}\n", "planner.stattions: unknown key (did you mean 'stations'?)"),
        (GOOD.replace("bounds: {min", "bounds: {mini: [0, 0, 0], min"), "bounds.mini: unknown key (did you mean 'min'?)"),
        (GOOD + "origin: {lat: 1, lon: 2, altitude: 3}\n", "origin.altitude: unknown key"),
    ],
)
def test_unknown_keys_are_refused_with_a_suggestion(tmp_path, text, fragment):
    with pytest.raises(MissionError, match=None) as err:
        load_mission(write(tmp_path, text))
    assert fragment in str(err.value) and str(err.value).startswith(str(tmp_path / "m.yaml"))


def test_unknown_key_in_an_obstacle_file(tmp_path):
    write(tmp_path, "boxes: [{name: b, min: [4, 4, 4], max: [6, 6, 6], colour: red}]\n", "obs.yaml")
    mission = write(tmp_path, GOOD.replace("obstacles: [{name: b, min: [4, 4, 4], max: [6, 6, 6]}]", "obstacles: obs.yaml"))
    with pytest.raises(MissionError, match=r"obs.yaml: boxes\[0\].colour: unknown key"):
        load_mission(mission)


def test_fleet_keys_are_known(tmp_path):
    text = GOOD.replace("goal: [10, 10, 10]}", "goal: [10, 10, 10], speed_mps: 3, priority: 1}") + "separation_m: 4\n"
    assert load_mission(write(tmp_path, text)).vehicles[0].id == "u"


@pytest.mark.parametrize(
    "text, fragment",
    [
        (GOOD + "planner: {stations: 100000000}\n", "planner.stations: 100000000 is above the limit of 200"),
        (GOOD + "planner: {population: 100000000}\n", "planner.population: 100000000 is above the limit of 1000"),
        (GOOD + "planner: {iterations: 10000001}\n", "planner.iterations: 10000001 is above the limit of 10000"),
    ],
)
def test_sizes_above_the_limits_are_refused(tmp_path, text, fragment):
    with pytest.raises(MissionError, match=None) as err:
        load_mission(write(tmp_path, text))
    assert fragment in str(err.value)


def test_too_many_vehicles_and_boxes_are_refused_before_parsing_them(tmp_path):
    from arrt_mav.world import LIMITS

    vehicles = ", ".join(f"{{id: u{i}, start: [0, 0, 0], goal: [9, 9, 9]}}" for i in range(LIMITS.vehicles + 1))
    text = "name: t\nbounds: {min: [0, 0, 0], max: [10, 10, 10]}\nvehicles: [" + vehicles + "]\n"
    with pytest.raises(MissionError, match=f"vehicles: {LIMITS.vehicles + 1} vehicles are above the limit"):
        load_mission(write(tmp_path, text))
    # boxes: the count is checked first, so even entries that are not boxes never get parsed
    data = {"name": "t", "bounds": {"min": [0, 0, 0], "max": [10, 10, 10]}, "obstacles": ["x"] * (LIMITS.boxes + 1),
            "vehicles": [{"id": "u", "start": [0, 0, 0], "goal": [9, 9, 9]}]}
    with pytest.raises(MissionError, match=f"obstacles: {LIMITS.boxes + 1} obstacles are above the limit"):
        parse_mission(data, "m.yaml", tmp_path)
    # in a file, the YAML reader stops at its own limit of items in one list, while reading
    text = "name: t\nbounds: {min: [0, 0, 0], max: [10, 10, 10]}\nobstacles: [" + ", ".join(["x"] * (LIMITS.boxes + 1)) \
        + "]\nvehicles: [{id: u, start: [0, 0, 0], goal: [9, 9, 9]}]\n"
    with pytest.raises(MissionError, match=r"m.yaml: line 3 \(obstacles\): more than 100,000 items in one list \(the limit\)"):
        load_mission(write(tmp_path, text))


def test_a_box_entirely_outside_the_bounds_is_an_error_and_one_partly_outside_is_kept(tmp_path):
    outside = GOOD.replace("{name: b, min: [4, 4, 4], max: [6, 6, 6]}", "{name: far, min: [40, 4, 4], max: [60, 6, 6]}")
    with pytest.raises(MissionError, match=r"obstacles\[0\]: box 'far' .* lies entirely outside the map bounds"):
        load_mission(write(tmp_path, outside))
    partly = GOOD.replace("{name: b, min: [4, 4, 4], max: [6, 6, 6]}", "{name: edge, min: [8, 4, 4], max: [60, 6, 6]}")
    assert load_mission(write(tmp_path, partly)).world.boxes[0].name == "edge"


def test_located_messages_for_folders_empty_files_and_missing_obstacle_files(tmp_path):
    with pytest.raises(MissionError, match="is a folder, not a YAML file"):
        load_mission(tmp_path)
    with pytest.raises(MissionError, match=r"empty.yaml: the file is empty"):
        load_mission(write(tmp_path, "", "empty.yaml"))
    missing = GOOD.replace("obstacles: [{name: b, min: [4, 4, 4], max: [6, 6, 6]}]", "obstacles: nope.yaml")
    with pytest.raises(MissionError) as err:
        load_mission(write(tmp_path, missing))
    assert str(err.value).startswith(f"{tmp_path / 'm.yaml'}: obstacles: obstacle file")
    assert "nope.yaml" in str(err.value) and "not found" in str(err.value)


@pytest.mark.parametrize("goal", ["[0, 0, 0]", "[0, 0, 1.0e-12]", "[0.005, 0, 0]"])
def test_a_goal_at_or_within_a_centimetre_of_the_start_is_refused(tmp_path, goal):
    same = GOOD.replace("goal: [10, 10, 10]", f"goal: {goal}")
    with pytest.raises(MissionError, match=r"vehicles\[0\].goal: \[.*\] is within 0.01 m of the start \[0.0, 0.0, 0.0\]"):
        load_mission(write(tmp_path, same))


def test_every_shipped_mission_loads():
    from arrt_mav.resources import data_dir, shipped_missions

    names = shipped_missions()
    assert {"paper-small", "paper-large", "city"} <= set(names)
    for name in names:
        assert load_mission(data_dir("missions") / f"{name}.yaml").vehicles


def test_endpoint_message_prints_plain_numbers() -> None:
    world = World((0, 0, 0), (10, 10, 10), ())
    with pytest.raises(MissionError) as info:
        check_free_endpoint(world, np.array([11.0, 2.0, 3.0]), "vehicles[0].goal", "m.yaml")
    message = str(info.value)
    assert "np.float64" not in message and "[11.0, 2.0, 3.0] is outside the map bounds [0.0, 0.0, 0.0]..[10.0, 10.0, 10.0]" in message
