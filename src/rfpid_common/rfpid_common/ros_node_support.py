"""What every RFPID node shares: declared parameters from ParamSpec, QoS, lockstep inbox, refused-input counts, status, main().

This is adapter code (it imports rclpy); the core modules never do.

Parameters: each node declares the specs of its configs with a
ParameterDescriptor (description with units and range; ROS ranges for scalar
numbers) and a set-parameters guard that runs the same ``ParamSpec.check`` as
a headless run, so a value is refused with the same reason at start-up and
through the SetParameters service at run time. A parameter in the node's
params file that the node does not declare is refused at start-up (a typo
must not fall back to a default).

The EventsExecutor of these wheels hangs in ``spin()`` without a timeout; the
nodes spin it with ``spin_once(timeout_sec=...)`` in a loop.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from collections import OrderedDict
from typing import Any, Callable, Iterable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rfpid_common.parameter_spec import ConfigError, ParamSpec

# Every per-tick stream is reliable and keeps STREAM_HISTORY_DEPTH samples on the publisher side.
# A sample whose first delivery fails (a reader's shared-memory port or socket buffer full while
# its process is starved of CPU) is repaired only after the reader's NACK answers the writer's
# next heartbeat (Fast DDS: every 3 s), and only while the writer still holds it. At ~1000
# ticks per wall second a 100-deep history lost ticks under load (seen in CI); 10000 covers
# the heartbeat period with room to spare (measured: node memory unchanged, ~75 MB each).
STREAM_HISTORY_DEPTH = 10_000
RELIABLE = QoSProfile(depth=STREAM_HISTORY_DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Readers that must not drop what they have not taken yet (the launcher's monitor).
RELIABLE_ALL = QoSProfile(depth=STREAM_HISTORY_DEPTH, history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StartupError(Exception):
    """A node cannot start: one line naming the parameter and the reason."""


def _descriptor(spec: ParamSpec, read_only: bool) -> ParameterDescriptor:
    rng = spec.range_text()
    desc = ParameterDescriptor(description=spec.description + (f"; range {rng}" if rng else ""), read_only=read_only)
    kind = spec.kind
    if kind == "double" and spec.lo is not None and spec.hi is not None and math.isfinite(spec.lo) and math.isfinite(spec.hi):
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
            raise StartupError(f"{node.get_name()}: {unknown[0]}: unknown parameter")
        for name, spec in self.specs.items():
            try:
                value = node.declare_parameter(name, _ros_default(spec), _descriptor(spec, name in self.read_only)).value
            except rclpy.exceptions.InvalidParameterTypeException as err:
                raise StartupError(f"{node.get_name()}: {name}: wrong type ({err})".splitlines()[0]) from None
            except rclpy.exceptions.InvalidParameterValueException as err:
                reason = str(err).split("Reason: ", 1)[-1].rsplit(":", 1)[0]
                raise StartupError(f"{node.get_name()}: {name}: {reason}") from None
            self.values[name] = spec.check(list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value)
        if validate is not None:
            try:
                validate(dict(self.values))
            except ConfigError as err:
                raise StartupError(f"{node.get_name()}: {err}") from None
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
        reason = self.refusal(tick)
        if reason is not None:
            return reason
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


class RawMessage:
    """A message as received raw and as deserialised; two are equal when their bytes are."""

    __slots__ = ("raw", "msg")

    def __init__(self, raw: bytes, msg):
        self.raw, self.msg = raw, msg

    def __eq__(self, other) -> bool:
        return isinstance(other, RawMessage) and self.raw == other.raw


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
    marks), published at start, whenever a refusal was counted (at most every ``period_s`` of
    wall time) and by :meth:`publish` at the end."""

    def __init__(self, node: Node, name: str, rejections: InputRejections, extra: Callable[[], dict],
                 period_s: float = 0.5):
        from std_msgs.msg import String

        self._string = String
        self.rejections, self.extra = rejections, extra
        self.pub = node.create_publisher(String, f"{name}/status", LATCHED)
        self.publish()
        node.create_timer(period_s, self.publish_if_changed)

    def publish(self) -> None:
        self.rejections.changed = False
        self.pub.publish(self._string(data=json.dumps({"rejected": self.rejections.counts, **self.extra()})))

    def publish_if_changed(self) -> None:
        if self.rejections.changed:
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
    """Set by SIGINT/SIGTERM (installed with :meth:`install`); the second signal sets ``hurry``."""

    def __init__(self):
        self.stop = False
        self.hurry = False
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        if self.stop:
            self.hurry = True
        self.stop = True

    def install(self) -> StopFlag:
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._handler)
        return self

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def spin(node: Node, stop: StopFlag) -> None:
    """Spin ``node`` on the EventsExecutor (with the timeout loop this wheel needs) until ``stop``."""
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while not stop.stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run_node(factory: Callable[[list[str] | None], Node], args: list[str] | None = None) -> int:
    """``main()`` of a node: init, build (a StartupError is one line and exit 2), spin, clean shutdown.

    SIGINT and SIGTERM end the spin (rclpy's own handlers are off: they would shut the context
    down first), then the node's ``close()`` runs while the context is still up (the plant
    publishes its last status there), and the node exits 0 without a traceback.
    """
    stop = StopFlag().install()  # before init: a signal during start-up still ends cleanly
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = factory(args)
        spin(node, stop)
    except StartupError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None and rclpy.ok():
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return 0
