"""RBF gain drift with and without leakage: kp1 on x over a long figure-8, four update laws.

    .venv/bin/python docs/examples/rbf_leakage_drift.py [--seconds 60] [--init-seeds 0 1 2] [--out docs/rbf_kp1_drift.png]

Flies the figure-8 headless (nominal scenario) for each RFPID update law, with the tuned parameters
of config/tuned/ where they exist:

- ``rfpid``, k1 leak off: the paper's eq. (27) to the letter (no leakage at all);
- ``rfpid``: as shipped, k1 leaks at ``rbf.k1_leak_per_s`` (sigma-modification of k1 only);
- ``rfpid_sigma``: sigma-modification of the weights and of k1 (tuned rates);
- ``rfpid_emod``: e-modification of the weights and of k1 (tuned rates).

Plots kp1 of the x axis against time for every initialisation seed, one panel per law, and prints
the final kp1, its largest value and the flight's RMSE per law and seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rfpid_common.config_files import default_config_dir  # noqa: E402
from rfpid_experiments.flight_setup import load_run_setup  # noqa: E402
from rfpid_experiments.headless_run import ClosedLoop  # noqa: E402

LAWS = (("rfpid, no leakage (the paper's eq. 27)", "rfpid", {"position_loop.rbf.k1_leak_per_s": 0.0}),
        ("rfpid as shipped (k1 leak only)", "rfpid", {}),
        ("rfpid_sigma (sigma-modification)", "rfpid_sigma", {}),
        ("rfpid_emod (e-modification)", "rfpid_emod", {}))


def kp1_series(controller: str, overrides: dict, seconds: float, init_seed: int, config_dir: Path):
    """(t [s], kp1 of x, RMSE [m]) of one figure-8 flight of ``seconds``."""
    setup = load_run_setup(config_dir, "figure8", controller, seed=0, init_seed=init_seed, duration_s=seconds,
                           overrides={"trajectory.figure8.duration_s": seconds, **overrides})
    loop = ClosedLoop(setup)
    every = setup.timing.ticks_per_position_update
    t, kp1 = [], []

    def sample(k: int, _n: int) -> None:
        if k % every == 0:
            t.append(k * setup.timing.tick_s)
            kp1.append(loop.schedules["position"].last[0].k1[0])

    result = loop.run(on_tick=sample)
    return np.array(t), np.array(kp1), result.summary()["rmse_m"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="figure-8 time after the climb [s]")
    parser.add_argument("--init-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("docs/rbf_kp1_drift.png"))
    parser.add_argument("--config-dir", type=Path, default=None)
    args = parser.parse_args()
    config_dir = args.config_dir or default_config_dir()
    fig, axes = plt.subplots(len(LAWS), 1, figsize=(9, 2.2 * len(LAWS)), sharex=True, sharey=True)
    print(f"{'law':<42} {'init seed':>9} {'kp1 final':>10} {'kp1 max':>8} {'RMSE [m]':>9}")
    for ax, (label, controller, overrides) in zip(axes, LAWS):
        for seed in args.init_seeds:
            t, kp1, rmse = kp1_series(controller, overrides, args.seconds, seed, config_dir)
            ax.plot(t, kp1, label=f"init seed {seed}", linewidth=1.0)
            rmse_text = f"{rmse:9.3f}" if rmse is not None else "   failed"
            print(f"{label:<42} {seed:>9} {kp1[-1]:10.3f} {kp1.max():8.3f} {rmse_text}")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("kp1 (x) [1/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"RBF gain compensation kp1 on x, figure-8 for {args.seconds:g} s (nominal)", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
