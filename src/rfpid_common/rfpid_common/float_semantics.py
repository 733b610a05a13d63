"""Python's float built-ins as compiled helpers, so that kernels give the readable code's numbers bit for bit.

- :func:`py_min`, :func:`py_max`: the two-argument ``min``/``max`` built-ins. They keep the first
  argument unless the second is strictly smaller (larger), which fixes the result for signed zeros
  and NaN where ``np.minimum``/``np.maximum`` and C's ``fmin``/``fmax`` answer otherwise; so
  ``min(max(x, lo), hi)`` is ``py_min(py_max(x, lo), hi)``.
- :func:`py_hypot`: ``math.hypot(x, y)``. CPython does not call the C library's ``hypot`` (which
  numba and numpy call): it scales by a power of two, squares and adds in double length and
  corrects the square root once (CPython 3.11 ``Modules/mathmodule.c``, ``vector_norm``). The
  two differ in the last bit on about 0.5 % of inputs.

Each is ``@njit`` (callable from kernels and from Python; with ``NUMBA_DISABLE_JIT=1`` plain Python).
"""

from __future__ import annotations

import math

from numba import njit

_VELTKAMP = 134217729.0     # 2**27 + 1: splits a double into two halves of 26 bits


@njit(cache=True)
def py_min(a: float, b: float) -> float:
    """``min(a, b)``: b only if b < a."""
    return b if b < a else a


@njit(cache=True)
def py_max(a: float, b: float) -> float:
    """``max(a, b)``: b only if b > a."""
    return b if b > a else a


@njit(cache=True)
def _two_product(x: float, y: float):
    """(z, zz) with z = fl(x·y) and z + zz = x·y exactly (Dekker's product on Veltkamp halves)."""
    t = x * _VELTKAMP
    xh = t - (t - x)
    xl = x - xh
    t = y * _VELTKAMP
    yh = t - (t - y)
    yl = y - yh
    z = x * y
    return z, (((xh * yh - z) + xh * yl) + xl * yh) + xl * yl


@njit(cache=True)
def py_hypot(a: float, b: float) -> float:
    """``math.hypot(a, b)`` as CPython 3.11 computes it (see the module docstring)."""
    x, y = abs(a), abs(b)
    top = 0.0
    if x > top:
        top = x
    if y > top:
        top = y
    if math.isinf(top):
        return top
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if top == 0.0:
        return top
    exponent = math.frexp(top)[1]
    if exponent < -1023:
        # Subnormal: 2**-exponent would overflow, so the terms are divided by the largest instead.
        csum, frac = 1.0, 0.0
        for v in (x, y):
            v = v / top
            v = v * v
            old = csum
            csum += v
            frac += (old - csum) + v
        return top * math.sqrt(csum - 1.0 + frac)
    scale = math.ldexp(1.0, -exponent)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v = v * scale                        # lossless scaling
        hi, lo = _two_product(v, v)          # lossless squaring
        s = csum + hi                        # lossless addition
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)    # differential correction
    return h / scale
