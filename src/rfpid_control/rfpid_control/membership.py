"""Piecewise-linear fuzzy membership functions (paper §III.A, Fig. 4).

Every set is a trapezoid ``(a, b, c, d)`` with ``a <= b <= c <= d``: zero
outside ``[a, d]``, rising on ``[a, b]``, one on ``[b, c]``, falling on
``[c, d]``. A triangle ``(a, b, c)`` is the trapezoid ``(a, b, b, c)``; a
shoulder is a trapezoid whose flat top reaches the universe edge
(``a == b == lo`` or ``c == d == hi``). Values agree point for point with
scikit-fuzzy's ``trimf``/``trapmf`` (membership 1 at ``x == b``, also when
``a == b``).

``trapezoid`` is a compiled kernel (numba), called from the fuzzy inference
kernel of rfpid_control.fuzzy_scheduler; ``trapezoid_grid`` is the same
function over every point of an array.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def as_trapezoid(points) -> tuple[float, float, float, float]:
    """``(a, b, c)`` or ``(a, b, c, d)`` as a trapezoid ``(a, b, c, d)``."""
    p = tuple(float(v) for v in points)
    if len(p) == 3:
        return (p[0], p[1], p[1], p[2])
    if len(p) == 4:
        return p  # type: ignore[return-value]
    raise ValueError(f"a membership function has 3 (triangle) or 4 (trapezoid) points, got {len(p)}")


@njit(cache=True)
def trapezoid(x: float, a: float, b: float, c: float, d: float) -> float:
    """Membership of the scalar ``x`` in the trapezoid ``(a, b, c, d)`` (plain floats)."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    return (d - x) / (d - c)


@njit(cache=True)
def _trapezoid_points(x: np.ndarray, a: float, b: float, c: float, d: float, out: np.ndarray) -> None:
    """out[i] = trapezoid(x[i], a, b, c, d) over a 1-D array (rows independent)."""
    for i in range(x.shape[0]):
        out[i] = trapezoid(x[i], a, b, c, d)


def trapezoid_grid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Membership of every point of the array ``x`` in the trapezoid ``(a, b, c, d)`` (same shape, float)."""
    x = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(x).reshape(-1)
    out = np.empty_like(flat)
    _trapezoid_points(flat, float(a), float(b), float(c), float(d), out)
    return out.reshape(x.shape)
