"""Issue #12, honest failures: a node started alone refuses a bad parameters file in one line.

``python -m <node> --ros-args --params-file F …`` with a missing, malformed, non-UTF-8 or empty
file, or with a value the node refuses (alone or together with another: rates that do not nest,
a vehicle that cannot hover, an unreachable urban goal), exits 2 with one line on stderr naming
the file and the key, and no traceback. At run time the SetParameters service refuses the same
cross-parameter nonsense with a reason.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from obstacle_maps import WALLED_IN_GOAL
from ros_graph import CONFIG_DIR, nodes

from rfpid_bringup.ros_environment import isolated_ros_env

pytestmark = pytest.mark.graph

NODES = {"plant": "rfpid_sim.plant_node", "position_loop": "rfpid_control.position_loop_node",
         "attitude_loop": "rfpid_control.attitude_loop_node", "trajectory": "rfpid_trajectory.trajectory_node"}
SHIPPED = [CONFIG_DIR / name for name in ("uav.yaml", "timing.yaml", "controller.yaml", "routes.yaml")]


def start_alone(node: str, *files: Path, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    """``node`` started alone on ``files``, in an isolated domain. A node that accepted its
    files would spin on: the timeout fails the test."""
    env = isolated_ros_env()
    env["PYTHONUNBUFFERED"] = "1"
    argv = [sys.executable, "-m", NODES[node], "--ros-args"]
    for f in files:
        argv += ["--params-file", str(f)]
    try:
        return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{node} started on {[str(f) for f in files]} instead of refusing them")


def one_line(proc: subprocess.CompletedProcess, *needles: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def section(tmp_path: Path, name: str, node: str, params: dict) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return path


def shipped_with(tmp_path: Path, file: str, old: str, new: str) -> list[Path]:
    """The shipped parameter files with one of them (copied to ``tmp_path``) edited."""
    copy = tmp_path / file
    text = (CONFIG_DIR / file).read_text()
    assert old in text
    copy.write_text(text.replace(old, new, 1))
    return [copy if f.name == file else f for f in SHIPPED]


@pytest.mark.parametrize("node", list(NODES))
def test_missing_params_file(node, tmp_path):
    missing = tmp_path / "nowhere.yaml"
    one_line(start_alone(node, *SHIPPED, missing), str(missing), "not found")


@pytest.mark.parametrize("node", list(NODES))
def test_malformed_params_file(node, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    seed: [1\n")
    one_line(start_alone(node, bad), str(bad), "malformed YAML")


def test_params_file_rcl_cannot_read(tmp_path):
    """Valid YAML but not a parameters file: a value where ros__parameters belongs (rcl refuses it)."""
    bad = tmp_path / "flat.yaml"
    bad.write_text("plant:\n  seed: 3\n")
    one_line(start_alone("plant", bad), str(bad), "plant")


def test_non_utf8_params_file(tmp_path):
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes(b"# \xe9t\xe9\nplant:\n  ros__parameters:\n    seed: 1\n")
    one_line(start_alone("plant", latin1), str(latin1), "UTF-8")


def test_empty_params_file(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    one_line(start_alone("attitude_loop", *SHIPPED, empty), str(empty), "empty file")


def test_rates_that_do_not_nest_name_the_timing_file(tmp_path):
    files = shipped_with(tmp_path, "timing.yaml", "position_rate_hz: 50.0", "position_rate_hz: 33.0")
    one_line(start_alone("position_loop", *files), str(tmp_path / "timing.yaml"), "position_rate_hz", "250")


def test_refused_value_names_the_file_that_set_it(tmp_path):
    mine = section(tmp_path, "mine.yaml", "position_loop", {"seed": 2**31})
    one_line(start_alone("position_loop", *SHIPPED, mine), str(mine), "seed")
    typo = section(tmp_path, "typo.yaml", "attitude_loop", {"angle_kpp": [1.0, 1.0, 1.0]})
    one_line(start_alone("attitude_loop", *SHIPPED, typo), str(typo), "angle_kpp", "unknown parameter")


def test_plant_refuses_a_vehicle_that_cannot_hover(tmp_path):
    files = shipped_with(tmp_path, "uav.yaml", "mass_kg: 1.4", "mass_kg: 15.0")
    one_line(start_alone("plant", *files), str(tmp_path / "uav.yaml"), "mass_kg", "hover")


def test_plant_refuses_a_true_vehicle_that_cannot_hover(tmp_path):
    heavy = section(tmp_path, "heavy.yaml", "plant", {"mismatch": {"mass_factor": 4.0}})
    one_line(start_alone("plant", *SHIPPED, heavy), str(heavy), "mismatch.mass_factor")


def test_plant_refuses_a_duration_beyond_an_hour(tmp_path):
    long = section(tmp_path, "long.yaml", "plant", {"duration_s": 4000.0})
    one_line(start_alone("plant", *SHIPPED, long), str(long), "duration_s")


def test_position_loop_refuses_thrust_min_above_max(tmp_path):
    files = shipped_with(tmp_path, "controller.yaml", "thrust_min_fraction: 0.05", "thrust_min_fraction: 0.95")
    one_line(start_alone("position_loop", *files), str(tmp_path / "controller.yaml"), "thrust_min_fraction")


def test_trajectory_refuses_an_unreachable_urban_goal_naming_the_obstacles_file(tmp_path):
    obstacles = tmp_path / "walled.yaml"
    obstacles.write_text(WALLED_IN_GOAL)
    mine = section(tmp_path, "urban.yaml", "trajectory", {"case": "urban", "urban": {"obstacles_file": str(obstacles)}})
    one_line(start_alone("trajectory", *SHIPPED, mine), str(obstacles), "unreachable")


def test_set_parameters_refuses_thrust_bounds_that_leave_no_room_to_hover(tmp_path):
    """At run time: min above max, and a max below 1.2 x the weight (0.2 x 44.79 N = 8.96 N
    against 13.73 N), are refused with a reason; a sane change is taken."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    with nodes(tmp_path, ("position_loop", {"config_dir": str(CONFIG_DIR)})) as (group, probe):
        client = probe.node.create_client(SetParameters, "/position_loop/set_parameters")
        assert client.wait_for_service(timeout_sec=30.0)

        def set_(*params):
            future = client.call_async(SetParameters.Request(parameters=[p.to_parameter_msg() for p in params]))
            probe.spin_until(future.done, 10.0, "SetParameters")
            return future.result().results

        (above,) = set_(Parameter("thrust_min_fraction", value=0.95))
        assert not above.successful and "thrust_min_fraction" in above.reason, above.reason
        (low,) = set_(Parameter("thrust_max_fraction", value=0.2))
        assert not low.successful and "thrust_max_fraction" in low.reason, low.reason
        (fine,) = set_(Parameter("thrust_max_fraction", value=0.8))
        assert fine.successful, fine.reason


@pytest.mark.parametrize("rule, line", [
    ("controller:=bogus", "error: position_loop: controller: must be one of pid, fpid, rfpid (got 'bogus') "
                          "(from -p controller:=bogus)"),
    ("position_kp:=[-1.0,1.0,1.0]", "error: position_loop: position_kp[0]: must be in [0, 100] (got -1.0) "
                                    "(from -p position_kp:=[-1.0,1.0,1.0])"),
])
def test_a_refused_p_rule_names_its_key_once(rule, line):
    """The node's own check gives the reason with the key in it; the line names the key once."""
    env = isolated_ros_env()
    argv = [sys.executable, "-m", NODES["position_loop"], "--ros-args", "-p", rule]
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=30)
    assert one_line(proc) == line
