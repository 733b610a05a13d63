"""The second-order low-pass filter of INDI, exactly discretised, as a kernel over rows.

Smeur, Chu and de Croon, "Adaptive incremental nonlinear dynamic inversion for attitude control of
micro air vehicles", JGCD 39(3), 2016, §III.A: the measured body rates and the measured actuator
state pass the same filter

    H(s) = ω_n² / (s² + 2ζ ω_n s + ω_n²)          (their eq. 13; ω_n = 50 rad/s, ζ = 0.55)

so that the filtered angular acceleration and the filtered actuator state are synchronised; the
filtered derivative is the filter's own second state (no numerical differentiation of a noisy
signal). The state x = (y, ẏ) follows ẋ = A x + B u with A = [[0, 1], [−ω_n², −2ζω_n]],
B = (0, ω_n²). It is discretised with a zero-order hold on u over the sample period T,
x(k+1) = Φ x(k) + Γ u(k), Φ = e^{AT}, Γ = ∫₀ᵀ e^{Aτ} dτ B (:func:`discretise`, scipy's expm of the
augmented matrix), so the filter is right at every loop rate (forward Euler goes unstable once
ω_n T approaches 2·ζ, e.g. at a 50 Hz position loop).

Rows are (vehicle, channel) pairs and independent: ``state`` (N, C, 2), ``u`` (N, C), ``coeffs``
(N, 6) = Φ₀₀, Φ₀₁, Φ₁₀, Φ₁₁, Γ₀, Γ₁ per vehicle.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import expm

N_COEFFS = 6


def discretise(cutoff_radps: float, damping: float, period_s: float) -> np.ndarray:
    """(6,) Φ₀₀, Φ₀₁, Φ₁₀, Φ₁₁, Γ₀, Γ₁ of H(s) with ω_n = ``cutoff_radps``, ζ = ``damping``, held over ``period_s``."""
    wn, zeta = float(cutoff_radps), float(damping)
    m = np.zeros((3, 3))
    m[0, 1] = 1.0
    m[1, 0], m[1, 1], m[1, 2] = -wn * wn, -2.0 * zeta * wn, wn * wn
    e = expm(m * float(period_s))
    return np.array([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]])


@njit(cache=True)
def filter_rows(state, u, coeffs) -> None:
    """Kernel over rows: one sample of every channel, x ← Φ x + Γ u, in place (``state[i, c]`` =
    (y, ẏ) of channel c of vehicle i: the filtered signal and its filtered derivative)."""
    for i in range(state.shape[0]):
        p00, p01, p10, p11, g0, g1 = coeffs[i, 0], coeffs[i, 1], coeffs[i, 2], coeffs[i, 3], coeffs[i, 4], coeffs[i, 5]
        for c in range(state.shape[1]):
            y, yd = state[i, c, 0], state[i, c, 1]
            state[i, c, 0] = p00 * y + p01 * yd + g0 * u[i, c]
            state[i, c, 1] = p10 * y + p11 * yd + g1 * u[i, c]
