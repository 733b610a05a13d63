"""RBF gain drift with and without leakage: kp1 on x over a long figure-8, four update laws.

    .venv/bin/python docs/examples/rbf_leakage_drift.py [--seconds 60] [--init-seeds 0 1 2] [--open-bound]
                                                       [--out docs/rbf_kp1_drift.png]

Flies the figure-8 headless (nominal scenario) for each RFPID update law, with the tuned parameters
of config/tuned/ where they exist:

- ``rfpid``, k1 leak off: the paper's eq. (27) to the letter (no leakage at all);
- ``rfpid``: as shipped, k1 leaks at ``rbf.k1_leak_per_s`` (sigma-modification of k1 only);
- ``rfpid_sigma``: sigma-modification of the weights and of k1 (tuned rates);
- ``rfpid_emod``: e-modification of the weights and of k1 (tuned rates).

Plots kp1 of the x axis against time for every initialisation seed, one panel per law, and prints
the final kp1, its largest value and the flight's RMSE per law and seed.

``--open-bound`` shows the mechanism the tuned bounds hide: kp1's upper bound back at
controller.yaml's 1.0 (the tuned RFPID bounds it at a few hundredths, where it sits from the first
seconds on, with or without leakage), and the leak rates at round values instead of the tuned
ones (which the protocol left near the bottom of their ranges): sigma 0.5 /s, e-modification
5 /(m s) and 5 /m.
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


OPEN_BOUND = {"position_loop.rbf.k1_max": [1.0, 0.2, 0.02]}
OPEN_RATES = {"rfpid_sigma": {"position_loop.rbf.k1_leak_per_s": 0.5, "position_loop.rbf.weight_leak_per_s": 0.5},
              "rfpid_emod": {"position_loop.rbf.k1_emod_per_m_s": 5.0, "position_loop.rbf.weight_emod_per_m": 5.0}}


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
    parser.add_argument("--open-bound", action="store_true", help="kp1's bound at 1.0, round leak rates (above)")
    args = parser.parse_args()
    config_dir = args.config_dir or default_config_dir()
    fig, axes = plt.subplots(len(LAWS), 1, figsize=(9, 2.2 * len(LAWS)), sharex=True, sharey=True)
    print(f"{'law':<42} {'init seed':>9} {'kp1 final':>10} {'kp1 max':>8} {'RMSE [m]':>9}")
    for ax, (label, controller, overrides) in zip(axes, LAWS):
        for seed in args.init_seeds:
            if args.open_bound:
                overrides = {**overrides, **OPEN_BOUND, **OPEN_RATES.get(controller, {})}
            t, kp1, rmse = kp1_series(controller, overrides, args.seconds, seed, config_dir)
            ax.plot(t, kp1, label=f"init seed {seed}", linewidth=1.0)
            rmse_text = f"{rmse:9.3f}" if rmse is not None else "   failed"
            print(f"{label:<42} {seed:>9} {kp1[-1]:10.3f} {kp1.max():8.3f} {rmse_text}")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("kp1 (x) [1/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    bounds = "kp1 bound 1.0, round leak rates" if args.open_bound else "tuned parameters"
    fig.suptitle(f"RBF gain compensation kp1 on x, figure-8 for {args.seconds:g} s (nominal; {bounds})", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
