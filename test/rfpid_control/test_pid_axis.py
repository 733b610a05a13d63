"""PidAxis, the building block of every loop of the cascade (eq. 10, 12, 14, 16).

Every expected value below is worked out by hand from u = kp·e + ki·∫e dt + kd·ė
(e = desired − actual), clipped to ±output_limit, with clamping anti-windup and the
integral term bounded by integral_limit (rfpid_control/pid_axis.py docstring). The second half checks
the kernel (through PidAxis and BatchPid) against the reference channel of test/support/oracles.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.pid_axis_reference import ReferencePidAxis
from plain_python import load_without_jit

from rfpid_control.pid_axis import BatchPid, PidAxis, pid_channel_update


def test_p_i_d_terms_on_a_hand_computed_sequence():
    pid = PidAxis(kp=2.0, ki=0.5, kd=0.1)
    dt = 0.1
    # (e, ė) -> ∫e after the step, u = 2e + 0.5·∫e + 0.1·ė
    steps = [
        ((1.0, 0.0), 0.10, 2.0 + 0.05 + 0.0),       # 2.05
        ((0.5, -5.0), 0.15, 1.0 + 0.075 - 0.5),     # 0.575
        ((-0.2, -7.0), 0.13, -0.4 + 0.065 - 0.7),   # -1.035
        ((0.0, 2.0), 0.13, 0.0 + 0.065 + 0.2),      # 0.265
    ]
    for (e, e_rate), integral, u in steps:
        assert pid.update(e, e_rate, dt) == pytest.approx(u, rel=1e-12, abs=1e-15)
        assert pid.integral == pytest.approx(integral, rel=1e-12)


@pytest.mark.parametrize("gains, e, e_rate, expected", [
    ((3.0, 0.0, 0.0), 0.7, 100.0, 2.1),      # P only: ė ignored
    ((0.0, 0.0, 0.4), 0.7, -2.5, -1.0),      # D only: kd·ė, e ignored
    ((0.0, 2.0, 0.0), 0.7, 100.0, 2.0 * 0.7 * 0.01),  # I only after one step: ki·e·dt
])
def test_each_term_alone(gains, e, e_rate, expected):
    assert PidAxis(*gains).update(e, e_rate, 0.01) == pytest.approx(expected, rel=1e-12)


def test_derivative_uses_the_given_rate_never_a_difference_of_errors():
    """Derivative on measurement is the caller's job (it passes ė = −d(measurement)/dt):
    a step of e with ė = 0 must give no derivative kick, however large kd is."""
    pid = PidAxis(kp=1.0, ki=0.0, kd=50.0)
    assert pid.update(0.0, 0.0, 0.02) == 0.0
    assert pid.update(1.0, 0.0, 0.02) == 1.0            # setpoint step: P only, no kd·Δe/dt
    # A measurement change of Δm over dt, passed as ė = −Δm/dt, gives −kd·Δm/dt.
    assert pid.update(1.0, -0.01 / 0.02, 0.02) == pytest.approx(1.0 - 50.0 * 0.01 / 0.02, rel=1e-12)


def test_gains_passed_to_update_override_for_that_call_only():
    pid = PidAxis(kp=1.0, ki=0.0, kd=0.0)
    assert pid.update(2.0, 1.0, 0.1, kp=3.0, kd=0.5) == pytest.approx(6.5)
    assert pid.update(2.0, 1.0, 0.1) == pytest.approx(2.0)


def test_integral_is_stored_as_integral_of_error_so_a_new_ki_rescales_it():
    pid = PidAxis(kp=0.0, ki=1.0, kd=0.0)
    for _ in range(4):
        pid.update(0.5, 0.0, 0.1)                         # ∫e = 4 · 0.05 = 0.2
    assert pid.integral == pytest.approx(0.2)
    assert pid.update(0.0, 0.0, 0.1, ki=3.0) == pytest.approx(0.6)   # 3 · 0.2


def test_integrate_false_freezes_the_integral():
    pid = PidAxis(kp=0.0, ki=1.0, kd=0.0)
    pid.update(1.0, 0.0, 0.5)
    assert pid.update(1.0, 0.0, 0.5, integrate=False) == pytest.approx(0.5)
    assert pid.integral == pytest.approx(0.5)
    pid.reset()
    assert pid.integral == 0.0


# ----------------------------------------------------------------- anti-windup
def test_integrator_stops_growing_while_saturated_in_the_direction_of_the_error():
    pid = PidAxis(kp=1.0, ki=1.0, kd=0.0, output_limit=2.0)
    # Step 1: ∫e = 1, u = 1 + 1 = 2, not beyond the limit: integrates.
    assert pid.update(1.0, 0.0, 1.0) == pytest.approx(2.0)
    assert pid.integral == pytest.approx(1.0)
    # Steps 2..10: the candidate ∫e = 2 would give u = 3 > 2 with e > 0: frozen at 1.
    for _ in range(9):
        assert pid.update(1.0, 0.0, 1.0) == 2.0
        assert pid.integral == pytest.approx(1.0)
    # Error reverses: ∫e = 1 − 1 = 0, u = −1, inside the limit. Without anti-windup
    # ∫e would be 10 and the output still +2 (clipped 8).
    assert pid.update(-1.0, 0.0, 1.0) == pytest.approx(-1.0)
    assert pid.integral == pytest.approx(0.0)


def test_saturated_negative_side_freezes_too():
    pid = PidAxis(kp=1.0, ki=1.0, kd=0.0, output_limit=2.0)
    for _ in range(5):
        assert pid.update(-3.0, 0.0, 1.0) == -2.0         # u = −3 − 3 < −2, e < 0
    assert pid.integral == 0.0


def test_integrator_unwinds_while_saturated_when_the_error_opposes_the_output():
    """Saturated high (u > limit) but e < 0: integrating moves u back towards the
    limit, so it must integrate (the clamping condition is 'saturated AND u·e > 0')."""
    pid = PidAxis(kp=1.0, ki=1.0, kd=0.0, output_limit=2.0)
    pid.integral = 5.0          # left over from a long saturated phase (e.g. after a gain change)
    # candidate ∫e = 5 − 0.5 = 4.5, u = −0.5 + 4.5 = 4 > 2, but u·e < 0: integrates.
    assert pid.update(-0.5, 0.0, 1.0) == 2.0
    assert pid.integral == pytest.approx(4.5)
    assert pid.update(-0.5, 0.0, 1.0) == 2.0
    assert pid.integral == pytest.approx(4.0)


def test_integral_term_bounded_by_integral_limit():
    pid = PidAxis(kp=0.5, ki=2.0, kd=0.0, integral_limit=1.0)
    for _ in range(10):
        u = pid.update(1.0, 0.0, 1.0)
    # ki·∫e ≤ 1, so ∫e ≤ 0.5; u = 0.5·1 + 1.
    assert pid.integral == pytest.approx(0.5)
    assert u == pytest.approx(1.5)
    for _ in range(10):
        u = pid.update(-1.0, 0.0, 1.0)
    assert pid.integral == pytest.approx(-0.5)
    assert u == pytest.approx(-1.5)


def test_output_clamped_symmetrically():
    pid = PidAxis(kp=10.0, ki=0.0, kd=0.0, output_limit=3.0)
    assert pid.update(1.0, 0.0, 0.1) == 3.0
    assert pid.update(-1.0, 0.0, 0.1) == -3.0
    assert pid.update(0.2, 0.0, 0.1) == pytest.approx(2.0)


@given(st.floats(0, 50), st.floats(0, 50), st.floats(0, 5), st.floats(0.01, 20),
       st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1, max_size=20))
def test_output_never_leaves_the_limit_and_integral_term_never_leaves_its_bound(kp, ki, kd, limit, seq):
    pid = PidAxis(kp, ki, kd, output_limit=limit, integral_limit=2.0)
    for e, e_rate in seq:
        u = pid.update(e, e_rate, 0.02)
        assert math.isfinite(u) and -limit <= u <= limit
        assert abs(ki * pid.integral) <= 2.0 * (1 + 1e-12)


# ------------------------------------------------- anti-windup edge cases (mutation tests)
def test_saturated_with_a_small_error_freezes_the_integral_whatever_the_size_of_u_times_e():
    """The clamping condition is u·e > 0, not u·e above some threshold: with
    kp = ki = 1, limit 0.5, e = 0.5, dt = 0.1 the candidate ∫e = 0.05 gives
    u = 0.5 + 0.05 = 0.55 > 0.5 and u·e = 0.275 (> 0, < 1): saturated, frozen."""
    pid = PidAxis(kp=1.0, ki=1.0, kd=0.0, output_limit=0.5)
    assert pid.update(0.5, 0.0, 0.1) == 0.5
    assert pid.integral == 0.0


def test_a_larger_scheduled_ki_rebounds_the_stored_integral_even_at_zero_error():
    """ki·∫e ≤ integral_limit holds for the ki in use. Built up under ki = 0.5 (limit 2,
    integral_limit 3): ∫e grows by 1 per step (e = 1, dt = 1) while u = 0.5·∫e ≤ 2, so it
    stops at 4 (the candidate 5 would give u = 2.5 > 2 with e > 0). Then one call with
    e = 0 and ki = 1: the candidate is 4, u = 4 > 2 but u·e = 0, not winding, so ∫e is
    bounded to integral_limit / ki = 3."""
    pid = PidAxis(kp=0.0, ki=0.5, kd=0.0, output_limit=2.0, integral_limit=3.0)
    for _ in range(6):
        pid.update(1.0, 0.0, 1.0)
    assert pid.integral == pytest.approx(4.0)
    assert pid.update(0.0, 0.0, 1.0, ki=1.0) == 2.0
    assert pid.integral == pytest.approx(3.0)


def test_the_integral_term_stays_bounded_when_a_scheduled_ki_rises_while_frozen():
    """ki 0.5 → 1 with integral_limit 3 and ∫e = 6 (the bound at ki = 0.5): frozen (on the ground)
    the stored ∫e must still be re-bounded to 3 / 1 = 3, so the I term is 3, not 6."""
    pid = PidAxis(0.0, 0.5, 0.0, output_limit=10.0, integral_limit=3.0)
    pid.integral = 6.0
    assert pid.update(0.0, 0.0, 0.02, integrate=False, ki=1.0) == pytest.approx(3.0)
    assert pid.integral == pytest.approx(3.0)


# ------------------------------------------ the kernel against the reference (test/support/oracles)
# PidAxis and BatchPid are users of the kernel pid_channel_update; ReferencePidAxis is the channel's
# arithmetic written as plain Python, in the same operation order, so every value is equal (==).

_LIMITS = st.sampled_from([math.inf, 0.0, 0.3, 1.0, 4.0]) | st.floats(0.0, 10.0)
_GAIN = st.sampled_from([0.0, 0.5, 2.0]) | st.floats(0.0, 20.0)
_STEP = st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.booleans(),
                  st.none() | st.tuples(_GAIN, st.sampled_from([0.0, -1.0]) | _GAIN, _GAIN))


@settings(max_examples=300, deadline=None)
@given(_GAIN, st.sampled_from([0.0, -0.5]) | _GAIN, _GAIN, _LIMITS, _LIMITS, st.floats(1e-3, 2.0),
       st.floats(-20.0, 20.0), st.lists(_STEP, min_size=1, max_size=30))
def test_pid_axis_equals_the_reference_channel(kp, ki, kd, limit, ilimit, dt, integral0, steps):
    """Saturation both ways, unwinding, frozen integration, a scheduled ki that rises, falls or is <= 0,
    a zero integral limit and a stored integral beyond the bound: the same numbers, bit for bit."""
    pid, ref = PidAxis(kp, ki, kd, limit, ilimit), ReferencePidAxis(kp, ki, kd, limit, ilimit)
    pid.integral = ref.integral = integral0
    for e, e_rate, integrate, gains in steps:
        gains = gains or ()
        assert pid.update(e, e_rate, dt, integrate, *gains) == ref.update(e, e_rate, dt, integrate, *gains)
        assert pid.integral == ref.integral


def test_pid_axis_reaches_every_branch_of_the_reference():
    """Hand-picked calls that take each branch: integrating, winding up (frozen), unwinding while
    saturated, frozen by integrate=False, ki = 0 (no integral), bounded from above and below, clipped
    at +limit and -limit; compared bit for bit with the reference."""
    cases = [  # (kp, ki, kd, limit, ilimit, integral0, e, e_rate, integrate)
        (1.0, 1.0, 0.0, 2.0, math.inf, 0.0, 0.5, 0.0, True),     # integrates
        (1.0, 1.0, 0.0, 2.0, math.inf, 1.0, 1.5, 0.0, True),     # winding up: frozen, clipped at +2
        (1.0, 1.0, 0.0, 2.0, math.inf, -1.0, -1.5, 0.0, True),   # winding up negative: clipped at -2
        (1.0, 1.0, 0.0, 2.0, math.inf, 5.0, -0.5, 0.0, True),    # saturated but unwinding: integrates
        (1.0, 1.0, 0.0, 2.0, math.inf, 0.7, 1.0, 0.0, False),    # frozen
        (1.0, 0.0, 0.3, 2.0, 1.0, 9.0, 1.0, 1.0, True),          # ki = 0: the integral is left alone
        (0.0, 2.0, 0.0, 10.0, 1.0, 3.0, 0.1, 0.0, True),         # bounded from above: 1 / 2
        (0.0, 2.0, 0.0, 10.0, 1.0, -3.0, -0.1, 0.0, False),      # bounded from below while frozen
        (0.0, 2.0, 0.0, 10.0, 0.0, 0.4, 0.0, 0.0, True),         # zero integral limit
    ]
    for kp, ki, kd, lim, ilim, integral0, e, e_rate, integrate in cases:
        pid, ref = PidAxis(kp, ki, kd, lim, ilim), ReferencePidAxis(kp, ki, kd, lim, ilim)
        pid.integral = ref.integral = integral0
        want = ref.update(e, e_rate, 0.1, integrate)
        assert pid.update(e, e_rate, 0.1, integrate) == want and pid.integral == ref.integral, (kp, ki, e)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 7), st.integers(0, 2**32 - 1), st.integers(1, 25))
def test_batch_pid_rows_equal_the_reference_channels(n, seed, steps):
    """BatchPid on (n, 3) channels (the kernel over rows) against one reference channel each, with
    per-row integrate flags (n, 1), scheduled gains every other step, and take() of a row subset."""
    rng = np.random.default_rng(seed)
    shape = (n, 3)
    kp, ki, kd = rng.uniform(0, 5, shape), rng.choice([0.0, 0.5, 3.0, -1.0], shape), rng.uniform(0, 0.5, shape)
    lim, ilim = rng.choice([0.5, 2.0, np.inf], shape), rng.choice([0.0, 0.3, 2.0, np.inf], shape)
    batch = BatchPid(kp, ki, kd, lim, ilim)
    refs = [[ReferencePidAxis(kp[i, j], ki[i, j], kd[i, j], lim[i, j], ilim[i, j]) for j in range(3)]
            for i in range(n)]
    for step in range(steps):
        if step == steps // 2 and n > 1:
            keep = rng.permutation(n)[: n - 1]
            batch.take(keep)
            refs = [refs[i] for i in keep]
        m = len(refs)
        e, rate = rng.normal(0, 2, (m, 3)), rng.normal(0, 2, (m, 3))
        integrate = rng.random((m, 1)) > 0.3
        gains = (rng.uniform(0, 5, (m, 3)), rng.choice([0.0, 2.0, 6.0], (m, 3)), rng.uniform(0, 1, (m, 3))) \
            if step % 2 else ()
        out = batch.update(e, rate, 0.05, integrate, *gains)
        assert out.shape == (m, 3) and batch.integral.shape == (m, 3)
        for i in range(m):
            for j in range(3):
                g = tuple(float(x[i, j]) for x in gains)
                want = refs[i][j].update(float(e[i, j]), float(rate[i, j]), 0.05, bool(integrate[i, 0]), *g)
                assert out[i, j] == want and batch.integral[i, j] == refs[i][j].integral


def test_batch_pid_keeps_its_arrays_and_reads_a_replaced_integral():
    """update() replaces ``integral`` by a new array (an array read before the call keeps its values);
    an integral set from outside is used; one channel row of the kernel is pid_channel_update."""

    batch = BatchPid(np.ones(2), np.ones(2), np.zeros(2), np.full(2, 2.0), np.full(2, np.inf))
    before = batch.integral
    batch.update(np.array([0.5, -0.5]), np.zeros(2), 1.0, True)
    assert before.tolist() == [0.0, 0.0] and batch.integral.tolist() == [0.5, -0.5]
    batch.integral = np.array([5.0, 0.0])
    out = batch.update(np.array([-0.5, 0.0]), np.zeros(2), 1.0, np.array([True, False]))
    assert out.tolist() == [2.0, 0.0] and batch.integral.tolist() == [4.5, 0.0]
    assert pid_channel_update(-0.5, 0.0, 1.0, True, 1.0, 1.0, 0.0, 2.0, np.inf, 5.0) == (2.0, 4.5)


def test_the_kernels_as_plain_python_give_the_same_numbers():
    """NUMBA_DISABLE_JIT=1's code (what mutmut and coverage run): the module's kernels as plain Python,
    through PidAxis and BatchPid, equal the compiled ones and the reference on the same random calls."""
    plain = load_without_jit("rfpid_control.pid_axis")
    rng = np.random.default_rng(23)
    shape = (6, 3)
    params = (rng.uniform(0, 5, shape), rng.choice([0.0, 0.5, 3.0], shape), rng.uniform(0, 0.5, shape),
              rng.choice([0.5, 2.0, np.inf], shape), rng.choice([0.0, 0.3, np.inf], shape))
    compiled_rows, plain_rows = BatchPid(*params), plain.BatchPid(*params)
    p = [float(x[0, 0]) for x in params]
    compiled_one, plain_one, ref = PidAxis(*p), plain.PidAxis(*p), ReferencePidAxis(*p)
    for step in range(40):
        e, rate = rng.normal(0, 2, shape), rng.normal(0, 2, shape)
        integrate = rng.random((6, 1)) > 0.3
        out = compiled_rows.update(e, rate, 0.05, integrate)
        assert np.array_equal(out, plain_rows.update(e, rate, 0.05, integrate))
        assert np.array_equal(compiled_rows.integral, plain_rows.integral)
        args = (float(e[0, 0]), float(rate[0, 0]), 0.05, bool(integrate[0, 0]))
        want = ref.update(*args)
        assert compiled_one.update(*args) == want == plain_one.update(*args)
        assert compiled_one.integral == ref.integral == plain_one.integral
