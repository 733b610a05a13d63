"""Launched node graph: lockstep real-time factor and real-time loop-period jitter, in one run.

    .venv/bin/python bench/bench_graph.py [--duration 20] [--realtime-duration 10]

1. Lockstep: a 20 s figure-8 RFPID flight through the four node processes; prints simulated
   seconds per wall second of the flight itself (from tick 0 to the end, start-up excluded,
   as the plant measures it) and the launcher's whole wall time. Issue #4 target: >= 10.
2. Real time: the same route paced to the wall clock; prints the plant's loop period p50 / p99 /
   max and its deadline misses (a step that starts more than one tick late).
"""

import argparse
import tempfile
from pathlib import Path

from rfpid_bringup.launcher import launch_flight

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--realtime-duration", type=float, default=10.0)
    ap.add_argument("--controller", default="rfpid")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        lock = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=args.duration, progress=False,
                             log_dir=Path(tmp) / "lockstep")
        s = lock.summaries()[0]
        print(f"lockstep {args.controller} figure-8: {s['sim_duration_s']:.1f} sim s in {s['flight_wall_s']:.2f} wall s "
              f"-> real-time factor {s['real_time_factor']:.2f} (launcher total {lock.wall_s:.1f} s, status {s['status']})")
        rt = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=args.realtime_duration, real_time=True,
                           progress=False, log_dir=Path(tmp) / "realtime")
        s = rt.summaries()[0]
        print(f"real time {args.controller} figure-8: loop period p50 {s['period_p50_ms']:.3f} ms, "
              f"p99 {s['period_p99_ms']:.3f} ms, max {s['period_max_ms']:.3f} ms (tick 4.000 ms), "
              f"deadline misses {s['deadline_misses']} of {int(s['sim_duration_s'] * 250)} steps, status {s['status']}")


if __name__ == "__main__":
    main()
