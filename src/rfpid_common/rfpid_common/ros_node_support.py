"""What every RFPID node shares: declared parameters from ParamSpec, QoS, lockstep inbox, main().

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

import math
import signal
import sys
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


class TickInbox:
    """Messages of one topic kept by tick index until consumed (lockstep inputs).

    Duplicates (a re-sent tick) and ticks already consumed are dropped;
    ``take(k)`` removes tick k and everything older.
    """

    def __init__(self):
        self.items: dict[int, Any] = {}
        self.consumed = -1

    def put(self, tick: int, item) -> bool:
        if tick <= self.consumed or tick in self.items:
            return False
        self.items[tick] = item
        return True

    def has(self, tick: int) -> bool:
        return tick in self.items

    def take(self, tick: int):
        item = self.items.pop(tick)
        for old in [t for t in self.items if t < tick]:
            del self.items[old]
        self.consumed = tick
        return item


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
