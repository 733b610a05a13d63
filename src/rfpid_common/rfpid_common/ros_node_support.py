"""What every RFPID node shares: declared parameters from ParamSpec, QoS, lockstep inbox, refused-input counts,
status, main().

This is adapter code (it imports rclpy); the core modules never do.

Parameters: each node declares the specs of its configs with a
ParameterDescriptor (description with units and range; ROS ranges for scalar
numbers) and a set-parameters guard that runs the same ``ParamSpec.check`` as
a headless run, so a value is refused with the same reason at start-up and
through the SetParameters service at run time. A parameter in the node's
params file that the node does not declare is refused at start-up (a typo
must not fall back to a default).

The EventsExecutor of these wheels hangs in ``spin()`` without a timeout; the
nodes spin it in slices, ``spin_until_future_complete`` of a future that never completes with a
timeout: every ready callback runs inside the executor's own loop, without a Python call per
callback as ``spin_once`` has (measured: an in-process round trip 12 instead of 16 µs).
Between slices, :class:`SubscriptionSweep` takes what waits in any subscription: the
EventsExecutor is edge-triggered, and a subscription flooded while its process did not run can
stop getting events with samples waiting in its reader (measured: a recorder frozen for 4 s
mid-flight then recorded none of the position loop's topics, in 1 run of 3).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import sys
import tempfile
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, Iterable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from rfpid_common.cdr_codec import CdrLayoutError, decode_imu, decode_joint_state
from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.message_checks import EMPTY, imu_values_problem, rotor_command_values_problem
from rfpid_common.parameter_spec import ConfigError, ParamSpec, flatten
from rfpid_common.tick_profile import TickProfile

# Every per-tick stream is reliable and keeps STREAM_HISTORY_DEPTH samples on the publisher side.
# A sample whose first delivery fails (a reader's shared-memory port or socket buffer full while
# its process is starved of CPU) is repaired only after the reader's NACK answers the writer's
# next heartbeat (Fast DDS's default: every 3 s; 100 ms with the launcher's profile, but a node
# started alone may run without it), and only while the writer still holds it. At ~1000 ticks
# per wall second, 10000 samples cover the default period with room to spare (measured: node
# memory unchanged, ~75 MB each), as a reader frozen for seconds needs.
STREAM_HISTORY_DEPTH = 10_000
RELIABLE = QoSProfile(depth=STREAM_HISTORY_DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Readers that must not drop what they have not taken yet (the launcher's monitor).
RELIABLE_ALL = QoSProfile(depth=STREAM_HISTORY_DEPTH, history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NodeFailure(Exception):
    """A node that cannot go on (e.g. its control law broke in flight): one line; :func:`run_node`
    prints it, closes the node as on a signal and exits 1."""


class StartupError(Exception):
    """A node cannot start: one line naming the parameter and the reason.

    ``key``: the parameter to blame, whose parameters file (or ``-p`` rule) :func:`run_node`
    names in front of the line; ``source``: the file to blame, when it is known already (an
    obstacles file that no route passes through).
    """

    def __init__(self, message: str, *, key: str | None = None, source: Any = None):
        super().__init__(message)
        self.key, self.source = key, source


def _descriptor(spec: ParamSpec, read_only: bool) -> ParameterDescriptor:
    rng = spec.range_text()
    desc = ParameterDescriptor(description=spec.description + (f"; range {rng}" if rng else ""),
                               read_only=read_only)
    kind = spec.kind
    if (kind == "double" and spec.lo is not None and spec.hi is not None and math.isfinite(spec.lo)
            and math.isfinite(spec.hi)):
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif kind == "int" and spec.lo is not None and spec.hi is not None:
        desc.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    desc.additional_constraints = rng
    return desc


def _ros_default(spec: ParamSpec):
    d = spec.default
    if spec.kind == "double_array":
        return [float(x) for x in d]
    if spec.kind == "string_array":
        return list(d)
    return d


class SpecParameters:
    """Declares ``specs`` on ``node`` and keeps their checked values in ``values``.

    ``on_change(names)`` is called after an accepted run-time change; names in
    ``read_only`` cannot change after start-up. ``validate(values)`` (optional)
    checks a whole candidate set (cross-parameter rules) and raises ConfigError.
    """

    def __init__(self, node: Node, specs: Iterable[ParamSpec], *, read_only: Iterable[str] = (),
                 validate: Callable[[dict[str, Any]], None] | None = None,
                 on_change: Callable[[list[str]], None] | None = None):
        self.node = node
        self.specs = OrderedDict((s.name, s) for s in specs)
        self.read_only = set(read_only)
        self.validate = validate
        self.on_change = on_change
        self.values: dict[str, Any] = {}
        self._starting = True
        node.add_on_set_parameters_callback(self._guard)
        overrides = set(node._parameter_overrides)  # noqa: SLF001 - the values the params files gave this node
        unknown = sorted(overrides - set(self.specs) - {"use_sim_time"})
        if unknown:
            raise StartupError(f"{node.get_name()}: {unknown[0]}: unknown parameter", key=unknown[0])
        for name, spec in self.specs.items():
            try:
                value = node.declare_parameter(name, _ros_default(spec),
                                               _descriptor(spec, name in self.read_only)).value
            except rclpy.exceptions.InvalidParameterTypeException as err:
                raise StartupError(f"{node.get_name()}: {name}: wrong type ({err})".splitlines()[0], key=name) from None
            except rclpy.exceptions.InvalidParameterValueException as err:
                reason = str(err).split("Reason: ", 1)[-1].rsplit(":", 1)[0]
                if not reason.startswith((f"{name}: ", f"{name}[")):   # our guard's reasons name the key already
                    reason = f"{name}: {reason}"
                raise StartupError(f"{node.get_name()}: {reason}", key=name) from None
            try:
                self.values[name] = spec.check(list(value) if (isinstance(value, (list, tuple))
                                                               or hasattr(value, "tolist")) else value)
            except ConfigError as err:  # what ROS does not check: list lengths, string choices
                raise StartupError(f"{node.get_name()}: {err}", key=err.key) from None
        if validate is not None:
            try:
                validate(dict(self.values))
            except ConfigError as err:
                raise StartupError(f"{node.get_name()}: {err}", key=err.key) from None
        self._starting = False
        node.add_post_set_parameters_callback(self._after)

    def _guard(self, params) -> SetParametersResult:
        candidate = dict(self.values)
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                if p.name == "use_sim_time":
                    continue
                return SetParametersResult(successful=False, reason=f"{p.name}: unknown parameter")
            if not self._starting and p.name in self.read_only:
                return SetParametersResult(successful=False, reason=f"{p.name}: cannot change while running")
            value = p.value
            if hasattr(value, "tolist"):
                value = value.tolist()
            try:
                candidate[p.name] = spec.check(list(value) if isinstance(value, tuple) else value)
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        if not self._starting and self.validate is not None:
            try:
                self.validate(candidate)
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _after(self, params) -> None:
        changed = []
        for p in params:
            if p.name in self.specs:
                value = p.value.tolist() if hasattr(p.value, "tolist") else p.value
                self.values[p.name] = self.specs[p.name].check(list(value) if isinstance(value, tuple) else value)
                changed.append(p.name)
        if changed and self.on_change is not None:
            self.on_change(changed)


#: How many ticks beyond the next one a lockstep input may be stamped and still be kept (the
#: reference is streamed this far ahead at most: the trajectory node's ``lookahead_ticks`` ≤ it).
LOCKSTEP_WINDOW_TICKS = 1000

PAST_TICK = "stamp of a tick already computed"
OUTSIDE_WINDOW = "stamp outside the lockstep window"
OFF_GRID = "stamp not on a tick (or negative)"
CONFLICTING = "two different messages for one tick"


class TickInbox:
    """Messages of one topic, kept by tick index for the ticks a node is about to compute.

    The node computes ticks ``next``, ``next + step``, …; :meth:`put` keeps a message stamped
    k only when ``next ≤ k ≤ next + window`` (``window = 0``: the tick being computed and
    nothing else), so whatever arrives, at most ``window / step + 1`` messages are held. In real
    time (``real_time_tick_s``) the upper edge also moves with the wall time since the last
    :meth:`take`, at one tick per ``real_time_tick_s``, so a node that was paused catches up. An
    identical repeat of a kept message (a re-send) is ignored; a different message for a kept
    tick is refused as conflicting (the first stays: two publishers disagree, which the launcher
    reports as cross-talk). :meth:`put` returns ``None`` when the message is kept or repeated, else
    the reason it was refused; ``take(k)`` removes tick k and everything older.
    """

    def __init__(self, step: int = 1, window: int = 0, real_time_tick_s: float | None = None):
        self.items: dict[int, Any] = {}
        self.step, self.window = step, window
        self.real_time_tick_s = real_time_tick_s
        self.next = 0
        self.consumed = -1
        self.high_water = 0          # most messages ever held at once
        self._taken_wall = time.monotonic()

    def refusal(self, tick: int) -> str | None:
        """Why a message stamped ``tick`` would not be kept (``None``: it would)."""
        if tick < 0:
            return OFF_GRID
        if tick < self.next:
            return PAST_TICK
        ahead = self.window
        if self.real_time_tick_s is not None:
            ahead += int((time.monotonic() - self._taken_wall) / self.real_time_tick_s) + 1
        if tick > self.next + ahead:
            return OUTSIDE_WINDOW
        return None

    def put(self, tick: int, item) -> str | None:
        return self.refusal(tick) or self.keep(tick, item)

    def keep(self, tick: int, item) -> str | None:
        """:meth:`put` for a tick whose :meth:`refusal` the caller has already seen to be None."""
        held = self.items.get(tick)
        if held is not None:
            return None if held == item else CONFLICTING
        self.items[tick] = item
        self.high_water = max(self.high_water, len(self.items))
        return None

    def has(self, tick: int) -> bool:
        return tick in self.items

    def take(self, tick: int):
        item = self.items.pop(tick)
        for old in [t for t in self.items if t < tick]:
            del self.items[old]
        self.consumed = tick
        self.next = tick + self.step
        self._taken_wall = time.monotonic()
        return item

    def newest_only(self) -> None:
        """Real time: forget everything but the newest message (the loops use only that)."""
        if len(self.items) > 1:
            newest = max(self.items)
            self.items = {newest: self.items[newest]}


class LawReads:
    """The plant's messages a control law reads besides the odometry (its ``reads``: ``imu``,
    ``rotor_speeds``; rfpid_control.controller_plugins), one inbox each, kept by tick as the
    odometry is. Lockstep: :meth:`ready` once every one of tick k is in; real time: once one of
    each has come (the newest is used). :meth:`take` gives {read: values}: the IMU's specific
    force (body FLU, m/s²), the measured rotor speeds (rad/s)."""

    CHECKS = {"imu": (decode_imu, lambda v: imu_values_problem(*v[1:4]), lambda v: tuple(v[3])),
              "rotor_speeds": (decode_joint_state, lambda v: rotor_command_values_problem(v[1], v[3]),
                               lambda v: tuple(v[3]))}

    def __init__(self, reads: Iterable[str], step: int, real_time_tick_s: float | None):
        self.real_time = real_time_tick_s is not None
        self.inboxes = {read: TickInbox(step, 0, real_time_tick_s) for read in reads}
        self.latest: dict[str, tuple] = {}

    def put(self, read: str, k: int, raw: bytes) -> str | None:
        """Keep ``read``'s message ``raw`` of tick k; else why not (a refusal to count)."""
        decoder, problem_of, value_of = self.CHECKS[read]
        inbox = self.inboxes[read]
        reason = inbox.refusal(k)
        if reason is None:
            values = read_raw(decoder, raw)
            reason = EMPTY if values is None else problem_of(values) or inbox.keep(k, value_of(values))
        if reason is None and self.real_time:
            inbox.newest_only()
            self.latest[read] = inbox.items[max(inbox.items)]
        return reason

    def ready(self, k: int) -> bool:
        if self.real_time:
            return len(self.latest) == len(self.inboxes)
        return all(inbox.has(k) for inbox in self.inboxes.values())

    def take(self, k: int) -> dict[str, tuple]:
        if self.real_time:
            return dict(self.latest)
        return {read: inbox.take(k) for read, inbox in self.inboxes.items()}


class RawMessage:
    """A message as received raw and as decoded (``msg``: a message object or a cdr_codec tuple);
    two are equal when their bytes are."""

    __slots__ = ("raw", "msg")

    def __init__(self, raw: bytes, msg):
        self.raw, self.msg = raw, msg

    def __eq__(self, other) -> bool:
        return isinstance(other, RawMessage) and self.raw == other.raw


def read_raw(decoder: Callable[[bytes], tuple], raw: bytes) -> tuple | None:
    """``decoder(raw)`` (an :mod:`rfpid_common.cdr_codec` decoder), or ``None`` when the bytes do
    not hold its type (the caller counts that as an empty or malformed message)."""
    try:
        return decoder(raw)
    except CdrLayoutError:
        return None


class InputRejections:
    """Refused input messages, counted per topic and kind; each (topic, kind) is logged once.

    ``counts`` is ``{topic: {kind: n}}``, as the node's status reports it.
    """

    def __init__(self, node: Node):
        self.node = node
        self.counts: dict[str, dict[str, int]] = {}
        self.changed = False

    def __call__(self, topic: str, kind: str, detail: str = "") -> None:
        per_topic = self.counts.setdefault(topic, {})
        per_topic[kind] = per_topic.get(kind, 0) + 1
        self.changed = True
        if per_topic[kind] == 1:
            self.node.get_logger().warning(f"{topic}: {kind}{' (' + detail + ')' if detail else ''}: dropped "
                                           f"(logged once; counted in the node's status)")

    def total(self) -> int:
        return sum(n for per_topic in self.counts.values() for n in per_topic.values())


class NodeStatus:
    """``<name>/status`` (std_msgs/String, latched): JSON of the node's refused inputs
    (``rejected``: ``{topic: {kind: n}}``) and whatever ``extra()`` adds (inbox high-water
    marks) and, when profiling, ``profile`` (:class:`~rfpid_common.tick_profile.TickProfile`),
    published at start, within ``period_s`` of wall time after a refusal was counted or the
    profile grew (so the launcher has both when the flight ends) and by :meth:`publish` at the end."""

    def __init__(self, node: Node, name: str, rejections: InputRejections, extra: Callable[[], dict],
                 profile: TickProfile, period_s: float = 0.05):
        from std_msgs.msg import String

        self._string = String
        self.rejections, self.extra, self.profile = rejections, extra, profile
        self.pub = node.create_publisher(String, f"{name}/status", LATCHED)
        self.publish()
        node.create_timer(period_s, self.publish_if_changed)

    def publish(self) -> None:
        self.rejections.changed = False
        status = {"rejected": self.rejections.counts, **self.extra()}
        if self.profile.enabled:
            status["profile"] = self.profile.report()
        self.pub.publish(self._string(data=json.dumps(status)))

    def publish_if_changed(self) -> None:
        if self.rejections.changed or self.profile.changed:
            self.publish()


class CountedWarning:
    """Logs a kind of bad input once, then counts it (``count``); ``summary()`` for shutdown."""

    def __init__(self, node: Node, what: str):
        self.node, self.what, self.count = node, what, 0

    def __call__(self, detail: str = "") -> None:
        self.count += 1
        if self.count == 1:
            self.node.get_logger().warning(f"{self.what}{': ' + detail if detail else ''} (logged once; counted)")

    def summary(self) -> str:
        return f"{self.what}: {self.count}"


class StopFlag:
    """Set by SIGINT, SIGTERM or SIGHUP (installed with :meth:`install`: Ctrl-C, a service manager,
    a closed terminal); the second signal sets ``hurry``."""

    def __init__(self):
        self.stop = False
        self.hurry = False
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        if self.stop:
            self.hurry = True
        self.stop = True

    def install(self) -> StopFlag:
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._previous[signum] = signal.signal(signum, self._handler)
        return self

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def take_pending(node: Node) -> int:
    """Take every message waiting in ``node``'s subscriptions and run its callback on it, as the
    executor would (our callbacks take the message only); returns how many it took."""
    taken = 0
    for sub in list(node.subscriptions):
        while True:
            try:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:   # destroyed meanwhile
                break
            if got is None:
                break
            taken += 1
            sub.callback(got[0])
    return taken


#: How often a spinning loop sweeps its nodes' subscriptions [s] (:class:`SubscriptionSweep`).
SWEEP_PERIOD_S = 0.1


class SubscriptionSweep:
    """:func:`take_pending` over some nodes, at most every ``period_s`` of wall time: the
    level-triggered complement of the edge-triggered EventsExecutor (see the module docstring).
    Call it between executor slices, in the thread that spins them."""

    def __init__(self, period_s: float = SWEEP_PERIOD_S):
        self.period_s = period_s
        self._due = 0.0
        self.taken = 0   # messages the executor had not delivered, so far

    def __call__(self, nodes: Iterable[Node]) -> int:
        now = time.monotonic()
        if now < self._due:
            return 0
        self._due = now + self.period_s
        taken = sum(take_pending(node) for node in nodes)
        self.taken += taken
        return taken


def spin(node: Node, stop: StopFlag) -> None:
    """Spin ``node`` on the EventsExecutor (with the timeout loop this wheel needs) until ``stop``,
    sweeping its subscriptions between slices (:class:`SubscriptionSweep`)."""
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    executor.add_node(node)
    never = Future()   # runs every callback for 0.2 s per call, in the executor's C++ loop
    sweep = SubscriptionSweep(period_s=0.0)
    try:
        while not stop.stop and rclpy.ok():
            executor.spin_until_future_complete(never, timeout_sec=0.2)
            sweep([node])
    finally:
        executor.remove_node(node)
        executor.shutdown()


#: How long a node that ends waits for its readers to acknowledge what it sent last [s].
FINAL_ACK_TIMEOUT_S = 2.0


def wait_for_acks(publishers: Iterable, timeout_s: float) -> None:
    """Wait, at most ``timeout_s`` in all, until every matched reader has acknowledged every
    sample of the reliable ``publishers``: a sample not yet delivered when its process exits
    (a node's last status, a replay's last messages) is lost with the writer's history."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    for pub in publishers:
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue
        left = deadline - time.monotonic()
        if left <= 0:
            return
        pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def run_node(factory: Callable[[list[str] | None], Node], args: list[str] | None = None) -> int:
    """``main()`` of a node: init, build, spin, clean shutdown.

    A node that cannot start exits 2 with one line on stderr and no traceback: a parameters file
    (``--ros-args --params-file F``) that is missing, unreadable, not UTF-8, malformed, empty or
    not shaped as a parameters file is refused before rcl reads it; a refused value (StartupError,
    or a ConfigError of a config built in the node's constructor) ends with the file (or ``-p``
    rule) that set its key (:func:`blame`).

    Once built, the node logs one line (``up: /name spins until SIGINT or SIGTERM``), so a person
    or a supervisor that started it alone knows it is waiting. SIGINT, SIGTERM and SIGHUP end the spin
    (rclpy's own handlers are off: they would shut the context down first), then the node's
    ``close()`` runs while the context is still up (the plant publishes its last status there),
    its readers acknowledge what it sent (:func:`wait_for_acks`, at most
    :data:`FINAL_ACK_TIMEOUT_S`), and the node exits 0 without a traceback. A :class:`NodeFailure`
    raised while spinning ends it the same way, its line on stderr, exit 1.
    """
    stop = StopFlag().install()  # before init: a signal during start-up still ends cleanly
    argv = list(sys.argv if args is None else args)
    try:
        for path in ros_arguments(argv)[0]:
            parameter_sections(path)
        _init_rclpy(args)
    except StartupError as err:
        print(f"error: {err}", file=sys.stderr)
        stop.restore()
        return 2
    node, built = None, []
    try:
        node = _construct(factory, args, built)
        node.get_logger().info(f"up: {node.get_fully_qualified_name()} spins until SIGINT or SIGTERM")
        spin(node, stop)
    except (StartupError, ConfigError) as err:
        print(f"error: {blame(err, built[0] if built else None, argv)}", file=sys.stderr)
        return 2
    except NodeFailure as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None and rclpy.ok():
                close()
            if rclpy.ok():
                wait_for_acks(node.publishers, FINAL_ACK_TIMEOUT_S)
            node.destroy_node()
        elif built:  # refused while being built: free what its constructor made
            try:
                built[0].destroy_node()
            except Exception:  # noqa: BLE001 - Node.__init__ itself failed: nothing to free
                pass
        rclpy.try_shutdown()
        stop.restore()
    return 0


def _construct(factory: Callable[[list[str] | None], Node], args: list[str] | None, built: list) -> Node:
    """``factory(args)``; a Node class is built in two steps so that ``built[0]`` holds the node
    even when its constructor raises (a refusal then names the node and its parameters file)."""
    if not isinstance(factory, type):
        return factory(args)
    node = factory.__new__(factory)
    built.append(node)
    node.__init__(args)
    return node


def _init_rclpy(args: list[str] | None) -> None:
    """``rclpy.init``; a command line rcl refuses becomes a StartupError with rcl's reason. rcl's
    own console lines about it are dropped (the refusal is one line); on success whatever rcl
    wrote is passed on to stderr."""
    sys.stderr.flush()
    saved = os.dup(2)
    failed = None
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except RuntimeError as err:  # rclpy's RCLError
            failed = err
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        if failed is None:
            captured.seek(0)
            os.write(2, captured.read())
            return
    text = " ".join(str(failed).split())
    found = re.search(r"Couldn't parse params file: '--params-file (.*?)'\. Error: (.*?)(?:, at /.*)?$", text)
    if found:
        raise StartupError(f"{found[1]}: not a parameters file rcl can read: {found[2]}")
    raise StartupError(f"--ros-args: {re.sub(r', at /.*$', '', text)}")


def ros_arguments(argv: list[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """The ``--params-file`` paths and the ``-p``/``--param`` rules (``(name, rule)``) of the
    ``--ros-args`` sections of ``argv`` (each ends at ``--`` or at the end), in order."""
    files, rules = [], []
    inside, i = False, 0
    while i < len(argv):
        token = argv[i]
        if token == "--ros-args":
            inside = True
        elif token == "--":
            inside = False
        elif inside and token == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
            i += 1
        elif inside and token in ("-p", "--param") and i + 1 < len(argv):
            rules.append((argv[i + 1].split(":=", 1)[0], argv[i + 1]))
            i += 1
        i += 1
    return files, rules


def parameter_sections(path: str) -> list[tuple[str, dict]]:
    """``(node name or pattern, parameters)`` of a ROS 2 parameters file, the way rcl reads it:
    node names (``/**`` and other wildcards allowed) map to ``ros__parameters`` or to further
    namespace levels. A file that is missing, unreadable, not UTF-8, malformed, empty or not so
    shaped is a StartupError naming it (rcl would refuse it with a traceback, or read it as
    nothing)."""
    try:
        data = read_yaml(Path(path))
    except ConfigFileError as err:
        raise StartupError(str(err)) from None
    if not isinstance(data, dict):
        raise StartupError(f"{path}: expected a mapping of node names to ros__parameters")
    sections: list[tuple[str, dict]] = []

    def walk(mapping: dict, prefix: str) -> None:
        for key, value in mapping.items():
            if key == "ros__parameters" and prefix:
                if not isinstance(value, dict):
                    raise StartupError(f"{path}: {prefix}: ros__parameters must hold a mapping of parameters")
                sections.append((prefix, value))
            elif isinstance(value, dict):
                walk(value, f"{prefix}/{key}" if prefix else str(key))
            else:
                raise StartupError(f"{path}: {prefix + '/' if prefix else ''}{key}: expected ros__parameters "
                                   f"(or a namespace) holding a mapping, not {value!r:.40}")

    walk(data, "")
    return sections


def _matches(pattern: str, node_name: str) -> bool:
    """Does a node-name pattern of a parameters file (``*`` one level, ``**`` any) name the node?"""
    regex = re.escape(pattern.strip("/")).replace(r"\*\*", ".*").replace(r"\*", "[^/]*")
    return re.fullmatch(regex, node_name.strip("/")) is not None


def blame(err: Exception, node: Node | None, argv: list[str]) -> str:
    """The line of a refusal: ``err`` (prefixed with the node's name for a bare ConfigError),
    followed by the file it blames, ``(in FILE)``: its ``source``, else the parameters file (or
    ``(from -p RULE)``) whose value of its ``key`` the node got. As rcl resolves them: the last
    node-specific entry wins, then the last wildcard one (``/**``, ``-p``)."""
    name = None
    if node is not None:
        try:
            name = node.get_fully_qualified_name()
        except Exception:  # noqa: BLE001 - Node.__init__ itself failed
            name = None
    text = str(err)
    if isinstance(err, ConfigError) and name is not None:
        text = f"{name.rsplit('/', 1)[-1]}: {text}"
    source, key = getattr(err, "source", None), getattr(err, "key", None)
    if source is not None:
        return f"{text} (in {source})"
    if key and name is not None:
        setter = _setter(key.split("[")[0], name, argv)
        if setter is not None:
            return f"{text} ({'from' if setter.startswith('-p ') else 'in'} {setter})"
    return text


def _setter(key: str, node_name: str, argv: list[str]) -> str | None:
    """The parameters file (or ``-p`` rule) of ``argv`` whose value of ``key`` node ``node_name``
    got (None: the default)."""
    exact = wildcard = None
    files, rules = ros_arguments(argv)
    for path in files:
        for pattern, params in parameter_sections(path):
            try:
                sets = key in flatten(params)
            except ConfigError:  # a key that is not a string: not ours to judge here
                sets = False
            if sets and _matches(pattern, node_name):
                if "*" in pattern:
                    wildcard = path
                else:
                    exact = path
    for rule_key, rule in rules:
        if rule_key == key:
            wildcard = f"-p {rule}"
    return exact or wildcard
