"""Launched node graph: lockstep real-time factor beside the headless one, a per-tick cost breakdown, real-time jitter.

    .venv/bin/python bench/bench_graph.py [--duration 20] [--realtime-duration 10] [--profile]

1. Headless: the same flight in one Python loop (no ROS), simulated seconds per wall second.
2. Lockstep: a 20 s figure-8 RFPID flight through the node graph, in each mode (``--modes``:
   ``processes``, one process per node; ``composed``, a vehicle's nodes in one process under one
   executor); prints simulated seconds per wall second of the flight itself (tick 0 to the end,
   start-up excluded, as the plant measures it) and the launcher's whole wall time. Targets
   (issue #13): >= 10 in processes, >= 20 composed.
3. ``--profile``: one more flight per mode with the nodes timing their phases
   (rfpid_common.tick_profile) and the launcher reading each process's CPU time; prints, per
   lockstep tick (4 ms of sim time), the microseconds each node spends decoding, checking,
   computing, encoding and publishing, its process's CPU time, what of that is rclpy/DDS
   (CPU minus the phases), and the wall time of a tick.
4. Real time: the same route paced to the wall clock; prints the plant's loop period p50 / p99 /
   max and its deadline misses (a step that starts more than one tick late).
"""

import argparse
import tempfile
import time
from pathlib import Path

from rfpid_bringup.launcher import launch_flight
from rfpid_common.tick_profile import PHASES
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
NODES = ("plant", "attitude_loop", "position_loop", "trajectory")


def profile_table(result) -> str:
    """The per-tick breakdown of a profiled launch (µs per lockstep tick)."""
    s = result.summaries()[0]
    ticks = round(s["sim_duration_s"] / result.setup.timing.tick_s)

    def per_tick(seconds):
        return 1e6 * seconds / ticks

    profiles = result.vehicles[0].profile
    header = f"{'node':<14}" + "".join(f"{p:>9}" for p in PHASES) + f"{'ours':>9}{'process CPU':>13}{'rclpy/DDS':>11}"
    lines = [header, "-" * len(header)]
    composed = result.composed   # the nodes' CPU is the launcher's (with the monitors)
    for node in NODES:
        phases = profiles.get(node, {}).get("seconds", {})
        ours = sum(phases.values())
        cpu = result.process_cpu_s.get(node)
        row = (f"{node:<14}" + "".join(f"{per_tick(phases.get(p, 0.0)):>9.1f}" for p in PHASES)
               + f"{per_tick(ours):>9.1f}")
        if not composed:
            row += f"{per_tick(cpu):>13.1f}{per_tick(cpu - ours):>11.1f}" if cpu is not None else ""
        lines.append(row)
    if composed:
        ours = sum(sum(profiles.get(n, {}).get("seconds", {}).values()) for n in NODES)
        cpu = result.process_cpu_s["launcher"]
        lines.append(f"{'launcher+nodes':<14}" + " " * 9 * len(PHASES) + f"{per_tick(ours):>9.1f}{per_tick(cpu):>13.1f}"
                     f"{per_tick(cpu - ours):>11.1f}")
    for name in sorted(set(result.process_cpu_s) - set(NODES) - ({"launcher"} if composed else set())):
        lines.append(f"{name:<14}" + " " * (9 * (len(PHASES) + 1)) + f"{per_tick(result.process_cpu_s[name]):>13.1f}")
    lines.append(f"wall time per tick: {1e6 * s['flight_wall_s'] / ticks:.1f} µs "
                 f"(real-time factor {s['real_time_factor']:.2f}); CPU of all processes per tick: "
                 f"{per_tick(sum(result.process_cpu_s.values())):.1f} µs on 2 cores")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="lockstep flight length [sim s]")
    ap.add_argument("--realtime-duration", type=float, default=10.0, help="real-time flight length [s]; 0: skip")
    ap.add_argument("--controller", default="rfpid")
    ap.add_argument("--modes", default="processes,composed", help="comma-separated: processes, composed")
    ap.add_argument("--profile", action="store_true", help="also print the per-tick cost breakdown of each mode")
    args = ap.parse_args()
    setup = load_run_setup(CONFIG_DIR, "figure8", args.controller, 0, args.duration)
    t0 = time.perf_counter()
    ClosedLoop(setup).run()
    headless_wall = time.perf_counter() - t0
    print(f"headless {args.controller} figure-8: {args.duration:.1f} sim s in {headless_wall:.2f} wall s "
          f"-> real-time factor {args.duration / headless_wall:.2f}")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        for mode in modes:
            kwargs = {"composed": True} if mode == "composed" else {}
            lock = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=args.duration, progress=False,
                                 log_dir=Path(tmp) / f"lockstep_{mode}", **kwargs)
            s = lock.summaries()[0]
            print(f"lockstep {mode} {args.controller} figure-8: {s['sim_duration_s']:.1f} sim s in "
                  f"{s['flight_wall_s']:.2f} wall s -> real-time factor {s['real_time_factor']:.2f} "
                  f"(launcher total {lock.wall_s:.1f} s, status {s['status']})")
        if args.profile:
            for mode in modes:
                kwargs = {"composed": True} if mode == "composed" else {}
                prof = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=args.duration, progress=False,
                                     log_dir=Path(tmp) / f"profile_{mode}", profile=True, **kwargs)
                print(f"\nper-tick breakdown, {mode} (µs per 4 ms lockstep tick, {args.duration:g} s figure-8 "
                      f"{args.controller}):")
                print(profile_table(prof))
        if args.realtime_duration > 0:
            rt = launch_flight(CONFIG_DIR, "figure8", args.controller, duration_s=args.realtime_duration,
                               real_time=True, progress=False, log_dir=Path(tmp) / "realtime")
            s = rt.summaries()[0]
            print(f"real time {args.controller} figure-8: loop period p50 {s['period_p50_ms']:.3f} ms, "
                  f"p99 {s['period_p99_ms']:.3f} ms, max {s['period_max_ms']:.3f} ms (tick 4.000 ms), "
                  f"deadline misses {s['deadline_misses']} of {int(s['sim_duration_s'] * 250)} steps, "
                  f"status {s['status']}")


if __name__ == "__main__":
    main()
