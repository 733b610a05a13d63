"""Independent random streams of a flight, derived from its seeds with numpy's SeedSequence.

A flight has two seeds: ``seed`` drives the disturbance (the air-drag sequence of the plant),
``init_seed`` the controller's initialisation (the RBF networks' initial centres); by default
they are equal. Each stream is a child of its own SeedSequence (``SeedSequence(seed).spawn``
order: DISTURBANCE, SENSOR_NOISE, CONTROLLER_INIT), so the streams are statistically
independent even when the two seeds are equal, and ``rfpid compare`` can vary one while
holding the other (docs/architecture.md, "Experiments").
"""

from __future__ import annotations

import numpy as np

DISTURBANCE = 0
SENSOR_NOISE = 1
CONTROLLER_INIT = 2


def stream_seed(seed: int | tuple[int, ...], stream: int, *keys: int) -> int:
    """A 63-bit seed for ``numpy.random.default_rng`` of ``stream`` of ``seed`` (one int, or a tuple
    of ints mixed together), further split by ``keys`` (e.g. loop and axis)."""
    entropy = [int(s) for s in seed] if isinstance(seed, tuple) else int(seed)
    child = np.random.SeedSequence(entropy, spawn_key=(int(stream), *(int(k) for k in keys)))
    return int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
