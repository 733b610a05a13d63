"""Every scenario × controller × route through the launched node graph, checked against headless.

    .venv/bin/python bench/scenario_graph_equals_headless.py [--scenarios all] [--controllers pid,fpid,rfpid,pid_ff,se3]
                                                            [--cases figure8,saddle,urban] [--seed 0] [--duration S]

For each cell: one lockstep flight through the graph (one process per node, isolated DDS
domain, no recording) and the headless flight of the same configuration and seed; prints the
status of both, the largest position, attitude and rotor-command differences over the flight,
and the graph's real-time factor. The tests check graph == headless for a few scenarios in CI
(test/graph/test_scenario_graph.py); this runs the whole grid (about 10 s of wall time per flight).
Exit status 1 if any cell differs by more than 1e-9 or fails in one mode only.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from rfpid_bringup.launcher import LaunchError, launch_flight
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_experiments.scenarios import parse_list

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
TOLERANCE = 1e-9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="all")
    ap.add_argument("--controllers", default="pid,fpid,rfpid,pid_ff,se3")
    ap.add_argument("--cases", default="figure8,saddle,urban")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="sim seconds (default: each route's own)")
    ap.add_argument("--config-dir", type=Path, default=CONFIG_DIR)
    args = ap.parse_args()
    cells = [(s, c, k) for s in parse_list(args.scenarios, args.config_dir) for k in args.cases.split(",")
             for c in args.controllers.split(",")]
    worst, bad, t0 = 0.0, 0, time.monotonic()
    print(f"{'scenario':12s} {'route':8s} {'controller':10s} {'graph':>8s} {'headless':>8s} "
          f"{'max|dp| m':>10s} {'max|dθ| rad':>11s} {'max|dϖ| rad/s':>13s} {'graph RTF':>9s}", flush=True)
    for i, (scenario, controller, case) in enumerate(cells):
        headless = ClosedLoop(load_run_setup(args.config_dir, case, controller, args.seed, args.duration,
                                             scenario=scenario)).run()
        try:
            launched = launch_flight(args.config_dir, case, controller, args.seed, args.duration, scenario=scenario,
                                     progress=False, log_dir=(Path("runs") / "logs" / "scenario_grid"
                                                              / f"{scenario}_{case}_{controller}"))
            graph, summary = launched.vehicles[0], launched.summaries()[0]
            status = graph.status
        except LaunchError as err:
            graph, summary, status = None, {}, f"graph: {err}"
        diffs = (float("nan"),) * 3
        if (graph is not None and graph.samples is not None
                and graph.samples.position_m.shape == headless.samples.position_m.shape):
            diffs = tuple(float(np.max(np.abs(getattr(graph.samples, f) - getattr(headless.samples, f))))
                          for f in ("position_m", "euler_rad", "rotor_command_radps"))
        same = status == headless.status and all(d <= TOLERANCE for d in diffs)
        bad += not same
        worst = max([worst] + [d for d in diffs if d == d])
        rtf = summary.get("real_time_factor")
        print(f"{scenario:12s} {case:8s} {controller:10s} {status[:8]:>8s} {headless.status[:8]:>8s} "
              f"{diffs[0]:10.1e} {diffs[1]:11.1e} {diffs[2]:13.1e} {rtf if rtf is None else f'{rtf:9.2f}'}"
              + ("" if same else "   <-- differs"), flush=True)
        print(f"  [{i + 1}/{len(cells)}, {time.monotonic() - t0:.0f} s]", file=sys.stderr, flush=True)
    print(f"{len(cells)} cells, {len(cells) - bad} equal to headless within {TOLERANCE:g}; "
          f"largest difference {worst:.1e}; {time.monotonic() - t0:.0f} s wall")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
