"""Batch engine throughput: vehicle physics-steps per second at N = 1 … 4000, beside the scalar engine.

    .venv/bin/python bench/bench_batch.py [--controller rfpid] [--scenario windy] [--sizes 1 10 100 1000 4000]

One run prints, for each batch size N, the vehicle physics-steps per wall second of one
BatchClosedLoop in this process (one core), the engine state per vehicle (every array the plant,
sensor, wind and controllers hold, divided by N; the logged time series are extra and printed
beside it), and the same figure of the scalar engine (ClosedLoop, one flight); then the best N
flown on every core at once (rfpid_experiments.batch_grid). Issue #14's targets: >= 1e6 vehicle
physics-steps/s on this 2-core machine at the best N, RFPID with wind on; <= 10 KiB of engine
state per vehicle. Flights are the figure-8 with seeds 0 … N-1; setting up (loading the
configuration, sampling the route) is not timed.
"""

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rfpid_experiments.batch_engine import LOG_COLUMNS, BatchClosedLoop, load_setups
from rfpid_experiments.flights import FlightSpec
from rfpid_experiments.headless_run import ClosedLoop

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def state_bytes(obj, seen=None) -> int:
    """Bytes of every numpy array reachable from ``obj`` through attributes, lists, tuples and dicts."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes if obj.base is None or id(obj.base) not in seen else 0
    if isinstance(obj, (list, tuple)):
        return sum(state_bytes(o, seen) for o in obj)
    if isinstance(obj, dict):
        return sum(state_bytes(o, seen) for o in obj.values())
    if isinstance(obj, np.random.Generator):
        return 0
    fields = getattr(obj, "__dict__", None)
    if fields is None or type(obj).__module__.split(".")[0] not in ("rfpid_sim", "rfpid_control", "rfpid_experiments",
                                                                   "rfpid_common"):
        return 0
    return sum(state_bytes(o, seen) for o in fields.values())


def specs(args, n: int, duration_s: float) -> list[FlightSpec]:
    return [FlightSpec(args.case, args.controller, seed, duration_s=duration_s, config_dir=str(args.config_dir),
                       scenario=args.scenario) for seed in range(n)]


def physics_steps(results) -> int:
    return sum((len(r.samples.t_s) - 1) * r.setup.timing.physics_steps_per_tick for r in results)


_barrier = None


def _init_worker(barrier) -> None:
    global _barrier
    _barrier = barrier


def fly_batch_timed(flight_specs) -> tuple[int, float, float]:
    """Build the batch, wait for the other workers, fly it: (physics steps, start, end) [perf_counter]."""
    loop = BatchClosedLoop(load_setups(flight_specs))
    if _barrier is not None:
        _barrier.wait()
    t0 = time.perf_counter()
    results = loop.run()
    return physics_steps(results), t0, time.perf_counter()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="figure8")
    ap.add_argument("--controller", default="rfpid")
    ap.add_argument("--scenario", default="windy", help="config/scenarios/ name (default windy: steady wind + Dryden)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 100, 1000, 4000])
    ap.add_argument("--vehicle-steps", type=float, default=2e7,
                    help="physics steps per batch size, summed over vehicles (sets each size's flight length; "
                         "between 2 and 20 s of sim time)")
    ap.add_argument("--config-dir", type=Path, default=CONFIG_DIR)
    args = ap.parse_args()

    scalar = ClosedLoop(load_setups(specs(args, 1, 20.0))[0])
    t0 = time.perf_counter()
    result = scalar.run()
    scalar_rate = physics_steps([result]) / (time.perf_counter() - t0)
    print(f"scalar engine {args.controller} {args.case} {args.scenario}: {scalar_rate:,.0f} vehicle physics-steps/s "
          f"(one flight, 20 s; status {result.status})")
    print(f"{'N':>6} {'sim s':>6} {'steps/s':>12} {'x scalar':>9} {'state/vehicle':>14} {'log/vehicle':>12}")
    best = (0.0, 1, 20.0)
    for n in args.sizes:
        duration = float(min(20.0, max(2.0, round(args.vehicle_steps / (n * 1000.0), 1))))
        loop = BatchClosedLoop(load_setups(specs(args, n, duration)))
        state = (state_bytes(loop.plant) + state_bytes(loop.sensor) + state_bytes(loop.groups)) / n
        t0 = time.perf_counter()
        results = loop.run()
        wall = time.perf_counter() - t0
        rate = physics_steps(results) / wall
        failed = [r.status for r in results if r.status != "ok"]
        log_bytes = (round(duration * 250) + 1) * LOG_COLUMNS * 8
        print(f"{n:>6} {duration:>6.1f} {rate:>12,.0f} {rate / scalar_rate:>9.1f} {state / 1024:>10.2f} KiB "
              f"{log_bytes / 1024:>8.0f} KiB" + (f"  {len(failed)} failed (first: {failed[0]})" if failed else ""))
        if rate > best[0]:
            best = (rate, n, duration)
    _, n, duration = best
    cores = os.cpu_count() or 1
    barrier = multiprocessing.get_context("spawn").Barrier(cores)
    with ProcessPoolExecutor(max_workers=cores, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_init_worker, initargs=(barrier,)) as pool:
        done = list(pool.map(fly_batch_timed, [specs(args, n, duration)] * cores))
    total = sum(steps for steps, _, _ in done)
    wall = max(end for _, _, end in done) - min(start for _, start, _ in done)
    print(f"best N = {n}, one batch per core on {cores} cores at once: {total / wall:,.0f} vehicle physics-steps/s "
          f"({total / wall / scalar_rate:.1f} x one scalar core; from the first batch's start to the last one's end)")


if __name__ == "__main__":
    main()
