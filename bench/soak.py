"""Soak benchmarks: does a long run stay healthy? Memory, deadline misses, a complete recording.

    .venv/bin/python bench/soak.py realtime [--minutes 60]            # (a) one vehicle, real time, figure-8 looped
    .venv/bin/python bench/soak.py vehicles [--vehicles 8] [--sim-minutes 10]   # (b) composed, lockstep
    .venv/bin/python bench/soak.py batch [--flights 10000]            # (c) one headless compare of many flights

Every ``--sample-s`` seconds (default 10) the RSS of this process and of every process below it is
read from /proc. Printed at the end:

- RSS per process: after the first sample past the warm-up (``--warmup-s``, default 60 s; start-up
  allocations are not growth), at the end, and the growth in % (the target: < 5 %);
- (a) deadline misses per minute, from the plant's ``plant/status`` in the recording (a step that
  starts more than one tick late; flat is healthy);
- (a), (b) whether the recording is complete: every tick of ``odom`` and ``rotor_command`` of every
  vehicle, read back with rosbags (an independent reader);
- (c) flights per second and the output folder's size.

Not run in CI (an hour of real time); docs/reference.md's guarantees quote its figures.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
TICK_HZ = 250


def _children() -> dict[int, int]:
    """pid → ppid of every process."""
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    stat = f.read()
                out[int(entry)] = int(stat[stat.rindex(")") + 2:].split()[1])
            except (OSError, ValueError):
                pass
    return out


def _descendants(root: int) -> list[int]:
    parent = _children()
    found, frontier = [root], [root]
    while frontier:
        frontier = [p for p, pp in parent.items() if pp in frontier and p not in found]
        found += frontier
    return found


def _rss_and_name(pid: int) -> tuple[str, int] | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv = [a.decode(errors="replace") for a in f.read().split(b"\0") if a]
    except (OSError, StopIteration):
        return None
    module = next((argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "-m"), None)
    name = module.rsplit(".", 1)[-1] if module else Path(argv[0]).name if argv else str(pid)
    return f"{name}[{pid}]" if pid != os.getpid() else "bench (launcher)", rss * 1024


class RssSampler:
    """RSS of this process and its descendants every ``period_s``, in a thread."""

    def __init__(self, period_s: float):
        self.period_s, self.samples, self._stop = period_s, [], threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.monotonic()

    def _run(self) -> None:
        while not self._stop.is_set():
            row = {}
            for pid in _descendants(os.getpid()):
                got = _rss_and_name(pid)
                if got is not None:
                    row[got[0]] = got[1]
            self.samples.append((time.monotonic() - self.t0, row))
            self._stop.wait(self.period_s)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def report(self, warmup_s: float) -> list[str]:
        """One line per process seen after the warm-up: RSS then, at its last sample, growth."""
        first, last = {}, {}
        for t, row in self.samples:
            if t < warmup_s:
                continue
            for name, rss in row.items():
                first.setdefault(name, (t, rss))
                last[name] = (t, rss)
        lines = []
        for name in sorted(first, key=lambda n: -first[n][1]):
            (t0, a), (t1, b) = first[name], last[name]
            if t1 - t0 < self.period_s:   # a process that lived for less than a sample period
                continue
            lines.append(f"  {name:<34} {a / 2**20:8.1f} MiB at {t0:6.0f} s -> {b / 2**20:8.1f} MiB at {t1:6.0f} s "
                         f"({100.0 * (b - a) / a:+.1f} %)")
        return lines


def _recorded_ticks(path: Path, namespaces: list[str], n_ticks: int) -> list[str]:
    """Per vehicle and per-tick topic: the ticks found in the recording of the expected ``n_ticks``."""
    from rosbags.highlevel import AnyReader

    counts: dict[str, set[int]] = {}
    wanted = {f"{ns}/{t}" for ns in namespaces for t in ("odom", "rotor_command")}
    tick_ns = 10**9 // TICK_HZ
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            counts.setdefault(conn.topic, set()).add(round(stamp / tick_ns))
    return [f"  {topic:<28} {len(counts.get(topic, ()))} of {n_ticks} ticks"
            + ("" if len(counts.get(topic, ())) >= n_ticks else "  INCOMPLETE") for topic in sorted(wanted)]


def _misses_per_minute(path: Path, namespace: str = "") -> list[int]:
    """Deadline misses in each minute of sim time, from the plant's status messages."""
    from rosbags.highlevel import AnyReader

    points = []
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == f"{namespace}/plant/status"]
        for _conn, _t, raw in reader.messages(connections=conns):
            status = json.loads(reader.deserialize(raw, conns[0].msgtype).data)
            if "deadline_misses" in status and "t_s" in status:
                points.append((float(status["t_s"]), int(status["deadline_misses"])))
    per_minute, last_count, minute = [], 0, 1
    for t, count in sorted(points):
        while t >= 60.0 * minute:
            per_minute.append(count - last_count)
            last_count, minute = count, minute + 1
    return per_minute


def _looped_s(flight_s: float) -> float:
    """The figure-8's own duration for a flight of ``flight_s``: the route (climb and stop included) may
    last at most an hour, so it loops for all but the last 10 s, which the vehicle hovers."""
    return max(1.0, flight_s - 10.0)


def realtime(args) -> None:
    from rfpid_bringup.launcher import launch_flight

    duration = 60.0 * args.minutes
    with tempfile.TemporaryDirectory() as tmp, RssSampler(args.sample_s) as rss:
        record = Path(tmp) / "soak.mcap"
        t0 = time.monotonic()
        result = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=duration, real_time=True,
                               record=record, progress=False, log_dir=Path(tmp) / "logs",
                               overrides={"trajectory.figure8.duration_s": _looped_s(duration)})
        wall = time.monotonic() - t0
        v = result.vehicles[0]
        print(f"soak realtime: {args.controller} figure-8 looped, {duration:.0f} s sim in {wall:.0f} s wall, "
              f"status {v.status}, recording {record.stat().st_size / 2**20:.0f} MiB")
        misses = _misses_per_minute(record)
        print(f"deadline misses per minute ({len(misses)} minutes): min {min(misses, default=0)}, "
              f"max {max(misses, default=0)}, total {sum(misses)}; first 5 {misses[:5]}, last 5 {misses[-5:]}")
        print("recording:")
        print("\n".join(_recorded_ticks(record, [""], int(duration * TICK_HZ) + 1)))
    print(f"RSS (warm-up {args.warmup_s:g} s excluded):")
    print("\n".join(rss.report(args.warmup_s)))


def vehicles(args) -> None:
    from rfpid_bringup.launcher import launch_flight

    duration = 60.0 * args.sim_minutes
    with tempfile.TemporaryDirectory() as tmp, RssSampler(args.sample_s) as rss:
        record = Path(tmp) / "soak.mcap"
        t0 = time.monotonic()
        result = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=duration, vehicles=args.vehicles,
                               composed=True, record=record, progress=False, log_dir=Path(tmp) / "logs",
                               overrides={"trajectory.figure8.duration_s": _looped_s(duration)})
        wall = time.monotonic() - t0
        print(f"soak vehicles: {args.vehicles} x {args.controller} composed, lockstep, {duration:.0f} s sim in "
              f"{wall:.0f} s wall ({duration / wall:.2f} x real time), statuses "
              f"{sorted({v.status for v in result.vehicles})}, recording {record.stat().st_size / 2**20:.0f} MiB")
        print("recording:")
        print("\n".join(_recorded_ticks(record, [v.namespace for v in result.vehicles], int(duration * TICK_HZ) + 1)))
    print(f"RSS (warm-up {args.warmup_s:g} s excluded):")
    print("\n".join(rss.report(args.warmup_s)))


def batch(args) -> None:
    with tempfile.TemporaryDirectory() as tmp, RssSampler(args.sample_s) as rss:
        out = Path(tmp) / "compare"
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", "compare", "--cases", "figure8",
                               "--controllers", args.controller, "--seeds", str(args.flights), "--out", str(out)],
                              capture_output=True, text=True)
        wall = time.monotonic() - t0
        lines = sum(1 for _ in open(out / "flights.jsonl")) if (out / "flights.jsonl").exists() else 0
        size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) if out.exists() else 0
        said = f"; stderr: {done.stderr.strip().splitlines()[-1]}" if done.returncode else ""
        print(f"soak batch: rfpid compare of {args.flights} {args.controller} figure-8 flights: exit {done.returncode} "
              f"in {wall:.0f} s ({args.flights / wall:.1f} flights/s), {lines} flights streamed, output "
              f"{size / 2**20:.1f} MiB{said}")
    print(f"RSS (warm-up {args.warmup_s:g} s excluded):")
    print("\n".join(rss.report(args.warmup_s)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample-s", type=float, default=10.0, help="RSS sampling period [s] (default 10)")
    ap.add_argument("--warmup-s", type=float, default=60.0, help="samples before this are start-up (default 60)")
    ap.add_argument("--controller", default="pid")
    sub = ap.add_subparsers(dest="which", required=True)
    p = sub.add_parser("realtime", help="(a) one vehicle in real time")
    p.add_argument("--minutes", type=float, default=60.0, help="real (= sim) minutes (default 60)")
    p = sub.add_parser("vehicles", help="(b) many vehicles composed, lockstep")
    p.add_argument("--vehicles", type=int, default=8)
    p.add_argument("--sim-minutes", type=float, default=10.0)
    p = sub.add_parser("batch", help="(c) a headless compare of many flights")
    p.add_argument("--flights", type=int, default=10000)
    args = ap.parse_args()
    {"realtime": realtime, "vehicles": vehicles, "batch": batch}[args.which](args)


if __name__ == "__main__":
    main()
