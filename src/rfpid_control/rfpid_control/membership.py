"""Piecewise-linear fuzzy membership functions (paper §III.A, Fig. 4).

Every set is a trapezoid ``(a, b, c, d)`` with ``a <= b <= c <= d``: zero
outside ``[a, d]``, rising on ``[a, b]``, one on ``[b, c]``, falling on
``[c, d]``. A triangle ``(a, b, c)`` is the trapezoid ``(a, b, b, c)``; a
shoulder is a trapezoid whose flat top reaches the universe edge
(``a == b == lo`` or ``c == d == hi``). Values agree point for point with
scikit-fuzzy's ``trimf``/``trapmf`` (membership 1 at ``x == b``, also when
``a == b``).
"""

from __future__ import annotations

import numpy as np


def as_trapezoid(points) -> tuple[float, float, float, float]:
    """``(a, b, c)`` or ``(a, b, c, d)`` as a trapezoid ``(a, b, c, d)``."""
    p = tuple(float(v) for v in points)
    if len(p) == 3:
        return (p[0], p[1], p[1], p[2])
    if len(p) == 4:
        return p  # type: ignore[return-value]
    raise ValueError(f"a membership function has 3 (triangle) or 4 (trapezoid) points, got {len(p)}")


def trapezoid(x: float, a: float, b: float, c: float, d: float) -> float:
    """Membership of the scalar ``x`` in the trapezoid ``(a, b, c, d)`` (plain floats)."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    return (d - x) / (d - c)


def trapezoid_grid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Membership of every point of the array ``x`` in the trapezoid ``(a, b, c, d)``."""
    x = np.asarray(x, dtype=float)
    y = np.zeros_like(x)
    rise = (x > a) & (x < b)
    y[rise] = (x[rise] - a) / (b - a)
    fall = (x > c) & (x < d)
    y[fall] = (d - x[fall]) / (d - c)
    y[(x >= b) & (x <= c)] = 1.0
    return y
