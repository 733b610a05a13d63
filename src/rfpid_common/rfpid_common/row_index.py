"""The index a row class's ``take(index)`` keeps (no rclpy, no numba).

The row classes (plant, wind, sensor, controllers) hold one row per vehicle; the batch engine
drops finished flights with ``take(index)``. :func:`check_index` gives the index they all accept:
in range (negative counts from the end), each row at most once, in the order given.
"""

from __future__ import annotations

import numpy as np


def check_index(index, n: int) -> np.ndarray:
    """``index`` as an (M,) intp array of rows of ``n``, negatives made non-negative; IndexError if
    one is out of range, ValueError if a row appears twice."""
    index = np.asarray(index, dtype=np.intp).reshape(-1)
    if index.size and (index.min() < -n or index.max() >= n):
        raise IndexError(f"take: index out of range for {n} vehicles")
    index = np.where(index < 0, index + n, index)
    if np.unique(index).size != index.size:
        raise ValueError("take: an index may keep each vehicle once")
    return index
