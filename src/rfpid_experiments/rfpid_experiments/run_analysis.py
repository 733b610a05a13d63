"""A recorded flight, read back from its MCAP file, and its metrics (no rclpy).

:func:`load_flight` rebuilds from the recording alone the
:class:`~rfpid_experiments.flight_metrics.FlightSamples` that ``rfpid run`` logs
in :mod:`~rfpid_experiments.headless_run`, tick by tick, so that
:func:`analyze` reuses :func:`~rfpid_experiments.flight_metrics.compute_metrics`
and a recording of a flight gives the numbers of ``rfpid run --json`` for
that flight. Sample k of the recording (the lockstep tick of stamp
``k · tick_ns``, :func:`rfpid_common.ros_interface.tick_of_ns`) holds:

* ``odom`` at tick k: position and Euler angles (the attitude from the same
  ``quaternion_to_euler`` as the controllers);
* ``reference`` at tick k (the trajectory node publishes it every tick);
* ``attitude_setpoint`` and ``thrust_setpoint`` of the latest position tick
  ≤ k (the position loop runs every ``ticks_per_position_update`` ticks and
  the attitude loop holds its last setpoint, exactly as in the headless run);
* ``rotor_command`` at tick k.

Samples are aligned on the odometry ticks; a tick that lacks its reference
or rotor command, or comes before the first setpoint, is left out and
counted (``skipped_ticks``): a complete lockstep recording skips none, a
recorder stopped mid-tick skips the last one.

Beside the samples a :class:`RecordedFlight` holds the adaptive state the
position loop publishes, when it is present: ``position_loop/gains`` (the
PID gains in use), ``position_loop/fuzzy`` (kp0, ki0, kd0 and the rule
activations of §III), ``position_loop/rbf`` (kp1, ki1, kd1, the Jacobian
estimate ∂y/∂u of eq. (25), the identifier's error and its resets, §IV);
and ``route`` and ``obstacles`` for drawing.

Metadata: the launcher's ``rfpid`` metadata record, string key/values. The
keys of :data:`REQUIRED_METADATA` must be present; ``status`` may be absent
(status then reads ``"unknown"``), ``config_yaml`` is optional. The tracking envelope
(``envelope.max_tracking_error_m``, ``envelope.lost_track_after_s``) is read from metadata
keys of those names, else from the plant section of the ``uav.yaml`` in ``config_yaml``, else
the defaults apply (:func:`tracking_envelope`).

Every problem with the input is a :class:`~rfpid_common.config_files.ConfigFileError`
of one line that names the file.
"""

from __future__ import annotations

import json
import math
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from rfpid_common.config_files import ConfigFileError
from rfpid_common.message_checks import (
    attitude_setpoint_problem,
    odometry_problem,
    reference_problem,
    rotor_command_problem,
    thrust_setpoint_problem,
)
from rfpid_common.parameter_spec import ConfigError
from rfpid_common.ros_interface import joint_values, odometry_estimate, reference_point, stamp_ns
from rfpid_common.state_estimate import quaternion_to_euler_array
from rfpid_experiments.flight_metrics import ActuatorLimits, FlightSamples, attitude_error_rad, error_ranges
from rfpid_experiments.flight_outcome import USABLE_STATUSES, finite_or_none, judge_flight
from rfpid_recording.bag_reader import BagError, check_mcap_file
from rfpid_sim.tracking_envelope import TrackingEnvelope

METADATA_NAME = "rfpid"
REQUIRED_METADATA = ("case", "controller", "seed", "tick_ns", "rotor_speed_max_radps", "thrust_min_n",
                     "thrust_max_n", "hover_rotor_speed_radps")
# Topics (relative to the vehicle's namespace) without which a flight cannot be analysed.
REQUIRED_TOPICS = ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command")
# The true state, recorded when the scenario's sensor model makes odom differ from it: scored instead.
GROUND_TRUTH_TOPIC = "ground_truth/odom"
OPTIONAL_TOPICS = (GROUND_TRUTH_TOPIC, "wind", "position_loop/gains", "position_loop/fuzzy", "position_loop/rbf",
                   "position_loop/telemetry", "attitude_loop/telemetry", "route", "obstacles", "plant/status")
GAIN_NAMES = ("kp", "ki", "kd")

# Defaults of analyze(); see its docstring.
ATTITUDE_SPLIT_S = 2.0
SETTLING_BAND_FRACTION = 0.05
SETTLING_BAND_MIN_M = 0.05

_MARKER_CUBE = 1  # visualization_msgs/Marker.CUBE

# What the mcap reader raises on a damaged file: its own errors (bad magic, record length, CRC,
# undecodable message), short reads, and the decompressors' errors.
_READ_ERRORS: tuple[type[BaseException], ...] = (McapError, struct.error, EOFError, OSError, ValueError,
                                                  RuntimeError, KeyError, IndexError)
try:
    import zstandard

    _READ_ERRORS += (zstandard.ZstdError,)
except ImportError:  # pragma: no cover - mcap depends on it
    pass


@dataclass(frozen=True)
class NamedSeries:
    """Named values over time, one row per message of a JointState topic (``position`` field)."""

    t_s: np.ndarray               # (M,)
    names: tuple[str, ...]
    values: np.ndarray            # (M, len(names)); NaN where a message lacked the name

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]

    def __contains__(self, name: str) -> bool:
        return name in self.names

    def last(self) -> dict[str, float]:
        """The values of the last message."""
        return {n: float(v) for n, v in zip(self.names, self.values[-1])}


@dataclass(frozen=True)
class ObstacleBox:
    name: str
    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]


@dataclass(frozen=True)
class RecordedFlight:
    """One flight read from an MCAP recording (see the module docstring)."""

    path: Path
    namespace: str                # "" or "/name"
    metadata: dict[str, str]
    case: str
    controller: str
    seed: int
    status: str                   # the plant's: from the metadata or plant/status, "unknown" when absent
    tick_ns: int
    limits: ActuatorLimits
    samples: FlightSamples
    ticks: np.ndarray             # (N,) tick index of each sample
    skipped_ticks: int
    gains: NamedSeries | None = None
    fuzzy: NamedSeries | None = None
    rbf: NamedSeries | None = None
    telemetry: dict[str, NamedSeries] = field(default_factory=dict)   # loop ("position", "attitude") → its law's
    route_m: np.ndarray | None = None          # (M, 3) from the route topic
    obstacles: tuple[ObstacleBox, ...] = field(default_factory=tuple)
    scenario: str = "nominal"                  # config/scenarios/<scenario>.yaml the plant flew
    wind_mps: np.ndarray | None = None         # (N, 4) t_s, wind x, y, z from the wind topic
    tracking: TrackingEnvelope = TrackingEnvelope()  # the flight's tracking envelope (from config_yaml)

    @property
    def label(self) -> str:
        return f"{self.controller} seed {self.seed}"


# ------------------------------------------------------------------ reading

def _normalise_namespace(namespace: str) -> str:
    ns = "/" + namespace.strip().strip("/")
    return "" if ns == "/" else ns


def _mcap_file(path: Path) -> Path:
    """``path`` itself, or the single ``.mcap`` file of a rosbag2 bag folder."""
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if len(files) != 1:
            raise ConfigFileError(f"{path}: a folder must hold exactly one .mcap file (found {len(files)})")
        return files[0]
    if not path.exists():
        raise ConfigFileError(f"{path}: file not found")
    return path


def _check_framing(path: Path) -> None:
    """Refuse, with a clear reason, what is not MCAP or has no footer (a writer that died)."""
    try:
        check_mcap_file(path)
    except BagError as err:
        raise ConfigFileError(str(err)) from None


def _parse_metadata(path: Path, md: dict[str, str] | None) -> tuple[dict[str, str], dict[str, Any]]:
    if md is None:
        raise ConfigFileError(f"{path}: no '{METADATA_NAME}' metadata record (the launcher writes it; "
                              f"needed keys: {', '.join(REQUIRED_METADATA)})")
    missing = [k for k in REQUIRED_METADATA if k not in md]
    if missing:
        raise ConfigFileError(f"{path}: metadata '{METADATA_NAME}' lacks key(s) {', '.join(missing)}")
    out: dict[str, Any] = {"case": md["case"], "controller": md["controller"],
                           "status": md.get("status", "unknown") or "unknown"}
    for key in ("seed", "tick_ns"):
        try:
            out[key] = int(md[key])
        except ValueError:
            raise ConfigFileError(f"{path}: metadata key {key!r} is not an integer ({md[key]!r})") from None
    if out["tick_ns"] <= 0:
        raise ConfigFileError(f"{path}: metadata key 'tick_ns' must be positive (got {out['tick_ns']})")
    for key in ("rotor_speed_max_radps", "thrust_min_n", "thrust_max_n", "hover_rotor_speed_radps"):
        try:
            value = float(md[key])
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ConfigFileError(f"{path}: metadata key {key!r} is not a finite number ({md[key]!r})")
        out[key] = value
    return dict(md), out


def _find_namespace(path: Path, topics: Iterable[str], namespace: str | None) -> str:
    topics = set(topics)
    if namespace is not None:
        return _normalise_namespace(namespace)
    candidates = sorted(t[: -len("/odom")] for t in topics
                        if t.endswith("/odom") and not t.endswith("/" + GROUND_TRUTH_TOPIC))
    if len(candidates) > 1:
        raise ConfigFileError(f"{path}: several namespaces have an odom topic "
                              f"({', '.join(c or '/' for c in candidates)}); "
                              f"choose one with --namespace")
    return candidates[0] if candidates else ""


def _named_series(msgs: list) -> NamedSeries | None:
    if not msgs:
        return None
    msgs = sorted(msgs, key=lambda m: stamp_ns(m.header.stamp))
    names: list[str] = []
    seen: set[str] = set()
    rows = []
    for m in msgs:
        values = joint_values(m, "position")
        for n in values:
            if n not in seen:
                seen.add(n)
                names.append(n)
        rows.append(values)
    table = np.full((len(rows), len(names)), np.nan)
    index = {n: j for j, n in enumerate(names)}
    for i, values in enumerate(rows):
        for n, v in values.items():
            table[i, index[n]] = v
    t = np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=np.int64) / 1e9
    return NamedSeries(t, tuple(names), table)


def _obstacles(msg) -> tuple[ObstacleBox, ...]:
    boxes = []
    for m in msg.markers:
        if int(m.type) != _MARKER_CUBE:
            continue
        c = (m.pose.position.x, m.pose.position.y, m.pose.position.z)
        half = (0.5 * m.scale.x, 0.5 * m.scale.y, 0.5 * m.scale.z)
        boxes.append(ObstacleBox(m.text or f"{m.ns}/{m.id}",
                                 tuple(float(a - h) for a, h in zip(c, half)),
                                 tuple(float(a + h) for a, h in zip(c, half))))
    return tuple(boxes)


def _read(path: Path, namespace: str | None):
    """Parsed metadata, namespace and the decoded messages by relative topic name, in file order."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        md = None
        for record in reader.iter_metadata():
            if record.name == METADATA_NAME:
                md = dict(record.metadata)
        parsed = _parse_metadata(path, md)
        summary = reader.get_summary()
        if summary is None:
            raise ConfigFileError(f"{path}: MCAP file without a summary section (cannot list its topics)")
        channels = summary.channels.values()
        all_topics = {c.topic for c in channels}
        ns = _find_namespace(path, all_topics, namespace)
        wanted = {f"{ns}/{t}": t for t in REQUIRED_TOPICS + OPTIONAL_TOPICS}
        missing = [t for t in REQUIRED_TOPICS if f"{ns}/{t}" not in all_topics]
        if missing:
            where = f" in namespace {ns}" if ns else ""
            raise ConfigFileError(f"{path}: missing topic(s){where}: {', '.join(missing)}")
        messages: dict[str, list] = {t: [] for t in wanted.values()}
        # File order is enough (samples are indexed by tick, series sorted by stamp) and skips the
        # reader's merge of overlapping chunks.
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(
                topics=[t for t in wanted if t in all_topics], log_time_order=False):
            messages[wanted[channel.topic]].append(decoded)
    return parsed, ns, messages


_CHECKS = {"odom": (odometry_problem, lambda m: odometry_estimate(m, 0.0)),
           "reference": (reference_problem, reference_point),
           "rotor_command": (rotor_command_problem, lambda m: tuple(m.velocity)),
           "attitude_setpoint": (attitude_setpoint_problem, lambda m: tuple(getattr(m.quaternion, c) for c in "wxyz")),
           "thrust_setpoint": (thrust_setpoint_problem, lambda m: (m.vector.x, m.vector.y, m.vector.z))}


def messages_by_tick(messages: Iterable, tick_ns: int, kind: str) -> tuple[dict[int, Any], str | None]:
    """The message of each tick of a recorded topic (``kind``: odom, reference, rotor_command,
    attitude_setpoint, thrust_setpoint), and what was wrong if a tick held two different
    meaningful messages (``None``: nothing). A meaningful message (rfpid_common.message_checks,
    what the nodes take) wins over one that is not, which is kept only when its tick has nothing
    else (then the metrics say so); a stamp off the tick grid is passed over."""
    problem_of, content = _CHECKS[kind]
    out: dict[int, Any] = {}
    meaningful: set[int] = set()
    conflict = None
    for m in messages:
        t = stamp_ns(m.header.stamp)
        if t < 0 or t % tick_ns:
            continue
        k = t // tick_ns
        if problem_of(m) is not None:
            out.setdefault(k, m)      # kept only while the tick has nothing meaningful
        elif k not in meaningful:
            out[k] = m
            meaningful.add(k)
        elif conflict is None and content(out[k]) != content(m):
            conflict = f"two different messages for tick {k}"
    return out, conflict


def _status(from_metadata: str, plant_status: list) -> str:
    """The metadata's status, else the plant's last ``plant/status`` (``ok`` or its failure reason)."""
    if from_metadata != "unknown" or not plant_status:
        return from_metadata
    try:
        last = json.loads(plant_status[-1].data)
    except (ValueError, AttributeError):
        return "unknown"
    if last.get("state") == "ok":
        return "ok"
    return last.get("reason") or f"plant state {last.get('state', 'unknown')}"


def _recorded_file(config_yaml: str, name: str) -> str | None:
    """The text of file ``name`` inside the metadata's ``config_yaml`` (the configuration files,
    each after a line ``# <file name>``: :func:`rfpid_bringup.graph_description.recording_metadata`)."""
    lines = config_yaml.splitlines()
    try:
        start = lines.index(f"# {name}") + 1
    except ValueError:
        return None
    end = next((i for i in range(start, len(lines)) if re.fullmatch(r"# [\w.-]+\.yaml", lines[i])), len(lines))
    return "\n".join(lines[start:end])


TRACKING_KEYS = ("envelope.max_tracking_error_m", "envelope.lost_track_after_s")


def tracking_envelope(path: Path, metadata: Mapping[str, str]) -> TrackingEnvelope:
    """The tracking envelope the flight was judged by: metadata keys :data:`TRACKING_KEYS`
    (floats, as the run's parameters had them) when the recording has them, else ``envelope.*``
    of the plant section of the recorded ``uav.yaml`` (metadata ``config_yaml``), else the
    defaults. A refused value is a ConfigFileError naming the file."""
    if all(k in metadata for k in TRACKING_KEYS):
        try:
            return TrackingEnvelope.from_params({k: float(metadata[k]) for k in TRACKING_KEYS})
        except (ValueError, ConfigError) as err:
            raise ConfigFileError(f"{path}: metadata: {err}") from None
    text = _recorded_file(metadata.get("config_yaml", ""), "uav.yaml")
    if text is None:
        return TrackingEnvelope()
    try:
        doc = yaml.safe_load(text) or {}
        plant = doc.get("plant", {}).get("ros__parameters", {}) if isinstance(doc, dict) else {}
        return TrackingEnvelope.from_params(plant if isinstance(plant, dict) else {})
    except yaml.YAMLError:
        raise ConfigFileError(f"{path}: metadata 'config_yaml': uav.yaml is not valid YAML") from None
    except (ConfigError, AttributeError) as err:
        raise ConfigFileError(f"{path}: metadata 'config_yaml': uav.yaml: {err}") from None


#: A topic's messages of a flight as flight_samples reads them: (ticks, rows), the ticks a sorted
#: int array without repeats, rows[i] the values of the message of tick ticks[i].
Series = tuple[np.ndarray, np.ndarray]


def flight_samples(odom: Series, ref: Series, rotor: Series, att: Series, thrust: Series, tick_s: float
                   ) -> tuple[FlightSamples, np.ndarray, int]:
    """FlightSamples from decoded messages indexed by tick, as a headless run logs them: at each
    odometry tick k, the reference and rotor command of k and the newest setpoint at or before k.
    The rows are ``odom``: position [m], quaternion (w, x, y, z) (7 columns); ``ref``: position [m]
    (3); ``rotor``: rotor speed commands [rad/s] (4); ``att``: quaternion (w, x, y, z) (4);
    ``thrust``: collective thrust [N] (1) — :func:`series` of :func:`message_fields`, or a flight
    monitor's decoded rows. Ticks lacking any of them are skipped. Returns (samples, kept ticks,
    skipped)."""
    (odom_k, odom_v), (ref_k, ref_v), (rotor_k, rotor_v), (att_k, att_v), (thrust_k, thrust_v) = (
        odom, ref, rotor, att, thrust)
    newest_att = np.searchsorted(att_k, odom_k, side="right") - 1
    newest_thrust = np.searchsorted(thrust_k, odom_k, side="right") - 1
    keep = np.isin(odom_k, ref_k) & np.isin(odom_k, rotor_k) & (newest_att >= 0) & (newest_thrust >= 0)
    kept = odom_k[keep]
    samples = FlightSamples(
        t_s=kept * tick_s, position_m=odom_v[keep, 0:3].reshape(-1, 3),
        reference_m=ref_v[np.searchsorted(ref_k, kept)].reshape(-1, 3),
        euler_rad=quaternion_to_euler_array(np.ascontiguousarray(odom_v[keep, 3:7]).reshape(-1, 4)),
        euler_setpoint_rad=quaternion_to_euler_array(att_v[newest_att[keep]].reshape(-1, 4)),
        rotor_command_radps=rotor_v[np.searchsorted(rotor_k, kept)].reshape(-1, 4),
        thrust_setpoint_n=thrust_v[newest_thrust[keep]].reshape(-1))
    return samples, kept, int(len(odom_k) - len(kept))


def series(by_tick: Mapping[int, Any], width: int) -> Series:
    """(ticks, rows) of ``{tick: values}`` (each a sequence of ``width`` numbers), in tick order."""
    ticks = np.array(sorted(by_tick), dtype=np.int64)
    return ticks, np.array([by_tick[k] for k in ticks.tolist()], dtype=float).reshape(-1, width)


# What flight_samples reads of each message (by topic, message objects), and how many numbers.
MESSAGE_FIELDS = {
    "odom": lambda m: (m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
                       m.pose.pose.orientation.w, m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                       m.pose.pose.orientation.z),
    "reference": lambda m: reference_point(m).position_m,
    "rotor_command": lambda m: tuple(m.velocity),
    "attitude_setpoint": lambda m: (m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z),
    "thrust_setpoint": lambda m: (m.vector.z,),
}
FIELD_WIDTH = {"odom": 7, "reference": 3, "rotor_command": 4, "attitude_setpoint": 4, "thrust_setpoint": 1}


def message_fields(kind: str, by_tick: Mapping[int, Any]) -> dict[int, Any]:
    """``{tick: what flight_samples reads}`` of messages of ``kind`` (a key of MESSAGE_FIELDS)."""
    read = MESSAGE_FIELDS[kind]
    return {k: read(m) for k, m in by_tick.items()}


def load_flight(path: str | Path, namespace: str | None = None) -> RecordedFlight:
    """Read one recorded flight. ``namespace``: the vehicle's namespace (``"uav1"`` or
    ``"/uav1"``; ``""`` for none); ``None`` finds the one namespace that has ``odom``.

    Raises ConfigFileError (one line naming the file) for a missing, non-MCAP,
    truncated or damaged file, missing metadata keys, missing topics, or a
    recording without two complete ticks."""
    path = _mcap_file(Path(path))
    _check_framing(path)
    try:
        (raw_md, meta), ns, msgs = _read(path, namespace)
    except ConfigFileError:
        raise
    except _READ_ERRORS as err:
        # Damaged inside (bad chunk, CRC, record length, undecodable message): one line, no traceback.
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ConfigFileError(f"{path}: damaged MCAP file ({type(err).__name__}: {reason})") from None
    tick = meta["tick_ns"]

    cross_talk: list[str] = []

    def by_tick(topic: str) -> dict[int, Any]:
        out, problem = messages_by_tick(msgs[topic], tick, topic if topic != GROUND_TRUTH_TOPIC else "odom")
        if problem is not None:
            cross_talk.append(f"cross-talk: {problem} on {topic} (another publisher in the recording)")
        return out

    scored = GROUND_TRUTH_TOPIC if msgs[GROUND_TRUTH_TOPIC] else "odom"
    fields = {kind: message_fields(kind, by_tick(scored if kind == "odom" else kind)) for kind in MESSAGE_FIELDS}
    samples, kept, skipped = flight_samples(*(series(fields[kind], FIELD_WIDTH[kind]) for kind in (
        "odom", "reference", "rotor_command", "attitude_setpoint", "thrust_setpoint")), tick / 1e9)
    if len(kept) < 2:
        raise ConfigFileError(f"{path}: fewer than 2 complete ticks (odom with reference, rotor command and "
                              f"an earlier setpoint): {len(kept)} of {len(kept) + skipped} odometry ticks")
    limits = ActuatorLimits(meta["rotor_speed_max_radps"], meta["thrust_min_n"], meta["thrust_max_n"],
                            meta["hover_rotor_speed_radps"])
    route = None
    if msgs["route"]:
        poses = msgs["route"][-1].poses
        route = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in poses]).reshape(-1, 3)
    obstacles = _obstacles(msgs["obstacles"][-1]) if msgs["obstacles"] else ()
    return RecordedFlight(
        path=path, namespace=ns, metadata=raw_md, case=meta["case"], controller=meta["controller"],
        seed=meta["seed"], status=cross_talk[0] if cross_talk else _status(meta["status"], msgs["plant/status"]),
        tick_ns=tick, limits=limits, samples=samples,
        ticks=np.array(kept, dtype=np.int64), skipped_ticks=skipped, scenario=raw_md.get("scenario", "nominal"),
        wind_mps=np.array([(stamp_ns(m.header.stamp) / 1e9, m.vector.x, m.vector.y, m.vector.z) for m in msgs["wind"]])
        if msgs["wind"] else None, tracking=tracking_envelope(path, raw_md),
        gains=_named_series(msgs["position_loop/gains"]),
        fuzzy=_named_series(msgs["position_loop/fuzzy"]),
        rbf=_named_series(msgs["position_loop/rbf"]),
        telemetry={loop: named for loop in ("position", "attitude")
                   if (named := _named_series(msgs[f"{loop}_loop/telemetry"])) is not None},
        route_m=route, obstacles=obstacles)


# ------------------------------------------------------------------ analysis

def axis_extent_m(s: FlightSamples) -> np.ndarray:
    """Per-axis extent of the route: range of the reference and the start position, (3,) [m]."""
    pts = np.vstack([s.reference_m, s.position_m[:1]])
    return pts.max(axis=0) - pts.min(axis=0)


def settling_times_s(s: FlightSamples, band_m: np.ndarray) -> list[float | None]:
    """Per axis: the first sample time from which |reference − flown| stays ≤ band to the end;
    0.0 if it never leaves the band, None if the last sample is outside it."""
    err = np.abs(s.reference_m - s.position_m)
    out: list[float | None] = []
    for i in range(3):
        outside = np.flatnonzero(err[:, i] > band_m[i])
        if len(outside) == 0:
            out.append(0.0)
        elif outside[-1] == len(err) - 1:
            out.append(None)
        else:
            out.append(float(s.t_s[outside[-1] + 1]))
    return out


def overshoot_m(s: FlightSamples) -> np.ndarray:
    """Per axis: how far the flown position leaves the route's range on that axis, (3,) [m].

    The range is that of the reference and the start position (:func:`axis_extent_m`), so for a
    step from rest to a set point it is the classical overshoot past the set point."""
    pts = np.vstack([s.reference_m, s.position_m[:1]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.maximum(0.0, np.maximum(s.position_m.max(axis=0) - hi, lo - s.position_m.min(axis=0)))


def _final_state(series: NamedSeries | None, keep) -> dict[str, dict[str, float]] | None:
    if series is None:
        return None
    last = series.last()
    out: dict[str, dict[str, float]] = {}
    for name, value in last.items():
        axis, _, key = name.partition(".")
        if key and keep(key):
            out.setdefault(axis, {})[key] = value
    return out


def analyze(flight: RecordedFlight, *, attitude_split_s: float = ATTITUDE_SPLIT_S,
            settling_band_fraction: float = SETTLING_BAND_FRACTION,
            settling_band_min_m: float = SETTLING_BAND_MIN_M, tracking: TrackingEnvelope | None = None) -> dict:
    """Metrics of one recorded flight: the ``rfpid run --json`` object plus the following.

    * Everything of :func:`~rfpid_experiments.flight_metrics.compute_metrics` (same samples, same numbers)
      and ``case``, ``controller``, ``seed``, ``status``, ``sim_duration_s`` as in ``rfpid run --json``.
      ``status`` is judged as ``rfpid run`` and ``rfpid launch`` judge it
      (:func:`~rfpid_experiments.flight_outcome.judge_flight`): the recorded plant status, then lost
      track (``tracking``, default the recording's own :attr:`RecordedFlight.tracking`), then
      non-finite metrics. A flight that is not ``ok`` (or ``unknown``) has every metric None;
      any NaN or infinity in the result (a non-finite sample) is None.
    * ``attitude_error_range_start_rad`` / ``attitude_error_range_rest_rad``: roll, pitch, yaw
      tracking-error ranges [min, max] (setpoint − actual, wrapped) over t ∈ [0, ``attitude_split_s``]
      and over t > ``attitude_split_s`` (None if the flight ends before), the two phases the paper
      reads off Figs. 10 and 13 (take-off transient, then tracking).
    * ``settling_band_m``, ``settling_time_s``: per axis, band = max(``settling_band_fraction`` ×
      the axis extent of the route (:func:`axis_extent_m`), ``settling_band_min_m``) — 5 % of the
      extent, at least 5 cm — and the time from which the position error stays inside it
      (:func:`settling_times_s`; None: outside at the end).
    * ``overshoot_m``, ``overshoot_percent``: per axis, :func:`overshoot_m`, and the same as a
      percentage of the axis extent (None for an axis the route does not move along).
    * ``final_adaptive_state``: last published gains in use (``{axis: {kp, ki, kd}}``), fuzzy
      outputs kp0, ki0, kd0 (rule activations left out) and RBF state (kp1, ki1, kd1,
      rbf_jacobian, identification_error, resets); None for a topic that was not recorded.
    * ``file``, ``namespace``, ``scenario``, ``samples`` (N) and ``skipped_ticks``.
    """
    s = flight.samples
    out: dict[str, Any] = {
        "file": str(flight.path), "namespace": flight.namespace, "case": flight.case,
        "controller": flight.controller, "scenario": flight.scenario, "seed": flight.seed, "status": flight.status,
        "sim_duration_s": float(s.t_s[-1]), "samples": int(len(s.t_s)), "skipped_ticks": flight.skipped_ticks,
    }
    outcome = judge_flight(flight.status, s, flight.tracking if tracking is None else tracking, flight.limits,
                           [(b.min_m, b.max_m) for b in flight.obstacles] or None,
                           float(flight.metadata["tracking_from_s"]) if "tracking_from_s" in flight.metadata else None)
    out["status"] = outcome.status
    out.update(outcome.metrics)
    out["attitude_split_s"] = float(attitude_split_s)
    extent = axis_extent_m(s)
    band = np.maximum(settling_band_fraction * extent, settling_band_min_m)
    out["settling_band_m"] = [float(b) for b in band]
    if outcome.status in USABLE_STATUSES:
        err = attitude_error_rad(s)
        start = s.t_s <= attitude_split_s
        out["attitude_error_range_start_rad"] = error_ranges(err[start])
        out["attitude_error_range_rest_rad"] = error_ranges(err[~start])
        out["settling_time_s"] = settling_times_s(s, band)
        over = overshoot_m(s)
        out["overshoot_m"] = [float(v) for v in over]
        out["overshoot_percent"] = [float(100.0 * o / e) if e > 1e-9 else None for o, e in zip(over, extent)]
    else:   # a failed or unfinished flight has no metrics (flight_outcome)
        out.update(dict.fromkeys(("attitude_error_range_start_rad", "attitude_error_range_rest_rad",
                                  "settling_time_s", "overshoot_m", "overshoot_percent")))
    out["final_adaptive_state"] = {
        "gains": _final_state(flight.gains, lambda k: k in GAIN_NAMES),
        "fuzzy": _final_state(flight.fuzzy, lambda k: not k.startswith("rule")),
        "rbf": _final_state(flight.rbf, lambda k: True),
    }
    return finite_or_none(out)  # a NaN or an infinity (a non-finite sample) is None, in JSON and tables alike


__all__ = ["NamedSeries", "ObstacleBox", "RecordedFlight", "REQUIRED_METADATA", "REQUIRED_TOPICS",
           "analyze", "axis_extent_m", "load_flight", "overshoot_m", "settling_times_s", "TRACKING_KEYS",
           "tracking_envelope"]
