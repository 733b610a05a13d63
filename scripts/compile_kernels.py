"""Compile every numba kernel into its on-disk cache; scripts/setup_venv.sh runs it after installing.

    .venv/bin/python scripts/compile_kernels.py

Numba compiles a kernel on its first call, for the argument types of that call, and with
``cache=True`` keeps the machine code in the ``__pycache__`` folder beside the installed module,
where every later process (``rfpid run``, the nodes, the test workers) loads it instead of compiling.
This script makes those first calls: it flies every controller variant in every scenario for a fraction of
a second, headless (N = 1: what the nodes and the headless loop call) and on the batch engine (N = 2), so no
user's first flight pays for the compilation. It prints how long that took.
Kernels compile for argument types, not values, so one flight per law and one per scenario covers them.
"""

import time

from rfpid_common.config_files import default_config_dir
from rfpid_experiments import scenarios, variants
from rfpid_experiments.batch_engine import fly_setups
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

DURATION_S = 0.3


def main() -> None:
    config_dir = default_config_dir()
    t0 = time.perf_counter()
    flights = 0
    # Every law with the nominal plant, then every scenario's plant and sensor with one law.
    flown = [(controller, scenarios.NOMINAL) for controller in variants.load_variants(config_dir)]
    flown += [("rfpid", scenario) for scenario in scenarios.available(config_dir) if scenario != scenarios.NOMINAL]
    for controller, scenario in flown:
        setups = [load_run_setup(config_dir, "figure8", controller, seed, DURATION_S, scenario=scenario)
                  for seed in (0, 1)]
        ClosedLoop(setups[0]).run()
        fly_setups(setups)
        flights += 3
    print(f"[setup] compiled the kernels ({flights} short flights) in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
