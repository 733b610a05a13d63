"""The ROS 2 node graph over real DDS (isolated domain, localhost): launch, lockstep, params, bad input."""

import math
import signal
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from repo_paths import REPO
from ros_graph import CONFIG_DIR, Probe, isolated_domain, nodes
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_bringup.launcher import LaunchError, launch_flight
from rfpid_common.ros_interface import (
    fill_odometry,
    fill_reference,
    joint_values,
    set_stamp,
    stamp_ns,
    topics_markdown_table,
)
from rfpid_common.ros_node_support import RELIABLE
from rfpid_common.state_estimate import StateEstimate, euler_to_quaternion
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

pytestmark = pytest.mark.graph

TICK_NS = 4_000_000  # 250 Hz
HOVER_EST = StateEstimate(0.0, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def figure8_graph(tmp_path_factory):
    """One launched RFPID figure-8 flight, shared by the tests that inspect it."""
    return launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=3, progress=False,
                         log_dir=tmp_path_factory.mktemp("figure8"))


@pytest.mark.slow
def test_launched_graph_flies_figure8_and_equals_headless_to_1e9(figure8_graph):
    graph = figure8_graph.vehicles[0]
    assert graph.status == "ok"
    headless = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "rfpid", seed=3)).run()
    assert headless.status == "ok"
    assert graph.samples.position_m.shape == headless.samples.position_m.shape
    assert np.max(np.abs(graph.samples.position_m - headless.samples.position_m)) <= 1e-9
    assert np.max(np.abs(graph.samples.euler_rad - headless.samples.euler_rad)) <= 1e-9
    assert np.max(np.abs(graph.samples.rotor_command_radps - headless.samples.rotor_command_radps)) <= 1e-9
    for key in ("rmse_m", "length_ratio", "max_error_m"):
        assert graph.metrics[key] == pytest.approx(headless.metrics[key], abs=1e-9)


@pytest.mark.slow
def test_a_variant_with_its_overrides_and_split_seeds_flies_the_graph_equal_to_headless(tmp_path):
    """The variant's overrides and tuned file reach the nodes' parameters, and the two seed streams
    reach the plant (disturbance) and the position loop (RBF initialisation) as headless."""
    args = dict(case="urban", controller="rfpid_const_jacobian_ff", seed=2, duration_s=8.0)
    graph = launch_flight(CONFIG_DIR, args["case"], args["controller"], args["seed"], args["duration_s"], init_seed=5,
                          progress=False, log_dir=tmp_path).vehicles[0]
    headless = ClosedLoop(load_run_setup(CONFIG_DIR, args["case"], args["controller"], args["seed"], args["duration_s"],
                                         init_seed=5)).run()
    assert graph.status == headless.status == "ok"
    assert np.max(np.abs(graph.samples.position_m - headless.samples.position_m)) <= 1e-9
    assert np.max(np.abs(graph.samples.rotor_command_radps - headless.samples.rotor_command_radps)) <= 1e-9


def test_two_vehicles_under_namespaces(tmp_path):
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=3.0, vehicles=2, progress=False,
                           log_dir=tmp_path)
    assert [v.namespace for v in result.vehicles] == ["/uav1", "/uav2"]
    assert all(v.status == "ok" for v in result.vehicles)
    # Different seeds, different drag: not the same flight to the last bit.
    assert not np.array_equal(result.vehicles[0].samples.position_m, result.vehicles[1].samples.position_m)


def test_killing_a_node_makes_the_launcher_fail_naming_it(tmp_path):
    def kill_later(group, env):
        threading.Timer(1.5, lambda: group.nodes["attitude_loop"].signal_group(signal.SIGKILL)).start()

    with pytest.raises(LaunchError) as err:
        launch_flight(CONFIG_DIR, "figure8", "pid", progress=False, log_dir=tmp_path, on_group=kill_later)
    assert "attitude_loop" in str(err.value)
    assert "SIGKILL" in err.value.detail or "-9" in err.value.detail


@pytest.mark.slow
@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_switching_controller_mode_mid_flight_takes_effect(tmp_path, composed):
    """The position loop's parameter service works the same with the nodes in one process."""
    with isolated_domain() as env:
        domain = int(env["ROS_DOMAIN_ID"])
        probe = Probe("mode_switcher")
        gains = {}
        probe.node.create_subscription(JointState, "/position_loop/gains",
                                       lambda m: gains.__setitem__(stamp_ns(m.header.stamp), joint_values(m)), RELIABLE)
        client = probe.node.create_client(SetParameters, "/position_loop/set_parameters")
        outcome = {}

        def fly():
            try:
                outcome["result"] = launch_flight(CONFIG_DIR, "figure8", "pid", duration_s=8.0, domain_id=domain,
                                                  progress=False, log_dir=tmp_path, composed=composed)
            except Exception as exc:  # reported by the assertions below
                outcome["error"] = exc

        thread = threading.Thread(target=fly)
        thread.start()
        try:
            probe.spin_until(lambda: any(t > 1_000_000_000 for t in gains), 60.0, "1 s of flight")
            switch_t = max(gains)
            assert client.wait_for_service(timeout_sec=10.0)
            future = client.call_async(SetParameters.Request(
                parameters=[Parameter("controller", value="fpid").to_parameter_msg()]))
            probe.spin_until(future.done, 10.0, "SetParameters")
            assert future.result().results[0].successful
            probe.spin_until(lambda: not thread.is_alive() or max(gains) > switch_t + 2_000_000_000, 60.0, "2 s more")
        finally:
            thread.join(timeout=120)
            probe.close()
    assert "error" not in outcome, outcome.get("error")
    before = [g for t, g in gains.items() if t <= switch_t]
    after = [g for t, g in gains.items() if t > switch_t + 500_000_000]
    assert before and after
    pid = load_run_setup(CONFIG_DIR, "figure8", "pid").position   # the fixed gains it flew (tuned or not)
    assert all(g["x.kp"] == pid.position_kp[0] and g["x.ki"] == pid.position_ki[0] for g in before)
    assert any(g["x.kp"] != pid.position_kp[0] for g in after) and all(g["x.ki"] > 0.0 for g in after)  # fuzzy kp0/ki0


def test_out_of_range_parameter_is_refused_over_the_service_with_a_reason(tmp_path):
    with nodes(tmp_path, ("position_loop", {"config_dir": str(CONFIG_DIR)})) as (group, probe):
        client = probe.node.create_client(SetParameters, "/position_loop/set_parameters")
        assert client.wait_for_service(timeout_sec=20.0)
        cases = [Parameter("max_tilt_rad", value=3.0), Parameter("controller", value="lqr"),
                 Parameter("position_kp", value=[1.0, -1.0, 1.0]), Parameter("rbf.learning_rate", value=-0.5),
                 Parameter("max_tilt_rad", value=2), Parameter("rbf.hidden_nodes", value=4)]
        future = client.call_async(SetParameters.Request(parameters=[p.to_parameter_msg() for p in cases]))
        probe.spin_until(future.done, 10.0, "SetParameters")
        results = future.result().results
        assert not any(r.successful for r in results)
        reasons = [r.reason for r in results]
        assert "max_tilt_rad" in reasons[0] and "1.5" in reasons[0]
        assert "lqr" in reasons[1]
        assert "position_kp[1]" in reasons[2]
        assert "rbf.learning_rate" in reasons[3]
        # wrong type: an integer for a double, refused by its type (not by the range check, which 2 would fail too)
        assert reasons[4] == "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'", reasons[4]
        assert "read-only" in reasons[5] and "rbf.hidden_nodes" in reasons[5]
        ok = client.call_async(SetParameters.Request(
            parameters=[Parameter("max_tilt_rad", value=0.5).to_parameter_msg()]))
        probe.spin_until(ok.done, 10.0, "SetParameters")
        assert ok.result().results[0].successful


def test_out_of_range_parameter_at_startup_exits_2_with_one_line(tmp_path):
    with nodes(tmp_path, ("position_loop", {"max_tilt_rad": 3.0})) as (group, probe):
        exit_ = group.wait_any(timeout_s=30.0)
    assert exit_ is not None and exit_.returncode == 2
    assert any("max_tilt_rad" in line and "error" in line for line in exit_.tail)


def make_ref(k: int, position=(0.0, 0.0, 1.0)) -> MultiDOFJointTrajectory:
    msg = MultiDOFJointTrajectory()
    sample = SimpleNamespace(position_m=position, velocity_mps=(0.0, 0.0, 0.0), acceleration_mps2=(0.0, 0.0, 0.0),
                             yaw_rad=0.0, yaw_rate_radps=0.0)
    fill_reference(msg, k * TICK_NS, sample, MultiDOFJointTrajectoryPoint, Transform, Twist)
    return msg


def make_odom(k: int, est: StateEstimate = HOVER_EST) -> Odometry:
    msg = Odometry()
    fill_odometry(msg, k * TICK_NS, est)
    return msg


def _latest_status(probe, topic: str) -> dict:
    """Subscribe to a node's latched status topic; returns the dict that fills with its last JSON."""
    import json

    from std_msgs.msg import String

    from rfpid_common.ros_node_support import LATCHED

    status = {}
    probe.node.create_subscription(String, topic, lambda m: (status.clear(), status.update(json.loads(m.data))),
                                   LATCHED)
    return status


def test_position_loop_alone_answers_only_meaningful_inputs_of_its_tick(tmp_path):
    """Finding 2 (issue #12): a far-future stamp, an empty trajectory and a NaN reference are
    refused and counted; none blocks or replaces the valid message of its tick."""
    with nodes(tmp_path, ("position_loop", {"config_dir": str(CONFIG_DIR)})) as (group, probe):
        got = {}
        sub_att = probe.node.create_subscription(
            QuaternionStamped, "/attitude_setpoint",
            lambda m: got.setdefault("att", {}).__setitem__(stamp_ns(m.header.stamp), m), RELIABLE)
        sub_thrust = probe.node.create_subscription(
            Vector3Stamped, "/thrust_setpoint",
            lambda m: got.setdefault("thrust", {}).__setitem__(stamp_ns(m.header.stamp), m.vector.z), RELIABLE)
        status = _latest_status(probe, "/position_loop/status")
        pub_odom = probe.node.create_publisher(Odometry, "/odom", RELIABLE)
        pub_ref = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference", RELIABLE)
        probe.spin_until_matched((pub_odom, pub_ref), (sub_att, sub_thrust), 30.0, "position loop matched")
        far = make_odom(0)
        far.header.stamp.sec = 2147483647            # the probe's stamp: 68 years ahead
        pub_odom.publish(far)
        pub_ref.publish(MultiDOFJointTrajectory())   # no points (killed the node before)
        pub_ref.publish(make_ref(0, (1.0, 0.0, 2.0)))   # 1 m ahead in x, 1 m up
        pub_odom.publish(make_odom(0))
        probe.spin_until(lambda: 0 in got.get("thrust", {}), 10.0, "setpoint of tick 0")
        assert got["thrust"][0] > 1.4 * 9.81            # climbs
        q = got["att"][0].quaternion
        assert q.y > 0.0                                # pitches nose down (ENU/FLU) to go +x
        # A NaN reference at the next position tick is refused; the tick waits for a valid one.
        pub_ref.publish(make_ref(5, (math.nan, 0.0, 2.0)))
        pub_odom.publish(make_odom(5))
        probe.spin_until(lambda: status.get("rejected", {}).get("reference", {}).get("non-finite value"), 10.0,
                         "the NaN reference counted")
        assert 5 * TICK_NS not in got.get("thrust", {})
        pub_ref.publish(make_ref(5, (-1.0, 0.0, 2.0)))
        probe.spin_until(lambda: 5 * TICK_NS in got.get("thrust", {}), 10.0, "setpoint of tick 5")
        assert got["att"][5 * TICK_NS].quaternion.y < 0.0   # the valid reference (behind) was used
        probe.spin_until(lambda: status.get("rejected", {}).get("odom"), 10.0, "status")
        assert status["rejected"] == {"odom": {"stamp outside the lockstep window": 1},
                                      "reference": {"empty or malformed message": 1, "non-finite value": 1}}
        assert status["inbox_high_water"]["odom"] == 1


def test_attitude_loop_alone_answers_and_a_bad_setpoint_never_reaches_the_rotors(tmp_path):
    with nodes(tmp_path, ("attitude_loop", None)) as (group, probe):
        cmds = {}
        sub_cmd = probe.node.create_subscription(
            JointState, "/rotor_command", lambda m: cmds.__setitem__(stamp_ns(m.header.stamp), list(m.velocity)),
            RELIABLE)
        status = _latest_status(probe, "/attitude_loop/status")
        pub_odom = probe.node.create_publisher(Odometry, "/odom", RELIABLE)
        pub_att = probe.node.create_publisher(QuaternionStamped, "/attitude_setpoint", RELIABLE)
        pub_thrust = probe.node.create_publisher(Vector3Stamped, "/thrust_setpoint", RELIABLE)
        probe.spin_until_matched((pub_odom, pub_att, pub_thrust), (sub_cmd,), 30.0, "attitude loop matched")

        def setpoint(k, quaternion, thrust=None):   # thrust None: the tick's thrust was sent already
            a, t = QuaternionStamped(), Vector3Stamped()
            set_stamp(a.header.stamp, k * TICK_NS)
            set_stamp(t.header.stamp, k * TICK_NS)
            a.quaternion.w, a.quaternion.x, a.quaternion.y, a.quaternion.z = quaternion
            pub_att.publish(a)
            if thrust is not None:
                t.vector.z = thrust
                pub_thrust.publish(t)

        def fly(ticks):  # as the plant does: odometry k+1 only once command k is out
            for k in ticks:
                pub_odom.publish(make_odom(k))
                probe.spin_until(lambda: k * TICK_NS in cmds, 10.0, f"command of tick {k}")

        setpoint(0, euler_to_quaternion(0.2, 0.0, 0.0), 14.0)
        pub_odom.publish(make_odom(1))                    # not the tick being computed: refused
        fly(range(5))
        w = cmds[0]
        assert all(0.0 < c < 1006.6 for c in w) and (w[0] + w[3]) > (w[1] + w[2])  # rolls right: left rotors faster
        setpoint(5, (math.nan, 0.0, 0.0, 0.0), 14.0)      # refused: non-finite
        setpoint(5, (0.0, 0.0, 0.0, 0.0), 14.0)           # refused: zero-norm quaternion
        pub_odom.publish(make_odom(5))
        probe.spin_until(lambda: status.get("rejected", {}).get("attitude_setpoint", {}).get("not a unit quaternion"),
                         10.0, "the zero quaternion counted")
        assert 5 * TICK_NS not in cmds                     # tick 5 waits for a valid setpoint of tick 5
        # The valid attitude completes tick 5 (its thrust came with the refused ones): another thrust
        # for tick 5 sent with it could arrive after the tick is computed, and be refused for that.
        setpoint(5, euler_to_quaternion(0.2, 0.0, 0.0))
        probe.spin_until(lambda: 5 * TICK_NS in cmds, 10.0, "command of tick 5")
        fly(range(6, 10))
        assert all(math.isfinite(c) for v in cmds.values() for c in v)
        assert (cmds[9 * TICK_NS][0] + cmds[9 * TICK_NS][3]) > (cmds[9 * TICK_NS][1] + cmds[9 * TICK_NS][2])
        probe.spin_until(lambda: "odom" in status.get("rejected", {}), 10.0, "status")
        assert status["rejected"] == {"attitude_setpoint": {"non-finite value": 1, "not a unit quaternion": 1},
                                      "odom": {"stamp outside the lockstep window": 1}}


def test_plant_alone_steps_only_on_a_valid_command_of_its_tick_and_counts_every_other(tmp_path):
    """Finding 5 (issue #12): past, negative, off-tick and future stamps are all counted."""
    with nodes(tmp_path, ("plant", None)) as (group, probe):
        odom = {}
        probe.node.create_subscription(Odometry, "/odom", lambda m: odom.__setitem__(stamp_ns(m.header.stamp), m),
                                       RELIABLE)
        status = _latest_status(probe, "/plant/status")
        pub = probe.node.create_publisher(JointState, "/rotor_command", RELIABLE)
        probe.spin_until(lambda: 0 in odom and pub.get_subscription_count(), 30.0, "tick 0")

        def command(k, speeds, stamp_ns_=None):
            msg = JointState()
            set_stamp(msg.header.stamp, k * TICK_NS if stamp_ns_ is None else stamp_ns_)
            msg.name, msg.velocity = ["rotor_1", "rotor_2", "rotor_3", "rotor_4"], speeds
            pub.publish(msg)

        command(3, [700.0] * 4)                      # a later tick: refused
        command(0, [math.nan, 700.0, 700.0, 700.0])  # NaN: refused, the plant does not step
        command(0, [700.0, 700.0, 700.0, -1.0])      # a negative rotor speed: refused
        command(0, [1e308] * 4)                      # beyond the physical bound: refused
        command(0, [0.0] * 4)                        # valid: steps
        probe.spin_until(lambda: TICK_NS in odom, 10.0, "tick 1")
        assert odom[TICK_NS].pose.pose.position.z == 0.0
        command(0, [0.0] * 4)                        # a repeat of the applied command: ignored, not counted
        command(0, [5.0] * 4)                        # a different command for the applied tick: conflicting
        command(0, [900.0] * 4, stamp_ns_=TICK_NS + 1)   # off the tick grid
        set_negative = JointState(name=["rotor_1", "rotor_2", "rotor_3", "rotor_4"], velocity=[900.0] * 4)
        set_negative.header.stamp.sec = -1           # negative stamp
        pub.publish(set_negative)
        command(1, [900.0] * 4)
        probe.spin_until(lambda: 2 * TICK_NS in odom, 10.0, "tick 2")
        command(0, [900.0] * 4)                      # a past tick
        for k in range(2, 60):
            command(k, [900.0] * 4)
        probe.spin_until(lambda: 60 * TICK_NS in odom, 10.0, "tick 60")
        assert odom[60 * TICK_NS].pose.pose.position.z > 0.0   # full thrust: lifts off
        probe.spin_until(lambda: status.get("tick", 0) >= 0 and status.get("wrong_tick_commands") == 4, 10.0,
                         "the plant's counts")
    assert status["bad_commands"] == 3
    assert status["wrong_tick_commands"] == 4        # later, off-grid, negative, past
    assert status["conflicting_commands"] == 1
    assert status["rejected"]["rotor_command"] == {
        "stamp outside the lockstep window": 1, "non-finite value": 1, "value beyond its physical bound": 2,
        "two different messages for one tick": 1, "stamp not on a tick (or negative)": 2,
        "stamp of a tick already computed": 1}


def test_trajectory_node_streams_the_reference_and_latches_the_route(tmp_path):
    from nav_msgs.msg import Path as PathMsg
    from visualization_msgs.msg import MarkerArray

    from rfpid_common.ros_node_support import LATCHED
    with nodes(tmp_path, ("trajectory", {"case": "urban", "config_dir": str(CONFIG_DIR)})) as (group, probe):
        refs, latched = {}, {}
        sub_ref = probe.node.create_subscription(MultiDOFJointTrajectory, "/reference",
                                                 lambda m: refs.__setitem__(stamp_ns(m.header.stamp), m), RELIABLE)
        probe.node.create_subscription(PathMsg, "/route", lambda m: latched.__setitem__("route", m), LATCHED)
        probe.node.create_subscription(MarkerArray, "/obstacles", lambda m: latched.__setitem__("obstacles", m),
                                       LATCHED)
        pub = probe.node.create_publisher(Odometry, "/odom", RELIABLE)
        probe.spin_until_matched((pub,), (sub_ref,), 30.0, "trajectory node matched")
        probe.spin_until(lambda: "route" in latched and "obstacles" in latched, 30.0, "latched route and obstacles")
        pub.publish(make_odom(0))
        probe.spin_until(lambda: 25 * TICK_NS in refs, 10.0, "reference window")
        assert refs[0].points[0].transforms[0].translation.z == 0.0   # starts at the origin
        assert len(latched["obstacles"].markers) == 12 and len(latched["route"].poses) > 100


@pytest.mark.slow
@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_real_time_mode_paces_the_plant_and_reports_jitter(tmp_path, composed):
    result = launch_flight(CONFIG_DIR, "figure8", "pid", duration_s=3.0, real_time=True, progress=False,
                           log_dir=tmp_path, composed=composed)
    vehicle = result.vehicles[0]
    assert vehicle.status == "ok"
    s = result.summaries()[0]
    for key in ("period_p50_ms", "period_p99_ms", "deadline_misses"):
        assert key in s
    assert s["period_p50_ms"] == pytest.approx(4.0, abs=1.0)   # one 250 Hz tick, on the wall clock
    assert s["flight_wall_s"] >= 3.0 * 0.95                     # not faster than real time


@pytest.mark.slow
def test_real_time_flies_the_lockstep_controller(tmp_path):
    """Real time differs from lockstep only by real latency (measured: 0.2 mm of RMSE on the
    figure-8), not by pairing odometry with a reference streamed ahead (that lead of 80-100 ms made
    the real-time RMSE 25 % lower, 0.27 against 0.36 m)."""
    vehicle = launch_flight(CONFIG_DIR, "figure8", "pid", duration_s=10.0, real_time=True, progress=False,
                            log_dir=tmp_path).vehicles[0]
    headless = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "pid", duration_s=10.0)).run()
    assert vehicle.status == headless.status == "ok"
    assert vehicle.metrics["rmse_m"] == pytest.approx(headless.metrics["rmse_m"], abs=0.01)


def test_plant_failsafe_when_commands_go_stale(tmp_path):
    """Real time, no controller at all: after command_timeout_s the plant holds the documented
    failsafe (rotors at failsafe_rotor_fraction of hover: a slow descent), counts it, stays finite."""
    import json

    from std_msgs.msg import String

    from rfpid_common.ros_node_support import LATCHED
    # 35 m up: the failsafe descent (a tenth of g at first) takes the plant seconds to the ground,
    # time enough for a probe starved of CPU; what it waits for is a rotor message of tick 300 or
    # later (after the 0.1 s timeout), not a count of messages, which a slow reader may miss.
    params = {"real_time": True, "initial_position_m": [0.0, 0.0, 35.0], "command_timeout_s": 0.1}
    with nodes(tmp_path, ("plant", params)) as (group, probe):
        rotors, status = {}, {}
        probe.node.create_subscription(JointState, "/rotor_speeds",
                                       lambda m: rotors.__setitem__(stamp_ns(m.header.stamp), list(m.velocity)),
                                       RELIABLE)
        probe.node.create_subscription(String, "/plant/status", lambda m: status.update(json.loads(m.data)), LATCHED)
        probe.node.create_publisher(JointState, "/rotor_command", RELIABLE)  # a publisher, never publishing
        probe.spin_until(lambda: status.get("failsafe_steps", 0) > 0 and rotors and max(rotors) >= 300 * TICK_NS,
                         30.0, "failsafe")
    hover = math.sqrt(1.4 * 9.81 / (4 * 1.105e-5))
    last = rotors[max(rotors)]
    assert all(c == pytest.approx(0.95 * hover, rel=0.02) for c in last)
    assert status["state"] == "running"


def rfpid_flight_inputs(position_ticks: int):
    """(odometry estimate, reference sample) at the first ``position_ticks`` position ticks of a
    headless RFPID figure-8 flight: inputs under which the RBF compensation k1 moves off 0."""
    loop = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "rfpid", seed=0,
                                     duration_s=position_ticks * 5 * TICK_NS / 1e9))
    inputs, update = [], loop.position_loop.update

    def record(est, ref):
        inputs.append((est, ref))
        return update(est, ref)

    loop.position_loop.update = record
    loop.run()
    return inputs[:position_ticks]


def test_position_loop_services_reset_and_switch_adaptation(tmp_path):
    """Each service does what it says, seen on what the node publishes (stamped with the tick):
    reset_rbf puts the identifier back to its start (k1 = 0, Jacobian 0, no prediction yet);
    enable_adaptation false freezes k1 at 0 so the gains in use are the fuzzy k0; and
    reset_integrators makes the loop answer a state as a fresh loop does."""
    from rcl_interfaces.srv import GetParameters
    from std_srvs.srv import SetBool, Trigger
    every = 5  # attitude ticks per position tick (config/timing.yaml: 250 Hz / 50 Hz)
    flight = rfpid_flight_inputs(45)
    with nodes(tmp_path, ("position_loop", {"config_dir": str(CONFIG_DIR), "controller": "rfpid"})) as (group, probe):
        got = {name: {} for name in ("thrust", "att", "gains", "fuzzy", "rbf")}

        def keep(name, value):
            return lambda m: got[name].__setitem__(stamp_ns(m.header.stamp), value(m))

        subs = [
            probe.node.create_subscription(Vector3Stamped, "/thrust_setpoint", keep("thrust", lambda m: m.vector.z),
                                           RELIABLE),
            probe.node.create_subscription(QuaternionStamped, "/attitude_setpoint",
                                           keep("att", lambda m: (m.quaternion.w, m.quaternion.x, m.quaternion.y,
                                                                  m.quaternion.z)), RELIABLE),
            *(probe.node.create_subscription(JointState, f"/position_loop/{name}", keep(name, joint_values), RELIABLE)
              for name in ("gains", "fuzzy", "rbf")),
        ]
        pub_odom = probe.node.create_publisher(Odometry, "/odom", RELIABLE)
        pub_ref = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference", RELIABLE)
        enable = probe.node.create_client(SetBool, "/position_loop/enable_adaptation")
        reset_rbf = probe.node.create_client(Trigger, "/position_loop/reset_rbf")
        reset_int = probe.node.create_client(Trigger, "/position_loop/reset_integrators")
        get = probe.node.create_client(GetParameters, "/position_loop/get_parameters")
        for client in (enable, reset_rbf, reset_int, get):
            assert client.wait_for_service(timeout_sec=20.0)
        probe.spin_until_matched((pub_odom, pub_ref), subs, 30.0, "position loop matched")

        def call(client, request):
            future = client.call_async(request)
            probe.spin_until(future.done, 10.0, "service")
            return future.result()

        def tick(n, est, ref):
            """Position tick n: odometry and reference in, everything the node publishes for it out."""
            t_ns = n * every * TICK_NS
            msg = MultiDOFJointTrajectory()
            fill_reference(msg, t_ns, ref, MultiDOFJointTrajectoryPoint, Transform, Twist)
            pub_ref.publish(msg)
            pub_odom.publish(make_odom(n * every, est))
            probe.spin_until(lambda: all(t_ns in series for series in got.values()), 10.0, f"outputs of tick {n}")
            return {name: series[t_ns] for name, series in got.items()}

        def k1(out):
            return [out["rbf"][f"{a}.{g}1"] for a in "xyz" for g in ("kp", "ki", "kd")]

        def gains_are_fuzzy(out):
            return all(out["gains"][f"{a}.{g}"] == out["fuzzy"][f"{a}.{g}0"] for a in "xyz" for g in ("kp", "ki", "kd"))

        # Adapting: the compensation has moved off zero after 20 position ticks of flight.
        for n in range(20):
            out = tick(n, *flight[n])
        assert any(v != 0.0 for v in k1(out)), k1(out)

        # reset_rbf: the next tick starts from the initial network (zero weights: k1 = 0, Jacobian 0,
        # no prediction to compare yet, reset count 0), so the gains in use are the fuzzy ones.
        reply = call(reset_rbf, Trigger.Request())
        assert reply.success and reply.message == "RBF networks reset (3)"
        out = tick(20, *flight[20])
        assert k1(out) == [0.0] * 9
        assert all(out["rbf"][f"{a}.{key}"] == 0.0 for a in "xyz"
                   for key in ("rbf_jacobian", "identification_error", "resets"))
        assert gains_are_fuzzy(out)
        for n in range(21, 40):
            out = tick(n, *flight[n])
        assert any(v != 0.0 for v in k1(out)), k1(out)  # learning again

        # enable_adaptation false: k1 frozen at 0 from the next tick on, gains = fuzzy k0.
        assert call(enable, SetBool.Request(data=False)).success
        assert call(get, GetParameters.Request(names=["adaptation_enabled"])).values[0].bool_value is False
        for n in range(40, 45):
            out = tick(n, *flight[n])
            assert k1(out) == [0.0] * 9, (n, k1(out))
            assert gains_are_fuzzy(out), n

        # reset_integrators: with k1 = 0 the gains depend on (e, ė) only, so a loop with its
        # integrators reset answers one state exactly as it did right after the previous reset,
        # while without a reset the integrals (position ki0 > 0, velocity ki > 0) change the answer.
        ref = SimpleNamespace(position_m=(0.1, 0.0, 1.1), velocity_mps=(0.0, 0.0, 0.0),
                              acceleration_mps2=(0.0, 0.0, 0.0), yaw_rad=0.0, yaw_rate_radps=0.0)
        reply = call(reset_int, Trigger.Request())
        assert reply.success and reply.message == "cascade position law reset"
        fresh = tick(45, HOVER_EST, ref)
        integrated = tick(46, HOVER_EST, ref)
        assert integrated["thrust"] != fresh["thrust"] and integrated["att"] != fresh["att"]
        assert call(reset_int, Trigger.Request()).success
        again = tick(47, HOVER_EST, ref)
        assert again["thrust"] == fresh["thrust"] and again["att"] == fresh["att"]
        assert again["gains"] == fresh["gains"]


def test_readme_topic_table_is_the_contract():
    """docs/reference.md documents the topics exactly as ``ros_interface.TOPICS`` declares them."""
    assert topics_markdown_table() in (REPO / "docs" / "reference.md").read_text()
