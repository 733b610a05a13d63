"""Per-vehicle frames and start positions (issue #15, REP-105 with several robots).

Each node takes its frame ids from its namespace (``ros_interface.vehicle_frames``): ``map`` /
``base_link`` at the root, ``uavN/odom`` / ``uavN/base_link`` under ``/uavN``; the plant says where
its odom frame sits in ``map`` on the latched ``odom_origin``, its place on the launch's start grid
(``graph_description.start_grid``). Expected grids and frames are written out by hand; the
launched graphs are read back from their MCAP recordings with rosbags, an independent reader.
"""

from __future__ import annotations

import dataclasses

import pytest
from bag_helpers import read_all
from ros_graph import CONFIG_DIR

from rfpid_bringup.cli import main
from rfpid_bringup.graph_description import DEFAULT_START_SPACING_M, start_grid
from rfpid_bringup.launcher import launch_flight
from rfpid_common.config_files import ConfigFileError
from rfpid_common.ros_interface import VehicleFrames, vehicle_frames

pytestmark = pytest.mark.graph

SPACING_MESSAGE = "start-spacing: must be a finite number of metres in [0, 1000] (got {})"


# ------------------------------------------------------------------ 1. the start grid, by hand

@pytest.mark.parametrize("vehicles, spacing, columns, expected", [
    (1, 7.0, None, [(0.0, 0.0, 0.0)]),
    (2, 7.0, None, [(0.0, 0.0, 0.0), (7.0, 0.0, 0.0)]),                          # ceil(sqrt 2) = 2 columns
    (3, 2.0, None, [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0)]),         # 2 columns
    (4, 2.5, None, [(0.0, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0, 2.5, 0.0), (2.5, 2.5, 0.0)]),
    (5, 4.0, None, [(0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (8.0, 0.0, 0.0), (0.0, 4.0, 0.0), (4.0, 4.0, 0.0)]),
    (9, 1.0, None, [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0),
                    (2.0, 1.0, 0.0), (0.0, 2.0, 0.0), (1.0, 2.0, 0.0), (2.0, 2.0, 0.0)]),   # exactly 3 x 3
    (5, 3.0, 1, [(0.0, 0.0, 0.0), (0.0, 3.0, 0.0), (0.0, 6.0, 0.0), (0.0, 9.0, 0.0), (0.0, 12.0, 0.0)]),
    (5, 3.0, 5, [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (6.0, 0.0, 0.0), (9.0, 0.0, 0.0), (12.0, 0.0, 0.0)]),
    (5, 3.0, 2, [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0), (3.0, 3.0, 0.0), (0.0, 6.0, 0.0)]),
    (3, 0.0, None, [(0.0, 0.0, 0.0)] * 3),                                        # spacing 0: all at the origin
    (2, 1000.0, None, [(0.0, 0.0, 0.0), (1000.0, 0.0, 0.0)]),                     # the largest spacing
    (1, 5.0, 1, [(0.0, 0.0, 0.0)]),
])
def test_start_grid_is_row_major_from_the_origin(vehicles, spacing, columns, expected):
    assert start_grid(vehicles, spacing, columns) == expected


def test_start_grid_of_ten_has_four_columns():
    grid = start_grid(10, 5.0)      # ceil(sqrt 10) = 4: rows of 4, 4, 2
    assert grid[3] == (15.0, 0.0, 0.0) and grid[4] == (0.0, 5.0, 0.0) and grid[9] == (5.0, 10.0, 0.0)


def test_default_start_spacing_is_five_metres():
    assert DEFAULT_START_SPACING_M == 5.0


@pytest.mark.parametrize("spacing, shown", [
    (float("nan"), "nan"), (float("inf"), "inf"), (float("-inf"), "-inf"), (-1.0, "-1.0"), (-1e-9, "-1e-09"),
    (1000.5, "1000.5"), (1e12, "1000000000000.0"), ("5", "'5'"), (None, "None"), (True, "True")])
def test_start_grid_refuses_a_spacing_outside_0_to_1000_m_in_one_line(spacing, shown):
    with pytest.raises(ConfigFileError) as err:
        start_grid(2, spacing)
    assert str(err.value) == SPACING_MESSAGE.format(shown)


@pytest.mark.parametrize("vehicles, columns", [(3, 0), (3, -1), (3, 4), (1, 2), (4, 2.0), (4, True), (4, "2")])
def test_start_grid_refuses_columns_outside_1_to_n_in_one_line(vehicles, columns):
    with pytest.raises(ConfigFileError) as err:
        start_grid(vehicles, 5.0, columns)
    assert str(err.value) == (f"start-columns: must be an integer in [1, {vehicles}], at most the number of "
                              f"vehicles (got {columns!r})")


def test_start_grid_stays_within_the_plants_odom_origin_bound():
    # 11 vehicles in one column 1000 m apart: the last at y = 10 000 m, the plant's bound exactly
    assert start_grid(11, 1000.0, 1)[-1] == (0.0, 10000.0, 0.0)
    with pytest.raises(ConfigFileError) as err:
        start_grid(12, 1000.0, 1)   # the last at 11 000 m
    assert str(err.value) == ("start-spacing: 12 vehicles 1000 m apart, 1 to a row, reach 11000 m from the origin, "
                              "beyond the plant's bound of 10000 m (odom_origin_m)")


def test_launch_refuses_a_bad_start_grid_before_anything_starts(capsys, tmp_path):
    logs = tmp_path / "logs"
    common = ["launch", "--case", "figure8", "--no-record", "--log-dir", str(logs)]
    for extra, line in [(["--vehicles", "2", "--start-spacing", "nan"], SPACING_MESSAGE.format("nan")),
                        (["--start-spacing", "-3"], SPACING_MESSAGE.format("-3.0")),
                        (["--vehicles", "2", "--start-spacing", "inf"], SPACING_MESSAGE.format("inf")),
                        (["--vehicles", "2", "--start-columns", "3"],
                         "start-columns: must be an integer in [1, 2], at most the number of vehicles (got 3)"),
                        (["--vehicles", "2", "--start-columns", "0"],
                         "start-columns: must be an integer in [1, 2], at most the number of vehicles (got 0)")]:
        code = main(common + extra)
        captured = capsys.readouterr()
        assert code == 2, (extra, captured.out, captured.err)
        assert captured.err.strip() == f"rfpid launch: error: {line}", extra
    assert not logs.exists()   # refused before the log folder, the domain or any node


# ------------------------------------------------------------------ 2. frames from the namespace, by hand

@pytest.mark.parametrize("namespace, odom, base", [
    ("", "map", "base_link"), ("/", "map", "base_link"),
    ("/uav1", "uav1/odom", "uav1/base_link"), ("/uav2", "uav2/odom", "uav2/base_link"),
    ("/uav12", "uav12/odom", "uav12/base_link"), ("/uav2/", "uav2/odom", "uav2/base_link"),
    ("/fleet/uav3", "fleet/uav3/odom", "fleet/uav3/base_link"),
])
def test_vehicle_frames_come_from_the_namespace_without_a_leading_slash(namespace, odom, base):
    frames = vehicle_frames(namespace)
    assert frames == VehicleFrames(odom, base)
    assert (frames.odom, frames.base) == (odom, base)


def test_vehicle_frames_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        vehicle_frames("/uav2").odom = "map"


# ------------------------------------------------------------------ 3. real graphs, read back with rosbags

def assert_frames(messages: dict, ns: str, odom: str, base: str, origin_m) -> None:
    """Every message of vehicle ``ns`` names the frames it should; ``odom_origin`` once, latched."""
    for topic in ("odom", "ground_truth/odom"):
        if topic == "ground_truth/odom" and f"{ns}/{topic}" not in messages:
            continue
        assert messages[f"{ns}/{topic}"], topic
        assert {(m.header.frame_id, m.child_frame_id) for _, m in messages[f"{ns}/{topic}"]} == {(odom, base)}, topic
    for topic, frame in (("imu", base), ("wind", odom), ("attitude_setpoint", odom), ("thrust_setpoint", base)):
        if topic == "wind" and f"{ns}/wind" not in messages:
            continue
        assert messages[f"{ns}/{topic}"], topic
        assert {m.header.frame_id for _, m in messages[f"{ns}/{topic}"]} == {frame}, topic
    references = messages[f"{ns}/reference"]
    assert references and {(m.header.frame_id, tuple(m.joint_names)) for _, m in references} == {(odom, (base,))}
    ((_, route),) = messages[f"{ns}/route"]
    assert route.header.frame_id == odom and len(route.poses) > 100
    assert {pose.header.frame_id for pose in route.poses} == {odom}
    ((log_time, origin),) = messages[f"{ns}/odom_origin"]
    assert origin.header.frame_id == "map"
    assert (origin.header.stamp.sec, origin.header.stamp.nanosec, log_time) == (0, 0, 0)
    p, q = origin.pose.position, origin.pose.orientation
    assert (p.x, p.y, p.z) == origin_m
    assert (q.w, q.x, q.y, q.z) == (1.0, 0.0, 0.0, 0.0)


@pytest.mark.slow
def test_two_launched_vehicles_name_their_own_frames_and_start_apart_on_the_grid(tmp_path):
    """Each node process in its namespace (``--ros-args -r __ns:=/uavN``, as ``ros2 run``); wind
    and a sensor latency make the plants publish ``wind`` and ``ground_truth/odom`` too."""
    path = tmp_path / "two.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=1.0, vehicles=2, record=path,
                           start_spacing_m=7.0, progress=False, log_dir=tmp_path / "logs", scenario="windy",
                           overrides={"plant.sensor.latency_ticks": 1})
    assert [(v.namespace, v.status) for v in result.vehicles] == [("/uav1", "ok"), ("/uav2", "ok")]
    messages = read_all(path)
    assert "/uav1/wind" in messages and "/uav2/ground_truth/odom" in messages
    assert_frames(messages, "/uav1", "uav1/odom", "uav1/base_link", (0.0, 0.0, 0.0))
    assert_frames(messages, "/uav2", "uav2/odom", "uav2/base_link", (7.0, 0.0, 0.0))
    # The grid moves the odom frame, not the flight: both start at the origin of their own frame.
    for ns in ("/uav1", "/uav2"):
        _, first = messages[f"{ns}/ground_truth/odom"][0]
        p = first.pose.pose.position
        assert (p.x, p.y, p.z) == (0.0, 0.0, 0.0), ns
    assert not any(topic.startswith("/odom") or topic == "/reference" for topic in messages)


def test_one_launched_vehicle_keeps_map_and_base_link_and_its_odom_frame_is_map(tmp_path):
    path = tmp_path / "one.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=1.0, record=path, start_spacing_m=7.0,
                           progress=False, log_dir=tmp_path / "logs", composed=True)
    assert [(v.namespace, v.status) for v in result.vehicles] == [("", "ok")]
    messages = read_all(path)
    assert_frames(messages, "", "map", "base_link", (0.0, 0.0, 0.0))
