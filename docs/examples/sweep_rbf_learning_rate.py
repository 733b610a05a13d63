"""Sweep RFPID's kp learning rate eta_p (eq. 27) on the urban route, without touching any config file.

    .venv/bin/python docs/examples/sweep_rbf_learning_rate.py

Each flight is a headless run of the variant ``rfpid`` (with its tuned parameters, when
config/tuned/rfpid.yaml exists) with one in-memory override; the flights of a sweep run in
parallel on every core. Prints the RMSE, control effort and the largest tracking error per value.
"""

import numpy as np

import rfpid_experiments as rx

ETA_P = [0.0, 5.0, 20.0, 80.0]
SEEDS = range(3)

specs = [rx.FlightSpec("urban", "rfpid", seed, duration_s=12.0, overrides={"position_loop.rbf.eta_p": eta})
         for eta in ETA_P for seed in SEEDS]
flights = rx.fly_grid(specs, keep_samples=True)
print(f"{'eta_p':>6} | {'RMSE [m]':>14} | {'effort RMS [rad/s]':>18} | max |error| [m]")
for i, eta in enumerate(ETA_P):
    group = flights[i * len(SEEDS):(i + 1) * len(SEEDS)]
    ok = [f for f in group if f.status == "ok"]
    rmse = np.array([f.summary["rmse_m"] for f in ok])
    effort = np.array([f.summary["control_effort_rms_radps"] for f in ok])
    worst = max(float(np.linalg.norm(f.samples.reference_m - f.samples.position_m, axis=1).max()) for f in ok)
    print(f"{eta:6.1f} | {rmse.mean():.4f} ± {rmse.std(ddof=1):.4f} | {effort.mean():18.1f} | {worst:.3f}"
          f"   ({len(ok)}/{len(group)} flights ok)")
