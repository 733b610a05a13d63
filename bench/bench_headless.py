"""Headless real-time factor: simulated seconds per wall second of one closed-loop flight.

    .venv/bin/python bench/bench_headless.py [--controller pid] [--case figure8] [--duration 20]

Issue targets on one core of the 2-core reference machine: PID figure-8 >= 30, RFPID >= 20.
The route's take-off climb counts as flight time; `--duration` sets the total sim time.
"""

import argparse
import time
from pathlib import Path

from rfpid_experiments.headless_run import ClosedLoop, load_run_setup

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="figure8")
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds (default 20)")
    ap.add_argument("--config-dir", type=Path, default=CONFIG_DIR)
    args = ap.parse_args()
    setup = load_run_setup(args.config_dir, args.case, args.controller, seed=0, duration_s=args.duration)
    loop = ClosedLoop(setup)
    t0 = time.perf_counter()
    result = loop.run()
    wall = time.perf_counter() - t0
    sim = float(result.samples.t_s[-1])
    print(f"headless {args.case} {args.controller}: {sim:.1f} sim s at {setup.timing.physics_rate_hz:g} Hz physics "
          f"in {wall:.3f} wall s -> real-time factor {sim / wall:.1f} (status {result.status})")


if __name__ == "__main__":
    main()
