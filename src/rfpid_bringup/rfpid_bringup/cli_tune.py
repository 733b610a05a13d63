"""``rfpid tune``: tune one controller variant on the training routes (rfpid_experiments.tuning)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rfpid_bringup.cli_support import add_engine_arguments, headless_engine
from rfpid_common.config_files import ConfigFileError, default_config_dir, installed_copy

DESCRIPTION = """\
Tune a controller variant's free parameters (the tune.space of config/variants.yaml) on the
training routes (train_steps, train_circle, train_lissajous, train_corners) -- never on the test
routes figure8, saddle, urban -- with optuna's TPE sampler and the same trial budget for every
controller. Objective, lower is better: the mean over routes x seeds of
  rmse_m + 0.001 * control_effort_rms_radps + 1.0 * saturation_time_s / sim_duration_s
(a failed flight costs 10), plus a stability check: each trial also flies train_corners on every
seed with the position loop's limits raised (speed 16/12 m/s, acceleration 15 m/s^2, tilt 0.9 rad),
and each of those flights that fails adds 10 / (their number), so a candidate that is stable only
while the clips hold it loses. A variant with a tune.base starts from that variant's tuned file
(fpid from pid, rfpid from fpid): tune those first. Writes config/tuned/<variant>.yaml with the
parameters and their provenance (command, routes, seeds, objective, budget, code version);
`rfpid run/launch/compare` then fly the variant with them. A tuned file already there is kept
(and said so) when its recorded objective is no worse than the one found, or was measured on
other routes or seeds; --force replaces it.
"""


def add_parsers(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("tune", help="tune a controller variant on the training routes",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", required=True, metavar="NAME", help="variant of config/variants.yaml to tune")
    p.add_argument("--budget", type=int, default=40, metavar="N",
                   help="trials, each flying every training route on every seed (default: 40)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="S",
                   help="seeds of the training flights (default: 1000 1001; not the test seeds)")
    p.add_argument("--sampler-seed", type=int, default=0, metavar="S", help="seed of the TPE sampler (default: 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="parallel worker processes (default: one per core)")
    add_engine_arguments(p, "batch", "60 RFPID trials took 76 s against 103 s scalar on 2 cores, same result")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="tuned file to write (default: <config-dir>/tuned/<variant>.yaml; never into the installed "
                        "copy of the configuration, which setup replaces)")
    p.add_argument("--force", action="store_true",
                   help="replace the tuned file even if its recorded objective is better than the one found, or "
                        "was measured on other routes or seeds (without it such a file is kept, and said so)")
    p.add_argument("--config-dir", type=Path, default=None,
                   help="configuration folder (default: $RFPID_CONFIG_DIR, else the installed config)")
    return p


def cmd_tune(args) -> int:
    from tqdm import tqdm

    from rfpid_experiments import tuning

    if args.budget < 1:
        raise ConfigFileError(f"budget: must be at least 1 trial (got {args.budget})")
    engine = headless_engine(args)
    config_dir = Path(args.config_dir or default_config_dir())
    if args.out is None and installed_copy(config_dir):
        raise ConfigFileError(
            f"config-dir: {config_dir} is the installed copy of the configuration, which the next setup or build "
            f"replaces, so the tuned file is not written there; pass --config-dir DIR (e.g. the repository's "
            f"config/) or --out FILE")
    seeds = tuple(args.seeds) if args.seeds else tuning.TRAINING_SEEDS
    show = sys.stderr.isatty() or "RFPID_PROGRESS" in os.environ
    with tqdm(total=args.budget, desc=f"tune {args.controller}", unit="trial", file=sys.stderr,
              disable=not show) as bar:
        def on_trial(n: int, value: float, best: float) -> None:
            bar.set_postfix(objective=f"{value:.4f}", best=f"{best:.4f}")
            bar.update(1)

        result = tuning.tune(config_dir, args.controller, args.budget, seeds, workers=args.workers,
                             sampler_seed=args.sampler_seed, on_trial=on_trial, engine=engine, dask=args.dask)
    written = tuning.write_tuned(config_dir, result, tuning.command_line(config_dir=config_dir), args.sampler_seed,
                                 out=args.out, force=args.force)
    print(f"rfpid tune {args.controller}: best objective {result.best_objective:.4f} "
          f"(start {result.start_objective:.4f}) after {result.trials} trials on {', '.join(result.routes_flown)} "
          f"x seeds {', '.join(map(str, result.seeds))} in {result.wall_s:.0f} s")
    for name, value in result.best.items():
        print(f"  {name} = {value:.6g}")
    if written.written:
        print(f"wrote {written.path}")
    else:
        print(f"kept {written.path}: {written.reason}; --force replaces it, --out FILE writes elsewhere")
    return 0
