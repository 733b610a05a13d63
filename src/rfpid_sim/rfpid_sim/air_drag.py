"""The paper's "unstable air resistance" disturbance (§V), as a seeded schedule.

The quadratic drag coefficient k_d [N/(m/s)²] is drawn uniformly from
``drag_coefficient_range`` (Table 2: 0.07–0.075) and redrawn every
``drag_redraw_interval_s`` of sim time. The sequence depends only on the seed,
so controllers flown with the same seed meet the same disturbance
(docs/architecture.md, "Departures from the paper", Air resistance).
"""

from __future__ import annotations

import numpy as np


def draw_index(t_s: float, redraw_interval_s: float) -> int:
    """Which draw holds at sim time t_s: draw i on [i·T, (i+1)·T), draw 0 also before t = 0."""
    return int(t_s // redraw_interval_s) if t_s > 0.0 else 0


class DragSchedule:
    """Piecewise-constant k_d(t): draw i holds on [i·T, (i+1)·T)."""

    def __init__(self, coefficient_range: tuple[float, float], redraw_interval_s: float, seed: int):
        self.low, self.high = (float(x) for x in coefficient_range)
        self.redraw_interval_s = float(redraw_interval_s)
        self._rng = np.random.default_rng(seed)
        self._draws: list[float] = []

    def index(self, t_s: float) -> int:
        """Which draw holds at sim time t_s (0 up to the first redraw, and before t = 0)."""
        return draw_index(t_s, self.redraw_interval_s)

    def coefficient(self, t_s: float) -> float:
        """k_d in force at sim time t_s [N/(m/s)²]."""
        index = self.index(t_s)
        while len(self._draws) <= index:
            self._draws.append(float(self._rng.uniform(self.low, self.high)))
        return self._draws[index]
