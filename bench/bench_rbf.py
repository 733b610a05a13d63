"""Per-call cost of the RBF gain compensator (one axis, one position-loop tick).

Prints the mean time per ``RbfGainCompensator.step`` call, and in the same run its ratio
to a plain ``PidAxis.update`` call, to the 100 µs target and to the tick budget at 250 Hz.

    .venv/bin/python bench/bench_rbf.py [calls]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from rfpid_control.pid_axis import PidAxis
from rfpid_control.rbf_compensator import RbfConfig, RbfGainCompensator

DT = 0.02


def inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    z, y, out = np.zeros(3), 0.0, []
    for _ in range(n):
        z = 0.95 * z + math.sqrt(1 - 0.95**2) * rng.normal(size=3) * (0.5, 0.5, 1.0)
        y += DT * 1.2 * math.tanh(float(z[0]))
        out.append((float(z[0]), float(z[1]), float(z[2]), y, (2.0, 0.3, 0.2)))
    return out


def per_call_s(fn, data, repeats: int = 3) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for args in data:
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / len(data))
    return best


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    data = inputs(n)
    comp = RbfGainCompensator(RbfConfig())
    pid = PidAxis(2.0, 0.3, 0.2, output_limit=5.0, integral_limit=1.0)
    per_call_s(lambda e, i, d, y, k0: comp.step(e, i, d, y, k0, DT), data[:2000], repeats=1)  # warm-up
    t_rbf = per_call_s(lambda e, i, d, y, k0: comp.step(e, i, d, y, k0, DT), data)
    t_pid = per_call_s(lambda e, i, d, y, k0: pid.update(e, d, DT, kp=k0[0], ki=k0[1], kd=k0[2]), data)
    print(f"RbfGainCompensator.step: {t_rbf * 1e6:.1f} us/call (best of 3 x {n} calls, resets {comp.resets})")
    print(f"PidAxis.update:          {t_pid * 1e6:.2f} us/call")
    print(f"ratio rbf/pid:           {t_rbf / t_pid:.1f}")
    print(f"ratio to 100 us target:  {t_rbf / 100e-6:.2f}")
    print(f"ratio to a 250 Hz tick (3 axes): {3 * t_rbf / (1 / 250):.3f}")


if __name__ == "__main__":
    main()
