"""Headless real-time factor per scenario, and its ratio to nominal, measured in one run.

    .venv/bin/python bench/bench_scenarios.py [--controller pid] [--case figure8] [--duration 20] [--repeats 3]

Issue 11's target: with wind on (``windy``: steady wind + Dryden turbulence advanced at the
1 kHz physics rate), the headless real-time factor stays within 20 % of ``nominal``. Each
scenario flies the same seed ``--repeats`` times, the scenarios interleaved; the best wall time
counts (the least disturbed by other load).
"""

import argparse
import time
from pathlib import Path

from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_experiments.scenarios import available

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def flight_wall_s(config_dir: Path, case: str, controller: str, scenario: str,
                  duration_s: float) -> tuple[float, float]:
    """(sim seconds, wall seconds) of one headless flight, set-up excluded."""
    loop = ClosedLoop(load_run_setup(config_dir, case, controller, seed=0, duration_s=duration_s, scenario=scenario))
    t0 = time.perf_counter()
    result = loop.run()
    return float(result.samples.t_s[-1]), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="figure8")
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds (default 20)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--config-dir", type=Path, default=CONFIG_DIR)
    args = ap.parse_args()
    names = available(args.config_dir)
    best = {n: (0.0, float("inf")) for n in names}
    for _ in range(args.repeats):   # interleaved, so a change of load hits every scenario alike
        for n in names:
            sim, wall = flight_wall_s(args.config_dir, args.case, args.controller, n, args.duration)
            if wall < best[n][1]:
                best[n] = (sim, wall)
    rtf = {n: sim / wall for n, (sim, wall) in best.items()}
    print(f"headless {args.case} {args.controller}, {args.duration:g} sim s, best of {args.repeats} (interleaved):")
    for n in names:
        ratio = "" if n == "nominal" else f"  ratio to nominal {rtf[n] / rtf['nominal']:.2f}"
        print(f"  {n:12s} real-time factor {rtf[n]:6.1f}{ratio}" + ("  (target >= 0.80)" if n == "windy" else ""))


if __name__ == "__main__":
    main()
