"""A watcher, a stray message or another graph never corrupts, stalls or silently passes a flight
(issue #12, findings 1, 2, 3 and 5), and a fuzz test over real DDS.

Every flight here is launched through the real node graph (isolated domain, localhost) and
compared with the headless flight of the same configuration and seed, computed in this process
by :class:`ClosedLoop` (an independent path: no DDS, no node code).
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from ros_graph import CONFIG_DIR, Probe, isolated_domain, nodes
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_bringup.launcher import launch_flight
from rfpid_common.ros_interface import fill_odometry, fill_reference, stamp_ns
from rfpid_common.ros_node_support import LATCHED, OFF_GRID, OUTSIDE_WINDOW, PAST_TICK, RELIABLE
from rfpid_common.state_estimate import StateEstimate
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

pytestmark = pytest.mark.graph

TICK_NS = 4_000_000
DURATION_S = 2.0


@pytest.fixture(scope="module")
def headless_pid():
    flight = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=DURATION_S)).run()
    assert flight.status == "ok"
    return flight


def assert_equals_headless(vehicle, headless) -> None:
    assert vehicle.status == "ok", vehicle.status
    assert vehicle.samples.position_m.shape == headless.samples.position_m.shape
    assert np.max(np.abs(vehicle.samples.position_m - headless.samples.position_m)) <= 1e-9
    assert np.max(np.abs(vehicle.samples.rotor_command_radps - headless.samples.rotor_command_radps)) <= 1e-9


class Shooter:
    """A foreign node in the flight's domain that publishes on the graph's inputs from a thread,
    each shot stamped relative to the newest odometry tick it has seen."""

    def __init__(self, name: str = "stray"):
        self.probe = Probe(name)
        node = self.probe.node
        self.tick = 0
        self.pubs = {"odom": node.create_publisher(Odometry, "/odom", RELIABLE),
                     "reference": node.create_publisher(MultiDOFJointTrajectory, "/reference", RELIABLE),
                     "attitude_setpoint": node.create_publisher(QuaternionStamped, "/attitude_setpoint", RELIABLE),
                     "thrust_setpoint": node.create_publisher(Vector3Stamped, "/thrust_setpoint", RELIABLE),
                     "rotor_command": node.create_publisher(JointState, "/rotor_command", RELIABLE)}
        node.create_subscription(Odometry, "/odom", self._on_odom, RELIABLE)
        self.reference_ticks: list[int] = []    # of every reference heard (the graph's and ours)
        self.own_reference_ticks: set[int] = set()
        self.own_odom_stamps_ns: set[int] = set()
        node.create_subscription(MultiDOFJointTrajectory, "/reference",
                                 lambda m: self.reference_ticks.append(stamp_ns(m.header.stamp) // TICK_NS), RELIABLE)
        self.shots: list[tuple] = []
        self.fired = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _on_odom(self, msg) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if t_ns in self.own_odom_stamps_ns or t_ns % TICK_NS:   # our own stray stamps, not the plant's progress
            return
        # Any later tick counts: under load this thread may take its first odometry 50+ ticks in
        # (keep-last queue), and a window around the last one seen then left it at 0, firing nothing.
        self.tick = max(self.tick, t_ns // TICK_NS)

    def start(self, shots, period_s: float = 0.01) -> None:
        self.shots = list(shots)

        def run():
            i = 0
            while not self._stop.is_set():
                self.probe.executor.spin_once(timeout_sec=period_s)
                if i < len(self.shots) and self.tick > 0:
                    topic, msg = make_shot(*self.shots[i], self.tick)
                    if topic == "reference":
                        self.own_reference_ticks.add(stamp_ns(msg.header.stamp) // TICK_NS)
                    if topic == "odom":
                        self.own_odom_stamps_ns.add(stamp_ns(msg.header.stamp))
                    if topic not in self.pubs:  # a forged plant status: only a shooter that forges one publishes it
                        self.pubs[topic] = self.probe.node.create_publisher(String, "/plant/status", LATCHED)
                    self.pubs[topic].publish(msg)
                    self.fired += 1
                    i += 1
        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def fire_all(self, shots) -> None:
        """Fire every shot now, stamped relative to tick 0 (before the plants start), and wait until
        every matched reader has acknowledged them: nothing depends on this thread's timing."""
        from rclpy.duration import Duration

        for shot in shots:
            topic, msg = make_shot(*shot, 0)
            if topic == "reference":
                self.own_reference_ticks.add(stamp_ns(msg.header.stamp) // TICK_NS)
            if topic not in self.pubs:
                self.pubs[topic] = self.probe.node.create_publisher(String, "/plant/status", LATCHED)
            self.pubs[topic].publish(msg)
            self.fired += 1
        for pub in self.pubs.values():
            assert pub.wait_for_all_acked(Duration(seconds=30)), pub.topic_name

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        self.probe.close()


STAMPS = ("past", "current", "next", "near_future", "position_tick", "far_future", "max_sec", "negative", "off_grid")
CONTENTS = ("nan", "inf", "zero_quaternion", "huge", "empty", "oversized", "valid")
TOPICS = ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command", "plant/status")


def _stamp(kind: str, tick: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp of ``kind`` relative to ``tick``."""
    t_ns = {"past": max(tick - 7, 0), "current": tick, "next": tick + 1, "near_future": tick + 5,
            "position_tick": (tick // 5 + 2) * 5, "far_future": tick + 2500}.get(kind)
    if t_ns is not None:
        return divmod(t_ns * TICK_NS, 1_000_000_000)
    if kind == "max_sec":
        return 2147483647, 0
    if kind == "negative":
        return -5, 0
    return divmod(tick * TICK_NS + 1234, 1_000_000_000)   # off the tick grid


def make_shot(topic: str, stamp: str, content: str, tick: int):
    """The message of one shot: ``content`` is what it carries (``valid``: a plausible message)."""
    bad = {"nan": math.nan, "inf": math.inf, "huge": 1e308}.get(content, 0.0)
    sec, nanosec = _stamp(stamp, tick)
    if topic == "plant/status":
        text = {"valid": '{"state": "ok", "tick": 3, "reason": ""}', "empty": ""}.get(content, '[1, "x"')
        return topic, String(data=text)
    if topic == "odom":
        msg = Odometry()
        fill_odometry(msg, 0, StateEstimate(0.0, (0.0, 0.0, 0.3), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                            (0.0, 0.0, 0.0)))
        if content == "zero_quaternion":
            msg.pose.pose.orientation.w = 0.0
        elif content in ("nan", "inf", "huge"):
            msg.pose.pose.position.x = bad
        elif content in ("empty", "oversized"):
            msg.pose.covariance = [1e308] * 36 if content == "oversized" else [0.0] * 36
            msg.pose.pose.orientation.w = 0.0
    elif topic == "reference":
        msg = MultiDOFJointTrajectory()
        if content != "empty":
            sample = type("S", (), dict(position_m=(0.5, 0.0, 1.0), velocity_mps=(0.0, 0.0, 0.0),
                                        acceleration_mps2=(0.0, 0.0, 0.0), yaw_rad=0.0, yaw_rate_radps=0.0))
            fill_reference(msg, 0, sample, MultiDOFJointTrajectoryPoint, Transform, Twist)
            if content in ("nan", "inf", "huge"):
                msg.points[0].transforms[0].translation.z = bad
            elif content == "zero_quaternion":
                msg.points[0].transforms[0].rotation.w = 0.0
            elif content == "oversized":
                msg.joint_names = ["base_link"] * 5000
                msg.points = msg.points * 50
                msg.points[0].accelerations[0].linear.x = 1e308
    elif topic == "attitude_setpoint":
        msg = QuaternionStamped()
        msg.quaternion.w = {"nan": math.nan, "inf": math.inf, "huge": 1e308, "zero_quaternion": 0.0,
                            "empty": 0.0, "oversized": 3.0}.get(content, 0.9950041652780258)
        msg.quaternion.x = 0.0998334166468281 if content == "valid" else 0.0
    elif topic == "thrust_setpoint":
        msg = Vector3Stamped()
        msg.vector.z = {"nan": math.nan, "inf": math.inf, "huge": 1e308, "zero_quaternion": -5.0,
                        "empty": -1.0, "oversized": 1e6}.get(content, 30.0)
    else:
        msg = JointState()
        msg.name = ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
        msg.velocity = {"nan": [math.nan] * 4, "inf": [math.inf] * 4, "huge": [1e308] * 4,
                        "zero_quaternion": [-1.0] * 4,
                        "empty": [], "oversized": [500.0] * 10000}.get(content, [300.0] * 4)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return topic, msg


def _peak_rss_mb(group) -> float:
    peak = 0.0
    for proc in group.nodes.values():
        try:
            with open(f"/proc/{proc.pid}/status") as f:
                rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
            peak = max(peak, rss / 1024.0)
        except (OSError, StopIteration):
            pass
    return peak


def fly_with(shots, tmp_path, real_time: bool = False, duration_s: float = DURATION_S, before_flight: bool = False):
    """Launch the 2 s PID figure-8 while a Shooter fires ``shots`` (``before_flight``: all of them,
    stamped from tick 0, acknowledged before the plants start); (vehicle, shooter, peak node RSS)."""
    holder = {}

    def on_group(group, env):
        holder["group"] = group
        shooter = Shooter()
        holder["shooter"] = shooter
        # Matched by every reader of the flight (the nodes', the launcher's monitor's; /odom and
        # /reference also the shooter's own), not by one: the shooter's own /odom reader matches its
        # writer at once, and a shot the monitor's reader has not matched yet never reaches it.
        readers = {"odom": 5, "reference": 3, "attitude_setpoint": 2, "thrust_setpoint": 2}
        shooter.probe.spin_until(lambda: all(shooter.pubs[t].get_subscription_count() >= n for t, n in readers.items()),
                                 30.0, "stray publishers matched by the nodes and the monitor")
        if before_flight:
            shooter.fire_all(shots)
        else:
            shooter.start(shots)
        holder["rss"] = []

        def watch():
            while "done" not in holder:
                holder["rss"].append(_peak_rss_mb(group))
                time.sleep(0.5)
        threading.Thread(target=watch, daemon=True).start()

    try:
        result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=duration_s, real_time=real_time,
                               progress=False, log_dir=tmp_path / "logs", on_group=on_group)
    finally:
        holder["done"] = True
        if "shooter" in holder:
            holder["shooter"].close()
    return result.vehicles[0], holder["shooter"], max(holder["rss"] or [0.0])


# ------------------------------------------------------------------ finding 1: passive subscribers
def test_the_start_gate_waits_for_named_nodes_not_for_a_number_of_subscribers(tmp_path):
    """Two subscribers that are not the named ones leave the gate shut; the named one opens it."""
    with nodes(tmp_path, ("plant", {"start_after_nodes": "/attitude_loop"})) as (group, probe):
        ticks = []
        probe.node.create_subscription(Odometry, "/odom", lambda m: ticks.append(stamp_ns(m.header.stamp)), RELIABLE)
        watcher = Probe("echo")   # what `ros2 topic echo /odom` adds: another subscriber
        watcher.node.create_subscription(Odometry, "/odom", lambda m: None, RELIABLE)
        try:
            probe.spin_until(lambda: probe.node.count_subscribers("/odom") >= 2
                                     and probe.node.count_publishers("/odom"),
                             30.0, "plant and subscribers discovered")
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                probe.executor.spin_once(timeout_sec=0.05)
            assert ticks == []                  # a count of two would have opened a count-based gate
            named = Probe("attitude_loop")
            named.node.create_subscription(Odometry, "/odom", lambda m: None, RELIABLE)
            named.node.create_publisher(JointState, "/rotor_command", RELIABLE)
            try:
                probe.spin_until(lambda: ticks, 30.0, "tick 0 once the named node subscribes")
            finally:
                named.close()
        finally:
            watcher.close()
    assert ticks[0] == 0


ECHO = """
import rclpy, sys
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node("echo")
reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
never_matches = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
subs = [node.create_subscription(Odometry, "/odom", lambda m: None, reliable) for _ in range(4)]
subs.append(node.create_subscription(Odometry, "/odom", lambda m: None, never_matches))
print("ready", flush=True)
rclpy.spin(node)
"""


@pytest.mark.slow
def test_passive_subscribers_from_the_start_change_nothing(tmp_path, headless_pid):
    """Finding 1: with `ros2 topic echo /odom`-like subscribers in the domain from the start (a
    process with four reliable ones, enough to open a gate that counts, and one whose QoS can never
    match the plant's), the launch is ok and equals headless."""
    with isolated_domain() as env:
        echo = subprocess.Popen([sys.executable, "-c", ECHO], env=env, stdout=subprocess.PIPE, text=True)
        try:
            assert echo.stdout.readline().strip() == "ready"
            for run in range(2):
                result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=DURATION_S,
                                       domain_id=int(env["ROS_DOMAIN_ID"]), progress=False,
                                       log_dir=tmp_path / f"logs{run}")
                assert_equals_headless(result.vehicles[0], headless_pid)
        finally:
            echo.kill()
            echo.wait()


# ------------------------------------------------------------------ finding 2: stray stamps
@pytest.mark.slow
def test_stray_stamps_empty_and_non_finite_messages_neither_stall_nor_change_the_flight(tmp_path, headless_pid):
    """Finding 2: odometry stamped 68 years or 10 s ahead, NaN/inf at near-future ticks and an empty
    trajectory are refused and counted; the flight equals headless and memory stays bounded."""
    shots = [("odom", "max_sec", "valid"), ("odom", "far_future", "valid"), ("reference", "position_tick", "empty"),
             ("odom", "next", "nan"), ("odom", "near_future", "inf"), ("reference", "position_tick", "nan"),
             ("attitude_setpoint", "next", "nan"),
             ("reference", "far_future", "valid"), ("odom", "negative", "valid"), ("odom", "off_grid", "valid")]
    # Fired before tick 0 and acknowledged: a 2 s flight can be over (0.4 s wall) before a thread
    # firing during it gets the CPU, and a shot stamped ahead of a lagging view of the tick lands
    # in the past (counted as such, not for its content). No rotor command among them: its one
    # reader, the plant, is not up yet (the plant's refusals: the real-time test below, the fuzz).
    vehicle, shooter, rss_mb = fly_with(shots, tmp_path, before_flight=True)
    assert shooter.fired == len(shots)
    assert_equals_headless(vehicle, headless_pid)
    # The trajectory node streamed no reference for ticks nobody will fly (it used to publish
    # from the real tick towards the stray one, 5e11 ticks ahead, until it ran out of memory).
    n_ticks = int(DURATION_S * 250)
    beyond = [k for k in shooter.reference_ticks if k > n_ticks + 1000 and k not in shooter.own_reference_ticks]
    assert beyond == []
    refused = vehicle.rejected_inputs
    assert refused["attitude_loop"]["odom"]["stamp outside the lockstep window"] >= 2
    assert refused["position_loop"]["reference"]["empty or malformed message"] == 1
    assert refused["trajectory"]["odom"]["stamp outside the lockstep window"] >= 2
    assert rss_mb < 300.0, rss_mb


@pytest.mark.slow
def test_a_meaningful_message_for_a_tick_of_the_flight_fails_it_as_cross_talk(tmp_path):
    """A plausible odometry stamped with the next tick (what a second plant would send) cannot be
    told from the real one by its content: the flight fails and says so, never 'ok' with it. The
    shots (odometry for tick 1, a reference for tick 10) are acknowledged by every reader before
    the plant starts, so each is in before the real message of its tick, whatever the load."""
    shots = [("odom", "next", "valid")] * 3 + [("reference", "position_tick", "valid")]
    vehicle, shooter, _ = fly_with(shots, tmp_path, before_flight=True)
    assert shooter.fired == len(shots)
    assert vehicle.status.startswith("cross-talk"), vehicle.status
    assert vehicle.metrics == {} or vehicle.metrics.get("rmse_m") is None


# ------------------------------------------------------------------ finding 3: another graph
def test_a_second_launch_in_the_same_domain_is_refused_with_one_line(tmp_path):
    """Finding 3: two `rfpid launch --domain-id D` at once: the second refuses (exit 2, one line)
    as soon as it sees the first, and the first flies on, instead of both flying with each other's
    messages. Composed, the second's own nodes are up before discovery has seen the other graph,
    so it looks again during its flight (every half second, also while the lockstep graph keeps
    its executor busy); its flight is long enough to outlast discovery on a loaded machine and
    costs nothing when it works."""
    with isolated_domain() as env:
        domain = env["ROS_DOMAIN_ID"]
        first = subprocess.Popen([sys.executable, "-m", "rfpid_bringup.cli", "launch", "--case", "figure8",
                                  "--controller", "pid", "--duration", "900", "--domain-id", domain, "--no-record",
                                  "--log-dir", str(tmp_path / "first")],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            probe = Probe("watch")
            flying = []
            probe.node.create_subscription(Odometry, "/odom", flying.append, RELIABLE)
            try:
                probe.spin_until(lambda: len(flying) > 10, 60.0, "the first graph flying")
                second = subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", "launch", "--case", "figure8",
                                         "--controller", "pid", "--duration", "180", "--domain-id", domain,
                                         "--no-record", "--log-dir", str(tmp_path / "second")],
                                        env=env, capture_output=True, text=True, timeout=300)
                # The first, older launch flies on after the second gave way.
                seen = len(flying)
                probe.spin_until(lambda: len(flying) > seen + 10, 30.0, "the first graph flying on")
                assert first.poll() is None
            finally:
                probe.close()
        finally:
            first.terminate()
            first_err = first.communicate(timeout=30)[1]
    assert second.returncode == 2, (second.stderr[-2000:], first_err[-2000:])
    lines = [line for line in second.stderr.splitlines() if line.strip() and "sim ticks" not in line
             and not line.startswith("rfpid launch: graph: ROS_DOMAIN_ID=")]   # the start's announcement
    assert len(lines) == 1 and "Traceback" not in second.stderr, second.stderr[-2000:]
    assert f"domain {domain} holds another graph" in lines[0]
    assert "holds another graph" not in first_err, first_err[-2000:]


# ------------------------------------------------------------------ finding 5: real time
@pytest.mark.slow
def test_real_time_finite_nonsense_is_refused_and_counted_and_the_vehicle_flies_on(tmp_path):
    """Finding 5: zero-norm quaternions and 1e308 values injected in real time crashed the vehicle
    (tilt 92°) with every counter at 0. Now each is refused by every node it reaches and counted."""
    topics = ("odom", "attitude_setpoint", "thrust_setpoint", "rotor_command", "reference")
    shots = [(topic, "next", content) for content in ("zero_quaternion", "huge") for topic in topics] * 5
    vehicle, shooter, _ = fly_with(shots, tmp_path, real_time=True, duration_s=3.0)
    assert shooter.fired == len(shots)
    # Flew on: "ok" is within the flight envelope (tilt, speed, volume) and the tracking envelope (no
    # lost track), where the old code crashed; how well it tracked depends on the CPU left to the real-time
    # loop (RMSE 0.19 m idle, 2.4 m with the suite's heaviest graph tests beside it), so only finite here.
    assert vehicle.status == "ok", vehicle.status
    assert math.isfinite(vehicle.metrics["rmse_m"])
    refused = vehicle.rejected_inputs
    content_kinds = {"not a unit quaternion", "value beyond its physical bound"}
    stamp_kinds = {PAST_TICK, OUTSIDE_WINDOW, OFF_GRID}
    for node, topic in (("attitude_loop", "odom"), ("attitude_loop", "attitude_setpoint"),
                        ("attitude_loop", "thrust_setpoint"), ("plant", "rotor_command")):
        kinds = refused[node][topic]
        # Every shot it got (10) is refused: for its content when it arrives in time for the tick it
        # names, else for its stamp (a node keeps only the tick it computes next; how many arrive in
        # time depends on the CPU left, none with two busy burners beside the suite). The graph's own
        # late messages are refused for their stamps too, never for their content. That content is
        # refused whatever the timing is shown in lockstep by
        # test_stray_stamps_empty_and_non_finite_messages_neither_stall_nor_change_the_flight.
        assert sum(kinds.values()) >= 10, (node, topic, refused[node])
        assert sum(n for kind, n in kinds.items() if kind in content_kinds) <= 10, (node, topic, refused[node])
        assert set(kinds) <= content_kinds | stamp_kinds, (node, topic, refused[node])


# ------------------------------------------------------------------ fuzz
SHOT = st.tuples(st.sampled_from(TOPICS), st.sampled_from(STAMPS), st.sampled_from(CONTENTS))


@pytest.mark.slow
@settings(max_examples=5, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(shots=st.lists(SHOT, min_size=5, max_size=40))
def test_fuzz_every_input_of_a_lockstep_graph(shots, tmp_path_factory, headless_pid):
    """Random stamps, NaN/inf, zero quaternions, empty and huge messages at every input: the flight
    equals headless, or fails with a stated reason (cross-talk: a plausible message stamped with a
    tick of the flight, or a foreign publisher of the plant's status), with bounded memory."""
    vehicle, shooter, rss_mb = fly_with(shots, tmp_path_factory.mktemp("fuzz"))
    assert rss_mb < 300.0, rss_mb
    plausible = any(content == "valid" and stamp in ("past", "current", "next", "near_future", "position_tick")
                    for topic, stamp, content in shots if topic != "plant/status")
    if vehicle.status == "ok":
        headless = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=DURATION_S)).run()
        assert_equals_headless(vehicle, headless)
    else:   # a plausible message for a tick of the flight, or any foreign publisher of the plant's status
        assert vehicle.status.startswith("cross-talk"), vehicle.status
        assert plausible or any(topic == "plant/status" for topic, _, _ in shots), (vehicle.status, shots)


def test_the_launch_summary_lists_refused_inputs_per_node_topic_and_kind(capsys):
    from rfpid_bringup.launcher import LaunchResult, VehicleResult, print_launch

    setup = load_run_setup(CONFIG_DIR, "figure8", "pid", 0, 1.0)
    refused = {"attitude_loop": {"odom": {"stamp outside the lockstep window": 3, "not a unit quaternion": 1}},
               "plant": {"rotor_command": {"non-finite value": 2}}}
    result = LaunchResult(setup, [VehicleResult("", "ok", None, {}, {"state": "ok"}, 0, refused)], CONFIG_DIR, 0, 1.0)
    print_launch(result, as_json=False)
    out = capsys.readouterr().out
    assert "refused inputs: attitude_loop odom      stamp outside the lockstep window 3, not a unit quaternion 1" in out
    assert "refused inputs: plant rotor_command      non-finite value 2" in out
    print_launch(result, as_json=True)
    import json

    assert json.loads(capsys.readouterr().out)["rejected_inputs"] == refused


# ------------------------------------------------------------------ a flight longer than the monitor's memory
LONG_S = 24.0   # 6 001 ticks: the monitor's first block of 4 096 ticks goes to disk at tick 5 096


@pytest.mark.slow
def test_a_flight_longer_than_the_monitors_memory_equals_headless(tmp_path):
    """The monitor moves the ticks the flight left behind to disk (rfpid_bringup.tick_store); the
    samples it rebuilds from them are the headless flight's, tick for tick."""
    headless = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=LONG_S)).run()
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=4, duration_s=LONG_S, progress=False,
                           log_dir=tmp_path / "logs")
    vehicle = result.vehicles[0]
    assert_equals_headless(vehicle, headless)
    assert np.array_equal(vehicle.samples.thrust_setpoint_n, headless.samples.thrust_setpoint_n)
    assert np.array_equal(vehicle.samples.euler_setpoint_rad, headless.samples.euler_setpoint_rad)

