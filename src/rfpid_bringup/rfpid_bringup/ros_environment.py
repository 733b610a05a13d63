"""Environment for an isolated ROS 2 graph on this host (no rclpy import).

A graph started by ``rfpid launch`` or by a test must neither see nor disturb
any other graph on the machine (other tests running in parallel, a user's own
ROS 2 system). :func:`isolated_ros_env` returns a copy of an environment with:

``ROS_DOMAIN_ID``
    The DDS domain separates graphs: participants in different domains never
    discover each other. Without an explicit id one is chosen from
    :data:`CANDIDATE_DOMAIN_IDS` (16-101 and 215-232; 0 is the default every
    unconfigured ROS 2 process uses, low ids are the ones people pick by hand,
    and 102-214 put Fast DDS ports inside the Linux ephemeral range, which is
    why ROS 2 documents 0-101 and 215-232 as the usable ids). The search starts
    at an index derived from the pid, so processes started together (pytest
    workers, parallel CI jobs: consecutive pids) start on different ids, and
    it skips any id whose UDP port block (7400 + 250 * id .. + 250, the RTPS
    well-known ports) already has a bound socket in ``/proc/net/udp{,6}``,
    i.e. any domain in which a participant already runs on this host.
    ``RFPID_DOMAIN_IDS=LO-HI`` narrows the automatic choice to the valid ids
    from LO to HI: jobs started at the same moment on one host (parallel test
    workers, CI jobs) each get a range of their own and so can never pick the
    same id before either has bound its ports.
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
    Discovery stays on this host: no multicast onto the LAN, so a test graph
    never talks to a robot on the same network and vice versa.
``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``
    The only middleware installed from the wheels; pinning it keeps a user's
    ``RMW_IMPLEMENTATION`` (e.g. CycloneDDS from a system install) from making
    the child fail to load, and guarantees every node of the graph uses the
    same middleware.

``FASTRTPS_DEFAULT_PROFILES_FILE`` (unless already set)
    :data:`FASTDDS_PROFILE`, this package's Fast DDS profile: reliable writers
    send a heartbeat every 100 ms instead of every 3 s, so a reader that missed
    a sample (a recorder starved of CPU) is repaired within a fraction of a
    second, and a launcher waiting for a recording to complete waits that long;
    the shared-memory transport's port health check is 10 s instead of 1 s, so
    a reader stopped for seconds (SIGSTOP, CPU starvation) is not cut off from
    its writers for good. Fast DDS reads the file once per process, when its
    first participant is created.

It also removes ``ROS_LOCALHOST_ONLY`` (deprecated in Jazzy; when set it
overrides the discovery range), ``ROS_STATIC_PEERS`` (would add peers beyond
localhost) and ``ROS_DISCOVERY_SERVER`` (would route discovery through a
server outside the graph).

The PyPI wheels re-exec Python at interpreter start-up (a ``.pth`` hook) with
``LD_LIBRARY_PATH`` set and ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1``; a child that
inherits both starts directly, a child that has neither re-execs itself. A
child with the guard but without ``LD_LIBRARY_PATH`` cannot import rclpy, so
in that case the guard is dropped and the child bootstraps itself.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

#: Domain ids valid for localhost discovery (ROS 2 documents 0-101 and 215-232).
VALID_DOMAIN_IDS: tuple[int, ...] = tuple(range(0, 102)) + tuple(range(215, 233))

#: Ids chosen automatically: the valid ones minus 0-15 (default and hand-picked).
CANDIDATE_DOMAIN_IDS: tuple[int, ...] = tuple(range(16, 102)) + tuple(range(215, 233))

_PORT_BASE = 7400
_DOMAIN_GAIN = 250
_REMOVED = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")
_BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
DOMAIN_RANGE_VARIABLE = "RFPID_DOMAIN_IDS"
#: The environment variable through which Fast DDS 2 finds a default XML profile.
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: The graph's Fast DDS profile (installed with this package): writers' heartbeat, SHM health check.
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")


def bound_udp_ports() -> set[int]:
    """Local ports of all UDP sockets on this host (empty if /proc is unreadable)."""
    ports: set[int] = set()
    for path in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(path, encoding="ascii") as f:
                lines = f.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def domain_in_use(domain_id: int, ports: set[int] | None = None) -> bool:
    """True if a socket is bound in the RTPS port block of ``domain_id``."""
    ports = bound_udp_ports() if ports is None else ports
    lo = _PORT_BASE + _DOMAIN_GAIN * domain_id
    return any(lo <= p < lo + _DOMAIN_GAIN for p in ports)


def candidate_domain_ids(env: Mapping[str, str] = os.environ) -> tuple[int, ...]:
    """The ids :func:`pick_domain_id` chooses from: :data:`CANDIDATE_DOMAIN_IDS`, or the valid
    ids in ``RFPID_DOMAIN_IDS=LO-HI`` (ValueError, naming the variable, if it is malformed or
    holds no valid id)."""
    text = env.get(DOMAIN_RANGE_VARIABLE, "").strip()
    if not text:
        return CANDIDATE_DOMAIN_IDS
    lo, sep, hi = text.partition("-")
    try:
        if not sep:
            raise ValueError
        first, last = int(lo), int(hi)
    except ValueError:
        raise ValueError(f"{DOMAIN_RANGE_VARIABLE}={text!r}: expected LO-HI, e.g. 16-40") from None
    ids = tuple(i for i in VALID_DOMAIN_IDS if first <= i <= last)
    if not ids:
        raise ValueError(f"{DOMAIN_RANGE_VARIABLE}={text!r} holds no valid localhost domain id (0-101, 215-232)")
    return ids


def pick_domain_id(pid: int | None = None) -> int:
    """A candidate domain id with no participant on this host, starting from ``pid``.

    Deterministic for a given pid, ``RFPID_DOMAIN_IDS`` and set of bound ports. Falls back
    to the pid-derived id when every candidate looks busy.
    """
    pid = os.getpid() if pid is None else pid
    candidates = candidate_domain_ids()
    ports = bound_udp_ports()
    n = len(candidates)
    start = pid % n
    for k in range(n):
        domain_id = candidates[(start + k) % n]
        if not domain_in_use(domain_id, ports):
            return domain_id
    return candidates[start]


def isolated_ros_env(domain_id: int | None = None, base: Mapping[str, str] = os.environ) -> dict[str, str]:
    """Copy of ``base`` set up for an isolated localhost graph (see module docstring).

    ``domain_id=None`` picks one with :func:`pick_domain_id`; an explicit id
    must be in :data:`VALID_DOMAIN_IDS` (ValueError otherwise).
    """
    if domain_id is None:
        domain_id = pick_domain_id()
    elif isinstance(domain_id, bool) or not isinstance(domain_id, int) or domain_id not in VALID_DOMAIN_IDS:
        raise ValueError(f"ROS_DOMAIN_ID: {domain_id!r} is not a valid localhost domain id (0-101, 215-232)")
    env = dict(base)
    for key in _REMOVED:
        env.pop(key, None)
    if _BOOTSTRAP_GUARD in env and not env.get("LD_LIBRARY_PATH"):
        del env[_BOOTSTRAP_GUARD]
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    env.setdefault(PROFILES_VARIABLE, str(FASTDDS_PROFILE))
    return env
