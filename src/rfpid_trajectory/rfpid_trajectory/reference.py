"""What every reference route gives the controller: ``ReferenceSample`` and ``Route``.

A route is a function of sim time t ≥ 0 in the ENU ``map`` frame (z up): the
desired position p_d, velocity v_d and acceleration of the position loop
(paper §II.C, eq. 9-14), and the task-decision yaw Ψ_d. Before ``duration_s`` it
follows its shape; from ``duration_s`` on it holds the final point at rest.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

# Gauss-Legendre nodes on [0, 1] for reference_length_m (8 nodes: exact for
# polynomials of degree 15; on 0.05 s sub-intervals the speed of every route is
# integrated to ~1e-12 relative).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_GL_STEP_S = 0.05


@dataclass(frozen=True, eq=False, slots=True)
class ReferenceSample:
    """Reference state at one instant, ENU ``map`` frame, SI units.

    ``position_m``, ``velocity_mps``, ``acceleration_mps2`` are float arrays of
    shape (3,). ``eq=False``: samples hold arrays, compare their fields.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    yaw_rad: float
    yaw_rate_radps: float


def _frozen(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    x.flags.writeable = False
    return x


class Route(ABC):
    """A reference route on [0, duration_s], held at rest afterwards.

    Subclasses set ``duration_s`` and implement ``_evaluate(t_s)`` for
    0 ≤ t_s ≤ duration_s; ``sample`` adds the argument check and the hold.
    """

    duration_s: float
    _final: ReferenceSample | None = None

    @abstractmethod
    def _evaluate(self, t_s: float) -> ReferenceSample:
        """The reference at 0 ≤ t_s ≤ duration_s."""

    def breakpoints_s(self) -> tuple[float, ...]:
        """Times where the reference changes piece (the speed may have a kink)."""
        return (0.0, self.duration_s)

    def sample(self, t_s: float) -> ReferenceSample:
        """The reference at sim time ``t_s`` ≥ 0 (any size; past the end it holds)."""
        if not t_s >= 0.0:  # also refuses NaN
            raise ValueError(f"route time must be >= 0 (got {t_s!r})")
        if t_s >= self.duration_s:
            return self.final_sample()
        return self._evaluate(float(t_s))

    def final_sample(self) -> ReferenceSample:
        """The held end state: final position and yaw, zero velocity and acceleration."""
        if self._final is None:
            end = self._evaluate(self.duration_s)
            zero = _frozen(np.zeros(3))
            self._final = ReferenceSample(_frozen(end.position_m), zero, zero, end.yaw_rad, 0.0)
        return self._final

    def reference_length_m(self) -> float:
        """Length of the reference path over [0, duration_s] (∫|v_d| dt).

        Composite 8-point Gauss-Legendre quadrature of the speed on ≤ 0.05 s
        sub-intervals between ``breakpoints_s()``.
        """
        total = 0.0
        cuts = sorted(set(self.breakpoints_s()))
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b <= a:
                continue
            n = max(1, math.ceil((b - a) / _GL_STEP_S))
            edges = np.linspace(a, b, n + 1)
            for lo, hi in zip(edges[:-1], edges[1:]):
                h = hi - lo
                speeds = [math.sqrt(float(np.dot(v, v)))
                          for v in (self._evaluate(lo + h * x).velocity_mps for x in _GL_X)]
                total += h * float(np.dot(_GL_W, speeds))
        return total

    def path_points(self, n: int) -> np.ndarray:
        """(n, 3) positions at n evenly spaced times over [0, duration_s], for drawing."""
        if n < 2:
            raise ValueError(f"path_points needs n >= 2 (got {n})")
        times = np.linspace(0.0, self.duration_s, n)
        return np.array([self.sample(float(t)).position_m for t in times])
