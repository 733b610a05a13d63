"""Process supervisor and isolated ROS environment: real processes, real DDS, real signals."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from proc_table import alive

import rfpid_bringup
from rfpid_bringup.process_supervisor import NodeExitedError, ProcessGroup, describe_returncode, ros_args
from rfpid_bringup.ros_environment import (
    CANDIDATE_DOMAIN_IDS,
    FASTDDS_PROFILE,
    PROFILES_VARIABLE,
    VALID_DOMAIN_IDS,
    candidate_domain_ids,
    domain_in_use,
    isolated_ros_env,
    pick_domain_id,
)

PY = sys.executable
STARTUP_S = 30.0  # generous upper bound for rclpy start-up + discovery on a loaded machine


# --------------------------------------------------------------------------- ros_environment


def test_isolated_env_sets_isolation_and_leaves_base_alone():
    base = {"PATH": "/bin", "ROS_DOMAIN_ID": "0", "ROS_LOCALHOST_ONLY": "1", "ROS_STATIC_PEERS": "10.0.0.1",
            "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    env = isolated_ros_env(42, base=base)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert "ROS_LOCALHOST_ONLY" not in env and "ROS_STATIC_PEERS" not in env
    assert env["PATH"] == "/bin"
    assert base["ROS_DOMAIN_ID"] == "0" and "ROS_LOCALHOST_ONLY" in base


def test_isolated_env_gives_the_graph_profile_unless_the_user_has_one():
    assert isolated_ros_env(42, base={})[PROFILES_VARIABLE] == str(FASTDDS_PROFILE)
    assert isolated_ros_env(42, base={PROFILES_VARIABLE: "/mine.xml"})[PROFILES_VARIABLE] == "/mine.xml"


def test_the_graph_profile_sets_a_100_ms_heartbeat_and_a_10_s_shm_health_check_and_nothing_else():
    """Read as Fast DDS reads it: the default data-writer profile's heartbeat period, and the
    default participant's transports (the built-in pair, shared memory with its port health check
    at 10 s). A misspelt element is refused by Fast DDS with an error (the next test), ignored here."""
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    tags = lambda element: [child.tag.split("}")[1] for child in element]  # noqa: E731
    profiles = ET.parse(FASTDDS_PROFILE).getroot().find("d:profiles", ns)
    assert tags(profiles) == ["transport_descriptors", "participant", "data_writer"]
    writer = profiles.find("d:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    assert tags(writer) == ["times"]
    period = writer.find("d:times/d:heartbeatPeriod", ns)
    assert int(period.find("d:sec", ns).text) * 10**9 + int(period.find("d:nanosec", ns).text) == 100_000_000
    transports = {d.find("d:transport_id", ns).text: d for d in profiles.find("d:transport_descriptors", ns)}
    assert {tid: d.find("d:type", ns).text for tid, d in transports.items()} == {"rfpid_shm": "SHM",
                                                                               "rfpid_udp": "UDPv4"}
    assert tags(transports["rfpid_shm"]) == ["transport_id", "type", "healthy_check_timeout_ms"]
    assert int(transports["rfpid_shm"].find("d:healthy_check_timeout_ms", ns).text) == 10_000
    assert tags(transports["rfpid_udp"]) == ["transport_id", "type"]
    participant = profiles.find("d:participant", ns)
    assert participant.get("is_default_profile") == "true"
    rtps = participant.find("d:rtps", ns)
    assert tags(rtps) == ["userTransports", "useBuiltinTransports"]
    assert [t.text for t in rtps.find("d:userTransports", ns)] == ["rfpid_shm", "rfpid_udp"]
    assert rtps.find("d:useBuiltinTransports", ns).text == "false"


@pytest.mark.process
@pytest.mark.parametrize("profile", ["graph", "misspelt"])
def test_fast_dds_reads_the_graph_profile_without_an_error(profile, tmp_path):
    """A node process on the graph's profile: Fast DDS logs no XMLPARSER error (it logs one for a
    copy with one element misspelt, which shows that the check can fail)."""
    path = FASTDDS_PROFILE
    if profile == "misspelt":
        path = tmp_path / "misspelt.xml"
        path.write_text(FASTDDS_PROFILE.read_text().replace("healthy_check_timeout_ms", "healthy_check_timeout"))
    env = {**isolated_ros_env(pick_domain_id()), PROFILES_VARIABLE: str(path)}
    code = ("import rclpy; from std_msgs.msg import String; rclpy.init(); "
            "rclpy.create_node('profile_probe').create_publisher(String, 'probe', 10); print('up')")
    done = subprocess.run([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=60)   # Fast DDS logs its errors on stdout
    assert done.returncode == 0 and done.stdout.endswith("up\n"), done.stdout
    assert ("XMLPARSER" in done.stdout) == (profile == "misspelt"), done.stdout


def test_bootstrap_guard_dropped_without_library_path():
    env = isolated_ros_env(20, base={"_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1"})
    assert "_ROS_WHEELS_BOOTSTRAP_COMPLETE" not in env
    env = isolated_ros_env(20, base={"_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1", "LD_LIBRARY_PATH": "/x"})
    assert env["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] == "1"


@given(st.integers(min_value=-1000, max_value=1000))
def test_domain_id_validity(domain_id):
    if domain_id in VALID_DOMAIN_IDS:
        assert isolated_ros_env(domain_id, base={})["ROS_DOMAIN_ID"] == str(domain_id)
    else:
        with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
            isolated_ros_env(domain_id, base={})


@pytest.mark.process
def test_picked_domain_is_a_candidate_and_skips_a_busy_one(monkeypatch):
    monkeypatch.delenv("RFPID_DOMAIN_IDS", raising=False)   # a test worker's own range
    domain_id = pick_domain_id()
    assert domain_id in CANDIDATE_DOMAIN_IDS
    assert int(isolated_ros_env(base={})["ROS_DOMAIN_ID"]) in CANDIDATE_DOMAIN_IDS
    assert domain_in_use(57, {7400 + 250 * 57 + 10}) and not domain_in_use(57, {7400 + 250 * 58 + 10})
    # Occupy the RTPS port of the domain this pid would start from: the picker must move on.
    pid = 4242
    first = CANDIDATE_DOMAIN_IDS[pid % len(CANDIDATE_DOMAIN_IDS)]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("127.0.0.1", 7400 + 250 * first + 13))
        except OSError:
            pass  # already bound by another participant: the domain is busy either way
        assert domain_in_use(first)
        assert pick_domain_id(pid) != first


def test_a_domain_range_narrows_the_automatic_choice(monkeypatch):
    assert candidate_domain_ids({}) == CANDIDATE_DOMAIN_IDS
    assert candidate_domain_ids({"RFPID_DOMAIN_IDS": " 40-43 "}) == (40, 41, 42, 43)
    # The ids between 101 and 215 are not valid localhost ids: a range across them skips them.
    assert candidate_domain_ids({"RFPID_DOMAIN_IDS": "100-216"}) == (100, 101, 215, 216)
    monkeypatch.setenv("RFPID_DOMAIN_IDS", "70-71")
    assert {pick_domain_id(pid) for pid in range(6)} <= {70, 71}
    for bad in ("40", "a-b", "40-", "120-200", "50-40"):
        with pytest.raises(ValueError, match="RFPID_DOMAIN_IDS"):
            candidate_domain_ids({"RFPID_DOMAIN_IDS": bad})


# --------------------------------------------------------------------------- ros_args


def test_ros_args_standard_syntax():
    assert ros_args() == []
    assert ros_args(params_files=["a.yaml", Path("b.yaml")], remaps={"old": "new"},
                    params={"use_sim_time": True, "gain": 3.0, "n": 2, "mode": "fast"},
                    node_name="plant", namespace="uav1", log_level="debug") == [
        "--ros-args", "--params-file", "a.yaml", "--params-file", "b.yaml",
        "-r", "__node:=plant", "-r", "__ns:=/uav1", "-r", "old:=new",
        "-p", "use_sim_time:=true", "-p", "gain:=3.0", "-p", "n:=2", "-p", 'mode:="fast"',
        "--log-level", "debug", "--",
    ]
    for bad in (5e-324, "a\x00b", {1: 2}):
        with pytest.raises((ValueError, TypeError)):
            ros_args(params={"x": bad})
    assert ros_args(params={"g": np.float64(2.0), "on": np.bool_(True), "k": np.int64(4)}) == [
        "--ros-args", "-p", "g:=2.0", "-p", "on:=true", "-p", "k:=4", "--"]
    assert ros_args(remaps=[("a", "b"), ("c", "d")]) == ["--ros-args", "-r", "a:=b", "-r", "c:=d", "--"]


@contextlib.contextmanager
def _isolated_os_environ(log_dir: Path):
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(), ROS_LOG_DIR=str(log_dir))
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def _parse_with_rcl(argv: list[str], log_dir: Path):
    """Let rcl itself parse ``argv`` (the oracle): node name, a remapped topic, parameter overrides."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.utilities import remove_ros_args
    from std_msgs.msg import String

    with _isolated_os_environ(log_dir):
        ctx = Context()
        rclpy.init(args=argv, context=ctx)
        try:
            node = Node("unnamed", context=ctx, automatically_declare_parameters_from_overrides=True,
                        start_parameter_services=False, enable_rosout=False)
            topic = node.create_publisher(String, "old", 1).topic_name
            params = {name: p.value for name, p in node._parameters.items()}
            name = node.get_fully_qualified_name()
            node.destroy_node()
        finally:
            ctx.try_shutdown()
    return name, topic, params, remove_ros_args(argv)


_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=False, allow_subnormal=False),
    st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12),
)


@pytest.mark.graph
@settings(max_examples=40, deadline=None)
@given(st.dictionaries(st.from_regex(r"\A[a-z][a-z0-9_]{0,8}\Z"), _scalars, max_size=4),
       st.lists(st.floats(allow_nan=False, allow_subnormal=False), min_size=1, max_size=3))
def test_ros_args_round_trip_through_rcl(tmp_path_factory, params, array):
    params = {k: v for k, v in params.items() if k not in ("use_sim_time", "start_type_description_service")}
    params["an_array"] = array
    argv = ["prog", *ros_args(remaps={"old": "new"}, params=params, node_name="n1", namespace="ns"), "tail"]
    name, topic, parsed, rest = _parse_with_rcl(argv, tmp_path_factory.getbasetemp())
    assert name == "/ns/n1" and topic == "/ns/new" and rest == ["prog", "tail"]
    for key, value in params.items():
        got = parsed[key]
        if isinstance(value, list):
            assert list(got) == value
        else:
            assert type(got) is type(value) and got == value


# --------------------------------------------------------------------------- graph of real nodes

TALKER = r"""
import rclpy
from rclpy.node import Node
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String
rclpy.init()
try:
    node = Node("talker")
    pub = node.create_publisher(String, "out", 10)
    count = [0]
    def tick():
        count[0] += 1
        pub.publish(String(data=f"hello {count[0]}"))
        print(f"talker sent {count[0]}", flush=True)
    node.create_timer(0.1, tick)
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
rclpy.try_shutdown()
"""

LISTENER = r"""
import rclpy
from rclpy.node import Node
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String
rclpy.init()
try:
    node = Node("listener")
    print(f"listener domain {node.context.get_domain_id()}", flush=True)
    node.create_subscription(String, "chatter", lambda m: print(f"heard {m.data}", flush=True), 10)
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    print("listener stopped cleanly", flush=True)
rclpy.try_shutdown()
"""


@pytest.mark.graph
def test_nodes_talk_in_isolated_domain_and_unexpected_exit_is_reported(tmp_path):
    env = isolated_ros_env()
    with ProcessGroup(tmp_path, env=env, tail_lines=5) as group:
        talker = group.start("talker", [PY, "-c", TALKER, *ros_args(remaps={"out": "chatter"})])
        listener = group.start("listener", [PY, "-c", LISTENER])
        assert listener.wait_for_output("heard hello", STARTUP_S), listener.tail()
        assert listener.wait_for_output(f"listener domain {env['ROS_DOMAIN_ID']}", 1.0)
        assert group.exited() == [] and group.wait_any(timeout_s=0.0) is None
        # The supervisor has read a line of the talker's (its tail is what the report shows).
        assert talker.wait_for_output("talker sent", STARTUP_S)

        os.kill(talker.pid, signal.SIGKILL)  # an unexpected death
        report = group.wait_any(timeout_s=STARTUP_S)
        assert report is not None and report.name == "talker"
        assert report.returncode == -signal.SIGKILL
        assert 0 < len(report.tail) <= 5 and report.tail[-1].startswith("talker sent")
        assert "'talker'" in str(report) and "SIGKILL" in str(report) and report.tail[-1] in str(report)
        with pytest.raises(NodeExitedError) as err:
            group.check()
        assert [e.name for e in err.value.exits] == ["talker"]
        assert talker.log_path.read_text().count("talker sent") >= len(report.tail)
        assert "XMLPARSER" not in talker.log_path.read_text()  # Fast DDS read the graph's profile

    assert not alive(talker.pid) and not alive(listener.pid)
    assert group.returncodes == {"talker": -signal.SIGKILL, "listener": 0}
    assert "listener stopped cleanly" in listener.log_path.read_text()


GRANDCHILD = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); " \
             "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('grandchild ready', flush=True); time.sleep(600)"


def _sleeper(*ignored: str, spawn_grandchild: bool = False) -> list[str]:
    lines = ["import signal, subprocess, sys, time"]
    lines += [f"signal.signal(signal.{s}, signal.SIG_IGN)" for s in ignored]
    if spawn_grandchild:
        lines.append(f"g = subprocess.Popen([sys.executable, '-c', {GRANDCHILD!r}])")
        lines.append("print('grandchild pid', g.pid, flush=True)")
    lines += ["print('ready', flush=True)", "time.sleep(600)"]
    return [PY, "-c", "\n".join(lines)]


@pytest.mark.process
def test_teardown_escalates_to_sigkill_and_leaves_no_process(tmp_path):
    with ProcessGroup(tmp_path, sigint_timeout_s=0.5, sigterm_timeout_s=0.5, sigkill_timeout_s=5.0) as group:
        polite = group.start("polite", _sleeper())
        no_int = group.start("no_int", _sleeper("SIGINT"))
        stubborn = group.start("stubborn", _sleeper("SIGINT", "SIGTERM", spawn_grandchild=True))
        for node in (polite, no_int, stubborn):
            assert node.wait_for_output("ready", STARTUP_S), node.tail()
        assert stubborn.wait_for_output("grandchild ready", STARTUP_S)
        grandchild = int(next(line for line in stubborn.tail() if line.startswith("grandchild pid")).split()[-1])
        assert alive(grandchild)
    assert group.returncodes == {"polite": -signal.SIGINT, "no_int": -signal.SIGTERM, "stubborn": -signal.SIGKILL}
    for pid in (polite.pid, no_int.pid, stubborn.pid, grandchild):
        assert not alive(pid), pid
    assert group.shutdown() == group.returncodes  # idempotent


@pytest.mark.process
def test_grandchild_left_behind_by_exited_leader_is_killed(tmp_path):
    # The leader exits on SIGINT at once; its grandchild ignores SIGINT and SIGTERM.
    with ProcessGroup(tmp_path, sigint_timeout_s=0.3, sigterm_timeout_s=0.3) as group:
        leader = group.start("leader", _sleeper(spawn_grandchild=True))
        assert leader.wait_for_output("grandchild ready", STARTUP_S)
        grandchild = int(next(line for line in leader.tail() if line.startswith("grandchild pid")).split()[-1])
    assert group.returncodes["leader"] == -signal.SIGINT
    assert not alive(grandchild)


@pytest.mark.process
def test_context_manager_tears_down_on_keyboard_interrupt(tmp_path):
    echoed = []
    with pytest.raises(KeyboardInterrupt):
        with ProcessGroup(tmp_path, echo=lambda name, line: echoed.append((name, line))) as group:
            node = group.start("sleeper", _sleeper())
            assert node.wait_for_output("ready", STARTUP_S)
            raise KeyboardInterrupt
    assert not alive(node.pid)
    assert ("sleeper", "ready") in echoed
    assert group.returncodes == {"sleeper": -signal.SIGINT}
    with pytest.raises(RuntimeError):
        group.start("late", _sleeper())


PARENT = r"""
import sys, time
from rfpid_bringup.process_supervisor import ProcessGroup
with ProcessGroup(sys.argv[1]) as group:
    node = group.start("sleeper", sys.argv[2:])
    assert node.wait_for_output("ready", 30.0)
    print("child", node.pid, flush=True)
    time.sleep(600)
"""


@pytest.mark.process
def test_parent_sigterm_tears_down_children(tmp_path):
    pkg_root = str(Path(rfpid_bringup.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([pkg_root, os.environ.get("PYTHONPATH", "")]))
    parent = subprocess.Popen([PY, "-c", PARENT, str(tmp_path), *_sleeper()], env=env,
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        line = parent.stdout.readline()
        assert line.startswith("child "), line
        child = int(line.split()[1])
        assert alive(child)
        parent.send_signal(signal.SIGTERM)
        assert parent.wait(timeout=STARTUP_S) == 128 + signal.SIGTERM
        assert not alive(child)
    finally:
        if parent.poll() is None:
            os.killpg(parent.pid, signal.SIGKILL)
            parent.wait()
        parent.stdout.close()


def test_describe_returncode():
    assert describe_returncode(0) == "code 0"
    assert describe_returncode(3) == "code 3"
    assert describe_returncode(-9) == "signal SIGKILL (-9)"
