"""Time per call of our fuzzy gain scheduler vs scikit-fuzzy on the same rule base.

Run: ``python bench/bench_fuzzy.py [points]``. Both run the bundled
``config/fuzzy_rules.yaml`` on the same seeded (e, ec) pairs. scikit-fuzzy is
the oracle of test/rfpid_control/test_fuzzy_scheduler.py (test/support/fuzzy_oracle.py;
241-sample universes, coarser than our 481-point grid), used as a controller would: one ``compute()`` per tick
with default ControlSystemSimulation settings. Its array mode (all points in
one ``compute()``) is timed too, per point, for reference. Target: ours ≥ 200×
faster than the per-tick ControlSystemSimulation.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RULES = ROOT / "config" / "fuzzy_rules.yaml"
for sub in ("src/rfpid_common", "src/rfpid_sim", "src/rfpid_control", "test/support"):
    sys.path.insert(0, str(ROOT / sub))

import numpy as np  # noqa: E402
from fuzzy_oracle import IDENTITY, skfuzzy_simulation  # noqa: E402

from rfpid_control.fuzzy_scheduler import OUTPUTS, FuzzyGainScheduler, FuzzySchedulerConfig, load_rule_base  # noqa: E402


def main(points: int = 100) -> None:
    warnings.simplefilter("ignore", DeprecationWarning)  # inside skfuzzy 0.5
    rule_base = load_rule_base(RULES)
    ours = FuzzyGainScheduler(rule_base, FuzzySchedulerConfig.from_params(IDENTITY))
    pts = np.random.default_rng(1).uniform(-5.0, 5.0, size=(points, 2)).tolist()

    repeats = 100
    start = time.perf_counter()
    for _ in range(repeats):
        for e, ec in pts:
            ours.infer(e, ec)
    t_ours = (time.perf_counter() - start) / (repeats * points)

    sim = skfuzzy_simulation(rule_base)
    reference = []
    start = time.perf_counter()
    for e, ec in pts:
        sim.input["e"] = e
        sim.input["ec"] = ec
        sim.compute()
        reference.append([sim.output[k] for k in OUTPUTS])
    t_sk = (time.perf_counter() - start) / points
    spans = [rule_base.variables[k].hi - rule_base.variables[k].lo for k in OUTPUTS]
    worst = np.max(np.abs(np.array(reference) - [ours.infer(e, ec) for e, ec in pts]) / spans, axis=0)

    sim = skfuzzy_simulation(rule_base)
    arr = np.array(pts)
    start = time.perf_counter()
    sim.input["e"] = arr[:, 0]
    sim.input["ec"] = arr[:, 1]
    sim.compute()
    t_sk_array = (time.perf_counter() - start) / points

    print(f"rule base: {RULES} ({len(rule_base.rules)} rules), {points} (e, ec) pairs")
    print(f"ours (FuzzyGainScheduler.infer):          {t_ours * 1e6:10.1f} us/call")
    print(f"scikit-fuzzy ControlSystemSimulation:     {t_sk * 1e6:10.1f} us/call")
    print(f"scikit-fuzzy array mode (one compute):    {t_sk_array * 1e6:10.1f} us/point")
    print("max |ours - skfuzzy| / range (kp0, ki0, kd0): "
          + ", ".join(f"{x:.1e}" for x in worst))
    print(f"ratio skfuzzy per-call / ours:  {t_sk / t_ours:8.0f}x  (target >= 200x)")
    print(f"ratio skfuzzy array mode / ours: {t_sk_array / t_ours:7.0f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
