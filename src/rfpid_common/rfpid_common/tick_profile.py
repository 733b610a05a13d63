"""Where a node's time goes in a lockstep flight, phase by phase (``bench/bench_graph.py --profile``).

Each node of the lockstep chain brackets its own work with :meth:`TickProfile.lap`:

- ``decode``: raw CDR → numbers (stamp, values), or reading a deserialised message's fields;
- ``check``: the meaning checks and the tick inbox (:mod:`rfpid_common.message_checks`);
- ``compute``: the control law, the plant's integration, the route sample;
- ``encode``: numbers → CDR bytes (or filling message objects);
- ``publish``: ``Publisher.publish`` (rclpy, serialisation of message objects, the DDS write).

What the process spends outside these phases (the executor taking messages, DDS threads,
timers) is its CPU time minus their sum; the launcher measures each process's CPU time from
``/proc`` (:func:`process_cpu_s`). docs/architecture.md, "Where a lockstep tick's time goes",
holds the measured table. Off (the default), :meth:`lap` costs one attribute test.
"""

from __future__ import annotations

import os
import time

from rfpid_common.parameter_spec import ParamSpec

PHASES = ("decode", "check", "compute", "encode", "publish")
SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("profile", False, "time the node's phases (decode, check, compute, encode, publish) and report the "
              "sums in its status (bench/bench_graph.py --profile)"),
)


class TickProfile:
    """CPU seconds of the calling thread per phase, summed over the flight (``enabled`` False:
    nothing is timed). Thread CPU time, not wall time: on a loaded machine a phase's wall time
    would also hold the other processes that preempted it (a publish wakes its readers)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.ticks = 0          # lockstep ticks this node computed
        self.changed = False

    def start(self) -> float:
        """The time a phase starts (0.0 when off)."""
        return time.thread_time() if self.enabled else 0.0

    def lap(self, phase: str, since: float) -> float:
        """Add the time since ``since`` to ``phase``; returns now, the next phase's start."""
        if not self.enabled:
            return 0.0
        now = time.thread_time()
        self.seconds[phase] += now - since
        self.changed = True
        return now

    def tick(self) -> None:
        if self.enabled:
            self.ticks += 1

    def report(self) -> dict:
        """``{"ticks": n, "seconds": {phase: s}}`` (empty when off), for the node's status."""
        if not self.enabled:
            return {}
        self.changed = False
        return {"ticks": self.ticks, "seconds": dict(self.seconds)}


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU time of process ``pid`` (all its threads) in seconds, from
    ``/proc/<pid>/stat``; ``None`` when it is gone or the system has no /proc."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            fields = stat.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)
