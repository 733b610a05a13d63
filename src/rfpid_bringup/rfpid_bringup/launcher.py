"""``rfpid launch``: the node graph of one flight, each node its own process (or, ``composed``, all in this one).

What ``ros2 launch`` would do, for machines without it:

1. validate the whole configuration as a headless run does (same files, same
   errors) and take the graph's nodes and their parameters from
   :mod:`rfpid_bringup.graph_description` (which ``launch/rfpid.launch.py``
   hands to ``ros2 launch`` too);
2. pick an isolated ``ROS_DOMAIN_ID`` with localhost-only discovery (unless
   told otherwise) for the nodes and for this process;
3. start the trajectory, position-loop and attitude-loop nodes of every
   vehicle (namespaces ``uav1``, ``uav2``, … when ``vehicles > 1``) with
   ``--ros-args`` (its parameters file, written into the log folder:
   config/*.yaml as the node reads them plus the run's overrides, keyed by
   the node's full name; namespace; ``use_sim_time``), then, once
   their topics are up, the plants, which wait until every subscriber is
   matched before tick 0;
4. watch the flight (a :class:`FlightMonitor` per vehicle in this process),
   showing progress, until each plant reports ``ok`` or ``failed``;
5. tear everything down (SIGINT, then SIGTERM, then SIGKILL after timeouts).
   If a node dies, say which, with its last log lines, stop the rest and fail.

``composed``: step 3 builds the vehicles' nodes in this process instead, on the monitor's
context and executor (:mod:`rfpid_bringup.composed_nodes`); only the recorder gets a process.

The metrics are computed from the published messages by the same function
as ``rfpid run``; in lockstep the flight itself equals the headless one.

Bounds: ``vehicles`` above what this machine can run (:func:`vehicle_limit`:
its CPUs and memory, measured costs below; never more than 29, the 120 DDS
participants one host takes) is refused before anything starts. The start-up
timeout covers starting the processes as well as their connecting. Ctrl-C,
SIGTERM and SIGHUP only set a flag, raised between steps (never inside an
rclpy callback or a starting process) as KeyboardInterrupt or, for the other
two, :class:`~rfpid_bringup.process_supervisor.Terminated` (exit status 143,
129); before the flight the teardown is short (SIGINT, 2 s, SIGTERM, 1 s,
SIGKILL), during it the recorder gets the time to finish its file.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from rfpid_bringup.cli_support import (
    check_domain_id,
    check_foxglove_host,
    check_output_path,
    check_seed_run,
    print_summary,
    to_json,
)
from rfpid_bringup.graph_description import (
    BRIDGE_NODE,
    DEFAULT_START_SPACING_M,
    MONITOR_NODE,
    OWN_PROCESS,
    GraphNode,
    graph_nodes,
    namespaces,
    start_grid,
)
from rfpid_bringup.process_supervisor import NodeExit, ProcessGroup, Terminated, ros_args
from rfpid_bringup.ros_environment import FASTDDS_PROFILE, PROFILES_VARIABLE, isolated_ros_env, pick_domain_id
from rfpid_bringup.vehicle_capacity import check_vehicles
from rfpid_common.config_files import ConfigFileError
from rfpid_common.ros_interface import tick_ns
from rfpid_experiments.flight_metrics import METRIC_KEYS, FlightSamples
from rfpid_experiments.flight_outcome import finite_or_none, judge_flight
from rfpid_experiments.flight_setup import (
    RunSetup,
    actuator_limits,
    load_run_setup,
    obstacle_boxes,
    replaced_note,
    tracking_from_s,
)
from rfpid_recording.recorder_node import ERROR_PREFIX, EXIT_WRITE_FAILED

#: Wall time from starting the graph's nodes to looking for another graph in the domain [s].
DISCOVERY_SETTLE_S = 0.6
#: The recorder is stopped once it holds every message the monitors received (one per tick of each
#: per-tick topic, :meth:`FlightMonitor.recording_floor`) and its heartbeats (``/recorder/recorded``,
#: every ``RECORDER_STATS_INTERVAL_S``) have then carried the same message count for this long [s],
#: for the topics no monitor counts (statuses, the clock): five of the writers' heartbeat periods
#: (100 ms, ``fastdds_profile.xml``), after each of which a reader asks again for a sample whose
#: first delivery failed, so a repair still arrives. Counted on the recorder's heartbeats, not on
#: this process's clock, a recorder that is stopped or starved sends none and is waited for.
RECORDER_SETTLE_S = 0.5
#: A silence between two heartbeats longer than this [s] starts the settling over: the recorder was
#: not running (stopped, starved), and the same count on both sides of it says nothing of what
#: arrived meanwhile (its first heartbeat after a stop comes before the backlog is written).
RECORDER_HEARTBEAT_GAP_S = 1.5


class LaunchError(Exception):
    """The graph could not run: a node died or did not come up. One line plus context."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


@dataclass
class VehicleResult:
    namespace: str
    status: str
    samples: FlightSamples | None
    metrics: dict = field(default_factory=dict)
    plant_status: dict = field(default_factory=dict)
    skipped_ticks: int = 0   # real time: ticks whose messages were not all seen
    rejected_inputs: dict = field(default_factory=dict)   # {node: {topic: {kind: n}}}, non-zero only
    profile: dict = field(default_factory=dict)   # {node: TickProfile.report()}, when profiling


@dataclass
class LaunchResult:
    setup: RunSetup
    vehicles: list[VehicleResult]
    log_dir: Path
    domain_id: int
    wall_s: float
    recording: Path | None = None
    composed: bool = False
    process_cpu_s: dict = field(default_factory=dict)   # {process: CPU s during the flight}, when profiling
    foxglove_url: str | None = None   # where the Foxglove bridge listened (ws://HOST:PORT)

    def summaries(self) -> list[dict]:
        """One ``rfpid run --json``-shaped object per vehicle (plus ``namespace``, ``mode``)."""
        out = []
        for i, v in enumerate(self.vehicles):
            s = {"case": self.setup.case, "controller": self.setup.controller,
                 "scenario": self.setup.scenario.name if self.setup.scenario else "nominal",
                 "seed": self.setup.seed + i,
                 "init_seed": self.setup.init_seed + i,
                 "namespace": v.namespace or "/", "mode": "graph", "composed": self.composed,
                 "sim_duration_s": (float(v.samples.t_s[-1]) if v.samples is not None and len(v.samples.t_s)
                                    else v.plant_status.get("t_s", 0.0)),
                 "status": v.status}
            for k in METRIC_KEYS:
                s[k] = v.metrics.get(k) if v.status == "ok" else None
            for k in ("real_time_factor", "flight_wall_s", "period_p50_ms", "period_p99_ms", "period_max_ms",
                      "deadline_misses", "bad_commands", "failsafe_steps"):
                if k in v.plant_status:
                    s[k] = v.plant_status[k]
            s["skipped_ticks"] = v.skipped_ticks
            s["rejected_inputs"] = v.rejected_inputs
            s["wall_s"] = self.wall_s
            out.append(finite_or_none(s))  # never a NaN or an infinity in a summary (JSON has none)
        return out


@dataclass(frozen=True)
class LaunchOptions:
    """How :func:`launch_flight` flies its flight, beyond what is flown.

    ``record``: MCAP file to record every topic into (a recorder node joins the graph before the
    plants start; the file is finished before teardown). ``on_group(group, env)`` is called once
    the graph (without plants) runs. ``scenario``: a file of ``config/scenarios/`` whose
    disturbances the plant node flies. ``overrides`` ({"node.parameter": value}) go on top of the
    configuration, as in ``rfpid run``. ``profile``: the nodes time their phases
    (:mod:`rfpid_common.tick_profile`); the result holds their sums (``VehicleResult.profile``) and
    every process's CPU time during the flight (``LaunchResult.process_cpu_s``, the launcher itself
    as ``launcher``). ``composed``: the vehicles' nodes run in this process
    (:mod:`rfpid_bringup.composed_nodes`). ``start_spacing_m`` [m], ``start_columns``: the start
    grid placing each vehicle's odom frame in ``map`` (:func:`~rfpid_bringup.graph_description.start_grid`;
    one vehicle sits at the origin). ``foxglove``: a TCP port (0: any free one) for a Foxglove
    bridge on ``foxglove_host`` (:mod:`rfpid_bringup.foxglove_bridge_node`, a process of its own);
    the plants start once it listens, and its URL is in ``LaunchResult.foxglove_url``.
    ``announce(line)`` is told, as soon as each is known, the domain and log folder and the
    Foxglove URL (``rfpid launch`` prints them).
    """

    init_seed: int | None = None
    real_time: bool = False
    vehicles: int = 1
    log_dir: Path | None = None
    domain_id: int | None = None
    localhost_only: bool = True
    progress: bool = True
    record: Path | None = None
    startup_timeout_s: float = 30.0
    stall_timeout_s: float = 30.0
    on_group: Callable | None = None
    scenario: str = "nominal"
    overrides: dict | None = None
    profile: bool = False
    composed: bool = False
    start_spacing_m: float = DEFAULT_START_SPACING_M
    start_columns: int | None = None
    foxglove: int | None = None
    foxglove_host: str = "127.0.0.1"
    announce: Callable[[str], None] | None = None


def launch_flight(config_dir: Path, case: str, controller: str, seed: int = 0, duration_s: float | None = None,
                  **options: Any) -> LaunchResult:
    """Run one flight through the node graph (the module docstring); ``options`` are
    :class:`LaunchOptions`' fields. Every argument is checked before anything starts (each refusal
    one line, ConfigFileError)."""
    return _Launch(config_dir, case, controller, seed, duration_s, LaunchOptions(**options)).run()


# The ROS variables this process sets to join the graph's domain for its monitor (restored at the end).
ROS_ENV_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION", "RMW_FASTRTPS_PUBLICATION_MODE",
                "ROS_LOG_DIR", PROFILES_VARIABLE)


class _Launch:
    """One launch, in named steps: :meth:`prepare` (checks, set-up, domain), :meth:`connect` (this
    process's node and monitors), :meth:`start` (the graph without plants, then the plants),
    :meth:`fly`, :meth:`collect` (each vehicle's samples and outcome), :meth:`stop_recorder`, and
    the teardown in :meth:`run`."""

    def __init__(self, config_dir: Path, case: str, controller: str, seed: int, duration_s: float | None,
                 options: LaunchOptions):
        self.o = options
        self.prepare(config_dir, case, controller, seed, duration_s)

    # ---------------------------------------------------------------- prepare
    def prepare(self, config_dir: Path, case: str, controller: str, seed: int, duration_s: float | None) -> None:
        o = self.o
        check_vehicles(o.vehicles, o.real_time)  # what this machine can run, before anything starts
        start_grid(o.vehicles, o.start_spacing_m, o.start_columns)   # --start-spacing, --start-columns
        if o.foxglove is not None:
            check_foxglove_port(o.foxglove_host, o.foxglove)
        if o.domain_id is not None:
            check_domain_id(o.domain_id)
        for key, first in (("seed", seed), ("init_seed", seed if o.init_seed is None else o.init_seed)):
            if o.vehicles > 1 and isinstance(first, int) and first >= 0:  # vehicle i flies seed + i
                check_seed_run(key, first, o.vehicles,
                               f"the {o.vehicles} vehicles' {key}s (--{key.replace('_', '-')} + i)")
        self.log_dir = Path(o.log_dir or Path("runs") / "logs" / time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()))
        check_output_path(self.log_dir, "log-dir", folder=True)
        self.record = Path(o.record) if o.record is not None else None
        if self.record is not None:
            check_output_path(self.record, "record", folder=False)
            if self.record.exists():
                raise ConfigFileError(f"record: {self.record} exists already (one file per run)")
        self.setup = load_run_setup(config_dir, case, controller, seed, duration_s, init_seed=o.init_seed,
                                    scenario=o.scenario, overrides=o.overrides)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        if self.record is not None:
            self.record.parent.mkdir(parents=True, exist_ok=True)
        self.domain = pick_domain_id() if o.domain_id is None else o.domain_id
        self.announce = o.announce or (lambda line: None)
        if (note := replaced_note(self.setup.replaced)) is not None:
            self.announce(note)
        self.announce(f"graph: ROS_DOMAIN_ID={self.domain}{' (localhost only)' if o.localhost_only else ''}, "
                      f"logs in {self.log_dir}" + (f", recording to {self.record}" if self.record is not None else ""))
        env = isolated_ros_env(self.domain) if o.localhost_only else {**os.environ, "ROS_DOMAIN_ID": str(self.domain)}
        # Fast DDS publishes from the calling thread: a lockstep hop costs one thread switch less
        # (real-time factor 3.4 instead of 2.2 on the 20 s figure-8).
        env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
        env.setdefault(PROFILES_VARIABLE, str(FASTDDS_PROFILE))   # 100 ms heartbeats: a recording completes at once
        # Every node's log lines go into the log folder (rcl's file log), not to the terminal: a node
        # process's output is its log file, and composed nodes log through this process's rcl.
        env["ROS_LOG_DIR"] = str(self.log_dir.resolve())
        self.env = env
        self.graph = graph_nodes(self.setup, real_time=o.real_time, vehicles=o.vehicles, record=self.record,
                                 profile=o.profile, start_spacing_m=o.start_spacing_m, start_columns=o.start_columns,
                                 foxglove=(o.foxglove_host, o.foxglove) if o.foxglove is not None else None)
        self.n_ticks = int(round(self.setup.duration_s / self.setup.timing.tick_s))

    # ---------------------------------------------------------------- connect
    def connect(self) -> None:
        """This process's context, node, monitors and executor, in the graph's enclave (every node of
        this launch and its monitor share one, so graph introspection tells them from any other graph)."""
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from std_msgs.msg import String, UInt64

        from rfpid_bringup.composed_nodes import ComposedNodes
        from rfpid_bringup.flight_monitor import FlightMonitor
        from rfpid_common.ros_node_support import LATCHED

        o, timing = self.o, self.setup.timing
        self.context = rclpy.Context()
        self.enclave = launch_enclave(os.getpid(), time.monotonic_ns())
        rclpy.init(args=["--ros-args", "--enclave", self.enclave, *(["--disable-stdout-logs"] if o.composed else [])],
                   context=self.context)
        node = self.node = Node(MONITOR_NODE.lstrip("/"), context=self.context)
        self.recorded = {"count": -1, "since": 0.0, "heard": 0.0}   # the count, when it was first and last heard
        self.recorded_per_topic: dict[str, int] = {}
        self.bridge_status: dict = {}
        if self.record is not None:
            node.create_subscription(UInt64, "/recorder/recorded", self._on_recorded, LATCHED)
            node.create_subscription(String, "/recorder/recorded_per_topic",
                                     lambda msg: _update_from_json(self.recorded_per_topic, msg.data), LATCHED)
        if o.foxglove is not None:
            node.create_subscription(String, f"{BRIDGE_NODE}/status",
                                     lambda msg: _update_from_json(self.bridge_status, msg.data), LATCHED)
        state_topic = "odom" if self.setup.disturbances.sensor.is_ideal else "ground_truth/odom"
        self.monitors = [FlightMonitor(node, ns, tick_ns(timing.attitude_rate_hz), timing.ticks_per_position_update,
                                       state_topic) for ns in namespaces(o.vehicles)]
        # Ctrl-C, SIGTERM and SIGHUP only set a flag, raised between steps (never inside rclpy or a fork)
        self.interrupt = _Interrupt()
        self.executor = _Spinner(EventsExecutor(context=self.context), self.interrupt, node)
        self.executor.executor.add_node(node)
        self.hosted = ComposedNodes(self.context, self.executor.executor, self.log_dir) if o.composed else None
        self.executor.hosted = self.hosted

    def _on_recorded(self, msg) -> None:
        now = time.monotonic()
        if msg.data != self.recorded["count"] or now - self.recorded["heard"] > RECORDER_HEARTBEAT_GAP_S:
            self.recorded.update(count=msg.data, since=now)
        self.recorded["heard"] = now

    # ---------------------------------------------------------------- start
    def start(self, group: ProcessGroup) -> None:
        """The graph without its plants, connected and alone in its domain; then the plants."""
        o, executor, node = self.o, self.executor, self.node
        files = [(gn, gn.write_params_file(self.log_dir)) for gn in self.graph]
        # Composed, every node but the recorder is built here; the rest are processes.
        composed_here = [(gn, f) for gn, f in files if self.hosted is not None and gn.name not in OWN_PROCESS]
        argvs = [(gn, _node_argv(gn, f, self.enclave)) for gn, f in files if (gn, f) not in composed_here]
        deadline = time.monotonic() + o.startup_timeout_s  # starting the processes counts too
        t_nodes = time.monotonic()
        # The processes first (the recorder, composed): they start while the composed nodes are built here.
        _start(executor, group, [a for a in argvs if not a[0].starts_last], deadline, o.startup_timeout_s)
        for gn, f in composed_here:
            if not gn.starts_last:
                self.hosted.add(gn, f)
        own = {gn.full_name for gn in self.graph if not gn.starts_last} | {MONITOR_NODE}

        def connected() -> bool:
            return own <= graph_names(node, self.enclave) and all(m.connected() for m in self.monitors)
        _wait(executor, group, connected, o.startup_timeout_s, "the graph did not connect", deadline=deadline)
        # Another graph in the domain is seen only once discovery has run (composed, our own
        # nodes are up at once): Fast DDS announces a new participant 5 times, 100 ms apart.
        _wait(executor, group, lambda: time.monotonic() - t_nodes >= DISCOVERY_SETTLE_S, o.startup_timeout_s,
              "discovery did not settle")
        self.refuse_another_graph()
        if o.foxglove is not None:   # the plants start once the bridge listens (its status says where)
            _wait(executor, group, lambda: "url" in self.bridge_status, o.startup_timeout_s,
                  "the Foxglove bridge did not report its address")
            self.announce(f"foxglove: {self.bridge_status['url']} (Foxglove: Open connection → Foxglove WebSocket; "
                          f"layout docs/foxglove_layout.json)")
        if o.on_group is not None:
            o.on_group(group, self.env)
        for gn, f in composed_here:
            if gn.starts_last:
                self.hosted.add(gn, f)
        _start(executor, group, [a for a in argvs if a[0].starts_last], time.monotonic() + o.startup_timeout_s,
               o.startup_timeout_s)

    def refuse_another_graph(self, publishers: bool = True) -> None:
        foreign = foreign_graph(self.node, self.graph, self.enclave, publishers)
        if foreign is not None:
            raise ConfigFileError(f"domain-id: domain {self.domain} holds another graph ({foreign}); "
                                  f"use another --domain-id, or none to get a free one")

    # ---------------------------------------------------------------- fly
    def fly(self, group: ProcessGroup) -> dict[str, float]:
        """The flight, to every plant's end; the CPU seconds of each process during it (``profile``)."""
        o = self.o
        group.sigint_timeout_s, group.sigterm_timeout_s = 5.0, 3.0  # flying: the recorder finishes its file
        cpu_before = _cpu_times(group) if o.profile else {}   # composed: the nodes are the launcher's CPU

        # Discovery under load can take longer than the start's wait: look for another launch (a node
        # with one of our names) again during the flight and after it. A foreign publisher joining
        # mid-flight is cross-talk, which the monitors report as the flight's status.
        def look_for_another_launch() -> None:
            self.refuse_another_graph(publishers=False)

        _fly(self.executor, group, self.monitors, self.n_ticks, o.progress, o.stall_timeout_s, o.real_time,
             look_for_another_launch)
        look_for_another_launch()
        cpu_s = {name: cpu - cpu_before[name] for name, cpu in _cpu_times(group).items() if name in cpu_before}
        self.executor.spin_once(timeout_sec=0.1)  # the nodes' last refusal counts (published within 50 ms)
        return cpu_s

    # ---------------------------------------------------------------- collect
    def collect(self, group: ProcessGroup) -> tuple[list[VehicleResult], dict[str, int]]:
        """Each vehicle's result, and the fewest messages per topic a complete recording holds."""
        results, recording_floor = [], {}
        for m in self.monitors:
            result, floor = self._vehicle_result(group, m)
            results.append(result)
            recording_floor.update(floor)
        return results, recording_floor

    def _vehicle_result(self, group: ProcessGroup, m) -> tuple[VehicleResult, dict[str, int]]:
        from rfpid_bringup.flight_monitor import CrossTalk

        setup = self.setup
        state = m.status.get("state")
        status = "ok" if state == "ok" else m.status.get("reason") or f"plant state {state}"
        last = m.status.get("tick", self.n_ticks)
        # The ticks a headless run logs: all of them, or up to the one before the plant's
        # failure (a failed plant does not publish the tick it failed at).
        flown = last if state == "ok" else last - 1 if state == "failed" else -1
        samples, floor = None, {}
        if flown >= 0:
            if self.o.real_time:  # the last messages in flight may trail the status by a moment
                self.executor.spin_once(timeout_sec=0.5)
            else:
                _wait(self.executor, group, lambda: m.missing(flown) is None, 10.0,
                      lambda: f"the monitor did not get every message ({m.missing(flown)})")
            floor = m.recording_floor(flown)
            try:
                samples = m.samples(flown, setup.timing.tick_s, require_all=not self.o.real_time)
            except CrossTalk as err:
                status = str(err)
        # Lost track and non-finite metrics, judged on the samples as headless and `rfpid
        # analyze` judge them (rfpid_experiments.flight_outcome); cross-talk overrides all.
        outcome = judge_flight(status, samples, setup.tracking, actuator_limits(setup), obstacle_boxes(setup.route),
                               tracking_from_s(setup.route))
        status = m.conflict() or outcome.status
        metrics = outcome.metrics if status == "ok" else {}
        return VehicleResult(m.ns, status, samples, metrics, dict(m.status), m.skipped_ticks, m.rejected_inputs(),
                             m.profiles()), floor

    # ---------------------------------------------------------------- stop the recorder
    def stop_recorder(self, group: ProcessGroup, recording_floor: dict[str, int]) -> None:
        """Let the recorder write what is still in flight, then stop it first (its file is finished)."""
        _wait(self.executor, group, lambda: recording_short_of(recording_floor, self.recorded_per_topic) is None,
              30.0, lambda: f"the recorder did not get every message "
                            f"({recording_short_of(recording_floor, self.recorded_per_topic)})")
        _wait(self.executor, group, lambda: self.recorded["heard"] - self.recorded["since"] > RECORDER_SETTLE_S,
              30.0, "the recorder did not settle")
        group.nodes["recorder"].signal_group(signal.SIGINT)
        _wait(self.executor, GroupIgnoring(group, "recorder"), lambda: not group.nodes["recorder"].running, 30.0,
              "the recorder did not finish its file")

    # ---------------------------------------------------------------- the whole launch
    def run(self) -> LaunchResult:
        from rfpid_bringup.composed_nodes import ComposedNodeError

        t0 = time.monotonic()
        saved_env = {key: os.environ.get(key) for key in ROS_ENV_KEYS}
        for key in ROS_ENV_KEYS:   # this process joins the graph's domain for its monitor
            if key in self.env:
                os.environ[key] = self.env[key]
            else:
                os.environ.pop(key, None)
        self.connect()
        try:
            # Until the flight starts, teardown is quick (nothing to save yet): SIGINT, 2 s, SIGTERM, 1 s, SIGKILL.
            with ProcessGroup(self.log_dir, env=self.env, sigint_timeout_s=2.0, sigterm_timeout_s=1.0) as group:
                self.interrupt.install()   # over the group's SIGTERM / SIGHUP handlers, which raise at once
                self.start(group)
                cpu_s = self.fly(group)
                results, recording_floor = self.collect(group)
                if self.record is not None:
                    self.stop_recorder(group, recording_floor)
        except ComposedNodeError as err:
            raise LaunchError(str(err), err.detail) from None
        finally:
            self._teardown(saved_env)
        self.interrupt.check()  # a Ctrl-C after the last step still stops the caller
        return LaunchResult(self.setup, results, self.log_dir, self.domain, time.monotonic() - t0, self.record,
                            self.o.composed, cpu_s, self.bridge_status.get("url"))

    def _teardown(self, saved_env: dict[str, str | None]) -> None:
        import rclpy

        if self.hosted is not None:
            self.hosted.close()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.interrupt.restore()
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _update_from_json(target: dict, text: str) -> None:
    """``target.update`` with the JSON object ``text`` (a status topic); anything else is ignored."""
    try:
        value = json.loads(text)
    except ValueError:
        return
    if isinstance(value, dict):
        target.update(value)


def check_foxglove_port(host: str, port: int) -> None:
    """Refuse, before anything starts, a Foxglove address this machine cannot listen on (one line):
    a host that is not an address of it, a port outside 0-65535 or one already in use."""
    import socket

    check_foxglove_host(host)
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigFileError(f"foxglove: must be a TCP port in 0-65535 (0: any free port), got {port!r}")
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as a server binds (TIME_WAIT is no conflict)
        try:
            probe.bind((host, port))
        except OSError as err:
            raise ConfigFileError(f"foxglove: cannot listen on {host}:{port} ({err.strerror}); choose another port, "
                                  f"or 0 for any free one") from None


def _cpu_times(group: ProcessGroup) -> dict[str, float]:
    """CPU seconds so far of every node process of ``group``, and of this one (``launcher``)."""
    from rfpid_common.tick_profile import process_cpu_s

    times = {name: process_cpu_s(proc.pid) for name, proc in group.nodes.items()}
    times["launcher"] = process_cpu_s(os.getpid())
    return {name: cpu for name, cpu in times.items() if cpu is not None}


def graph_names(node, enclave: str | None = None) -> set[str]:
    """Full names of the nodes in the domain (only those of ``enclave``, when given)."""
    return {f"{ns.rstrip('/')}/{name}" for name, ns, node_enclave in node.get_node_names_and_namespaces_with_enclaves()
            if enclave is None or node_enclave == enclave}


ENCLAVE_PREFIX = "/rfpid/launch_"


def launch_enclave(pid: int, started_ns: int) -> str:
    """The enclave of every node of one launch: its process id and its start on the host's
    monotonic clock (the same clock for every process of the host)."""
    return f"{ENCLAVE_PREFIX}{pid}_{started_ns}"


def launch_started_ns(enclave: str) -> int | None:
    """When the launch of ``enclave`` started (``launch_enclave``), or None for an enclave that is
    not a launch's."""
    if not enclave.startswith(ENCLAVE_PREFIX):
        return None
    pid, _, started = enclave[len(ENCLAVE_PREFIX):].partition("_")
    return int(started) if pid.isdigit() and started.isdigit() else None


def yields_to(enclave: str, other: str) -> bool:
    """Whether the launch of ``enclave`` gives way to the nodes of enclave ``other`` in one domain:
    to any node that is not a launch's, and to a launch that started earlier (ties: the lower
    enclave name). The younger of two launches refuses; the older flies on."""
    mine, theirs = launch_started_ns(enclave), launch_started_ns(other)
    if theirs is None or mine is None:
        return True
    return (theirs, other) < (mine, enclave)


def foreign_graph(node, graph: list[GraphNode], enclave: str, publishers: bool = True) -> str | None:
    """What in the domain this launch must give way to (``None``: nothing): a node of another
    enclave with one of our names (another launch in the same domain), or (``publishers``) a
    publisher on one of our topics from a node that is not of our enclave — counting only nodes
    this launch yields to (:func:`yields_to`: a younger launch refuses itself when it sees us)."""
    from rfpid_common.ros_interface import TOPICS

    ours = {gn.full_name for gn in graph} | {MONITOR_NODE}
    foreign = {f"{ns.rstrip('/')}/{name}"
               for name, ns, node_enclave in node.get_node_names_and_namespaces_with_enclaves()
               if node_enclave != enclave and yields_to(enclave, node_enclave)}
    if foreign & ours:
        return f"another node named {sorted(foreign & ours)[0]}"
    if not publishers:
        return None
    for ns in {gn.namespace for gn in graph if gn.name == "plant"}:
        for topic in TOPICS:
            name = topic.name if topic.name.startswith("/") else f"{ns}/{topic.name}"
            for info in node.get_publishers_info_by_topic(name):
                full = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                if full in foreign:
                    return f"node {full} publishes {name}"
    return None


#: The longest the launcher's executor runs callbacks before it looks at the flight again [s].
SLICE_S = 0.05


class _Spinner:
    """``spin_once(t)`` that runs every ready callback for ``t`` seconds (the executor's own runs
    just one), inside the executor's loop, in slices of at most :data:`SLICE_S` (a timer on
    ``node`` ends each), sweeping the subscriptions of ``node`` and of the composed nodes between
    slices (``SubscriptionSweep``); raises KeyboardInterrupt after the slice once ``interrupt``
    has seen Ctrl-C."""

    def __init__(self, executor, interrupt: "_Interrupt", node):
        from rclpy.clock import Clock, ClockType
        from rclpy.task import Future

        from rfpid_common.ros_node_support import SubscriptionSweep

        self.executor = executor
        self.interrupt = interrupt
        self.node = node
        self.hosted = None   # the composed nodes (ComposedNodes) whose callbacks this executor runs
        self._sweep = SubscriptionSweep()
        # spin_until_future_complete of a future runs callbacks until it completes or the timeout;
        # the executor looks at its timeout only when no callback is ready, which never happens
        # while a lockstep graph flies in this process, so a steady-clock timer ends each slice.
        self._new_slice = Future
        self._slice = Future()
        node.create_timer(SLICE_S, self._end_slice, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _end_slice(self) -> None:
        if not self._slice.done():
            self._slice.set_result(None)

    def spin_once(self, timeout_sec: float) -> None:
        end = time.monotonic() + timeout_sec
        self.interrupt.check()
        while time.monotonic() < end:
            try:
                self._slice = self._new_slice()
                self.executor.spin_until_future_complete(self._slice, timeout_sec=max(end - time.monotonic(), 0.001))
                self._sweep([self.node, *(self.hosted.nodes.values() if self.hosted is not None else ())])
            except Exception as err:  # noqa: BLE001 - a composed node's callback raised: fail naming it
                if self.hosted is None:
                    raise
                raise self.hosted.failure(self.hosted.node_of(err), "raised", err) from None
            self.interrupt.check()

    def shutdown(self) -> None:
        self.executor.shutdown()


class _Interrupt:
    """SIGINT, SIGTERM and SIGHUP as a flag, raised by :meth:`check` (main thread only): SIGINT as
    KeyboardInterrupt, the others as :class:`~rfpid_bringup.process_supervisor.Terminated`.

    Python raises KeyboardInterrupt at whatever bytecode runs when the signal arrives: inside a
    subscription callback the EventsExecutor is running (after which ``destroy_node`` was seen to
    hang for minutes, all node processes long gone), or inside an at-fork hook of a starting
    process (where CPython prints it as ignored and the launch went on). Here the handler only
    notes the signal and the launcher raises it between steps.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.seen: int | None = None   # the first signal received
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        if self.seen is None:
            self.seen = signum

    def install(self) -> "_Interrupt":
        import threading

        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handler) for sig in self.SIGNALS}
        return self

    def check(self) -> None:
        if self.seen == signal.SIGINT:
            raise KeyboardInterrupt
        if self.seen is not None:
            raise Terminated(self.seen)

    def restore(self) -> None:
        for sig, previous in self._previous.items():
            if signal.getsignal(sig) == self._handler:
                signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous = {}


def _start(executor: _Spinner, group: ProcessGroup, nodes: list, deadline: float, timeout_s: float) -> None:
    """Start ``nodes`` ((GraphNode, argv) pairs), within the start-up time: on a machine short of CPU a
    start waits for its child to be scheduled, and many starts can take minutes."""
    for i, (graph_node, argv) in enumerate(nodes):
        executor.interrupt.check()
        _check_group(group)
        if time.monotonic() > deadline:
            raise LaunchError(f"the graph did not start within {timeout_s:g} s: {i} of {len(nodes)} node processes "
                              f"started (is the machine overloaded?)")
        group.start(graph_node.process_name, argv)
    executor.interrupt.check()


def default_recording(case: str, controller: str, seed: int, folder: Path = Path("runs")) -> Path:
    """runs/<UTC time>_<case>_<controller>_seed<N>.mcap"""
    return folder / f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}_{case}_{controller}_seed{seed}.mcap"


def recording_short_of(floor: Mapping[str, int], recorded: Mapping[str, int]) -> str | None:
    """None when the recorder's per-topic counts reach ``floor`` on every topic, else the first
    topic short of it and by how much (the recorder's counts as it last published them)."""
    for topic, wanted in sorted(floor.items()):
        held = recorded.get(topic, 0)
        if held < wanted:
            return f"{topic}: {held} of at least {wanted} messages"
    return None


class GroupIgnoring:
    """A view of a ProcessGroup whose ``exited()`` ignores one node (stopped on purpose)."""

    def __init__(self, group: ProcessGroup, name: str):
        self.group, self.name = group, name

    def exited(self):
        return [e for e in self.group.exited() if e.name != self.name]


def _node_argv(node: GraphNode, params_file: Path, enclave: str) -> list[str]:
    return [sys.executable, "-m", node.executable.module,
            *ros_args(params_files=[str(params_file)], namespace=node.namespace or None, enclave=enclave)]


def _check_group(group: ProcessGroup) -> None:
    exits = group.exited()
    if exits:
        dead: NodeExit = exits[0]
        said = [line for line in dead.tail if line.startswith(ERROR_PREFIX)]
        if dead.returncode == EXIT_WRITE_FAILED and said:   # a full disk: the flight stops, its line says what is kept
            raise LaunchError(said[-1].removeprefix(ERROR_PREFIX))
        # A node that stopped itself said why in one line (ros_node_support.NodeFailure: e.g. its control law broke).
        why = [line.removeprefix("error: ") for line in dead.tail if line.startswith("error: ")]
        raise LaunchError(f"node '{dead.name}' died ({dead.returncode})" + (f": {why[-1]}" if why else ""), str(dead))


def _wait(executor, group, done, timeout_s: float, what: str, deadline: float | None = None) -> None:
    """Spin until ``done()``; LaunchError when a node dies or at ``deadline`` (default: ``timeout_s`` from now)."""
    deadline = time.monotonic() + timeout_s if deadline is None else deadline
    while not done():
        _check_group(group)
        if time.monotonic() > deadline:
            raise LaunchError(f"{what() if callable(what) else what} within {timeout_s:g} s")
        executor.spin_once(timeout_sec=0.05)


def _fly(executor, group, monitors, n_ticks: int, progress: bool, stall_timeout_s: float, real_time: bool,
         every_half_second=lambda: None) -> None:
    from tqdm import tqdm

    with tqdm(total=n_ticks, desc="sim ticks", unit="tick", file=sys.stderr, disable=not progress,
              mininterval=0.5) as bar:
        last_progress, last_tick = time.monotonic(), -1
        last_look = time.monotonic()
        while any(m.status.get("state") in ("starting", "running") for m in monitors):
            _check_group(group)
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() - last_look >= 0.5:
                every_half_second()
                last_look = time.monotonic()
            tick = min(m.latest_tick for m in monitors)
            if tick > last_tick:
                bar.n = max(tick, 0)
                bar.refresh()
                last_tick, last_progress = tick, time.monotonic()
            elif time.monotonic() - last_progress > stall_timeout_s:
                raise LaunchError(f"the flight stalled at tick {last_tick} for {stall_timeout_s:g} s")


def print_launch(result: LaunchResult, as_json: bool) -> None:
    summaries = result.summaries()
    if as_json:
        print(to_json(summaries[0] if len(summaries) == 1 else {"vehicles": summaries}))
        return
    for s in summaries:
        if len(summaries) > 1:
            print(f"vehicle {s['namespace']}:")
        print_summary(s)
        if "period_p50_ms" in s:
            print(f"  loop period p50 / p99 / max          {s['period_p50_ms']:.3f} / {s['period_p99_ms']:.3f} / "
                  f"{s['period_max_ms']:.3f} ms, deadline misses {s['deadline_misses']}")
        for node, per_topic in s["rejected_inputs"].items():  # what the nodes dropped and counted
            for topic, kinds in per_topic.items():
                counts = ", ".join(f"{kind} {n}" for kind, n in kinds.items())
                print(f"  refused inputs: {node} {topic}      {counts}")
    recorded = f", recorded to {result.recording}" if result.recording else ""
    print(f"graph: domain {result.domain_id}, {result.wall_s:.1f} s wall, logs in {result.log_dir}{recorded}",
          file=sys.stderr)
