"""Headless real-time factor: simulated seconds per wall second of one closed-loop flight.

    .venv/bin/python bench/bench_headless.py [--controller pid] [--case figure8] [--duration 20] [--breakdown]

The route's take-off climb counts as flight time; `--duration` sets the total sim time. Issue #23's
targets on one core of the 2-core reference machine: PID figure-8 >= 300, RFPID >= 200.
`--breakdown` flies the flight once more with every call of the loop's parts timed and prints the
microseconds per lockstep tick each part takes (its kernels and the Python around them), and the rest
(the loop itself: logging, checks).
"""

import argparse
import time
from collections import defaultdict
from pathlib import Path

from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


class Timed:
    """``obj`` with the calls of ``methods`` timed into ``totals[label]``."""

    def __init__(self, obj, label, methods, totals):
        self._obj, self._label, self._methods, self._totals = obj, label, methods, totals

    def __getattr__(self, name):
        value = getattr(self._obj, name)
        if name not in self._methods:
            return value
        totals, key = self._totals, f"{self._label}.{name}"

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            out = value(*args, **kwargs)
            totals[key] += time.perf_counter() - t0
            return out
        return timed


def breakdown(setup) -> None:
    totals: dict[str, float] = defaultdict(float)
    loop = ClosedLoop(setup)
    envelope = setup.envelope
    loop.plant = Timed(loop.plant, "plant", {"advance", "estimate"}, totals)
    loop.sensor = Timed(loop.sensor, "sensor", {"measure"}, totals)
    loop.route = Timed(loop.route, "route", {"sample"}, totals)
    loop.position_loop = Timed(loop.position_loop, "position law (+ gain schedule)", {"update"}, totals)
    loop.attitude_loop = Timed(loop.attitude_loop, "attitude law", {"update"}, totals)
    loop.setup = type(setup)(**{**setup.__dict__, "envelope": Timed(envelope, "envelope", {"violation"}, totals)})
    t0 = time.perf_counter()
    result = loop.run()
    wall = time.perf_counter() - t0
    ticks = len(result.samples.t_s)
    print(f"per lockstep tick ({ticks} ticks, {wall / ticks * 1e6:.1f} us each, timers included):")
    for key, total in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {key:<42} {total / ticks * 1e6:7.1f} us")
    print(f"  {'the loop itself (logging, checks, timers)':<42} {(wall - sum(totals.values())) / ticks * 1e6:7.1f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="figure8")
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds (default 20)")
    ap.add_argument("--config-dir", type=Path, default=CONFIG_DIR)
    ap.add_argument("--breakdown", action="store_true", help="also print the time per tick of each part")
    args = ap.parse_args()
    setup = load_run_setup(args.config_dir, args.case, args.controller, seed=0, duration_s=args.duration)
    loop = ClosedLoop(setup)
    t0 = time.perf_counter()
    result = loop.run()
    wall = time.perf_counter() - t0
    sim = float(result.samples.t_s[-1])
    print(f"headless {args.case} {args.controller}: {sim:.1f} sim s at {setup.timing.physics_rate_hz:g} Hz physics "
          f"in {wall:.3f} wall s -> real-time factor {sim / wall:.1f} (status {result.status})")
    if args.breakdown:
        breakdown(setup)


if __name__ == "__main__":
    main()
