"""The state-estimate conversions (rfpid_common.state_estimate): the kernels against the plain-Python oracle.

The oracle (``oracles.state_estimate_reference``) is the pre-kernel scalar code. The compiled row
functions do the oracle's operations in its order, so the comparison is bitwise (``==``) on any
finite input: ``+ - * /`` are IEEE-exact, and numba compiles ``math.atan2``, ``math.asin``,
``math.cos`` and ``math.sin`` to calls of the C library's functions, the ones CPython's ``math``
calls — so the scalar function, the kernel over rows and the oracle agree bit for bit, the
trigonometry included (checked below on thousands of inputs, not assumed). The same checks run on the
kernels as plain Python (``NUMBA_DISABLE_JIT=1``'s code, :func:`plain_python.load_without_jit`).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import state_estimate_reference as ref
from plain_python import load_without_jit

from rfpid_common import state_estimate as compiled
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate

plain = load_without_jit("rfpid_common.state_estimate")
BOTH = pytest.mark.parametrize("se", [compiled, plain], ids=["compiled", "plain"])

component = st.floats(-2.0, 2.0, allow_nan=False)
quaternion = st.tuples(component, component, component, component)   # not unit: reaches asin's clip
vector = st.tuples(*[st.floats(-1e3, 1e3, allow_nan=False)] * 3)
angle = st.floats(-20.0, 20.0, allow_nan=False)                       # beyond ±π: the wrap


def same(a, b) -> bool:
    """Bitwise equal floats (NaN equal to NaN)."""
    return np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True)


def rows(rng, n, scale=1.0):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[::3] *= scale          # every third row off the unit sphere (asin's clip when scale > 1)
    return q


# ------------------------------------------------------------------ one row against the oracle
@BOTH
@settings(max_examples=300, deadline=None)
@given(q=quaternion, v=vector)
def test_rotations_are_the_oracles_bit_for_bit(se, q, v):
    assert se.rotate_to_world(q, v) == ref.rotate_to_world(q, v)
    assert se.rotate_to_body(q, v) == ref.rotate_to_body(q, v)


@BOTH
@settings(max_examples=300, deadline=None)
@given(q=quaternion)
def test_quaternion_to_euler_is_the_oracles_bit_for_bit(se, q):
    assert same(se.quaternion_to_euler(*q), ref.quaternion_to_euler(*q))


@BOTH
@settings(max_examples=300, deadline=None)
@given(roll=angle, pitch=angle, yaw=angle)
def test_euler_to_quaternion_is_the_oracles_bit_for_bit(se, roll, pitch, yaw):
    assert se.euler_to_quaternion(roll, pitch, yaw) == ref.euler_to_quaternion(roll, pitch, yaw)


@BOTH
def test_asin_argument_is_clipped_to_plus_minus_one(se):
    """A quaternion off the unit sphere (s = 2(wy − zx) = 1.62, −1.62): pitch ±π/2 exactly, not NaN."""
    q = (0.9, 0.0, 0.9, 0.0)
    assert se.quaternion_to_euler(*q)[1] == math.pi / 2 == ref.quaternion_to_euler(*q)[1]
    q = (0.9, 0.0, -0.9, 0.0)
    assert se.quaternion_to_euler(*q)[1] == -math.pi / 2
    assert same(se.quaternion_to_euler_array(np.array([[0.9, 0.0, 0.9, 0.0], [0.9, 0.0, -0.9, 0.0]]))[:, 1],
                [math.pi / 2, -math.pi / 2])


@BOTH
def test_non_finite_inputs_propagate_as_in_the_oracle(se):
    for q in ((math.nan, 0.0, 0.0, 1.0), (1.0, math.inf, 0.0, 0.0), (0.0, 0.0, -math.inf, math.nan)):
        assert same(se.quaternion_to_euler(*q), ref.quaternion_to_euler(*q)), q
        assert same(se.rotate_to_world(q, (1.0, 2.0, 3.0)), ref.rotate_to_world(q, (1.0, 2.0, 3.0))), q
        with np.errstate(invalid="ignore"):      # the plain kernel computes on numpy scalars
            assert same(se.quaternion_to_euler_array(np.array([q])), [ref.quaternion_to_euler(*q)]), q


def test_ints_and_numpy_scalars_are_taken_as_floats():
    assert compiled.rotate_to_body((1, 0, 0, 0), (1, 2, 3)) == (1.0, 2.0, 3.0)
    assert compiled.quaternion_to_euler(np.float64(1.0), 0, 0, 0) == (0.0, 0.0, 0.0)
    assert compiled.rotate_to_body((1.0, 0.0, 0.0, 0.0), np.array([1.0, 2.0, 3.0])) == (1.0, 2.0, 3.0)
    assert all(type(c) is float for c in compiled.euler_to_quaternion(0, 0, 1))


# ------------------------------------------------------------------ kernels over rows
@BOTH
@pytest.mark.parametrize("n", [1, 2, 37])
def test_kernels_over_rows_are_the_oracle_row_by_row(se, n):
    rng = np.random.default_rng(n)
    q = rows(rng, n, scale=1.3)
    v = rng.normal(0.0, 5.0, (n, 3))
    euler = rng.uniform(-7.0, 7.0, (n, 3))
    world, body = se.rotate_to_world_array(q, v), se.rotate_to_body_array(q, v)
    angles = se.quaternion_to_euler_array(q)
    quats = se.euler_to_quaternion_array(euler[:, 0], euler[:, 1], euler[:, 2])    # strided columns
    assert world.shape == body.shape == angles.shape == (n, 3) and quats.shape == (n, 4)
    for i in range(n):
        qi, vi = tuple(q[i]), tuple(v[i])
        assert tuple(world[i]) == ref.rotate_to_world(qi, vi) == se.rotate_to_world(qi, vi)
        assert tuple(body[i]) == ref.rotate_to_body(qi, vi) == se.rotate_to_body(qi, vi)
        assert same(angles[i], ref.quaternion_to_euler(*qi)) and same(angles[i], se.quaternion_to_euler(*qi))
        assert tuple(quats[i]) == ref.euler_to_quaternion(*euler[i]) == se.euler_to_quaternion(*euler[i])


def test_kernels_take_transposed_views_and_leave_inputs_alone():
    """The plant hands component-major state (a transposed view); the result is the same."""
    rng = np.random.default_rng(5)
    q = rows(rng, 9)
    v_major = rng.normal(size=(3, 9))
    q_before, v_before = q.copy(), v_major.copy()
    assert same(compiled.rotate_to_body_array(q, v_major.T), compiled.rotate_to_body_array(q, v_major.T.copy()))
    assert same(q, q_before) and same(v_major, v_before)
    assert compiled.rotate_to_world_array(np.empty((0, 4)), np.empty((0, 3))).shape == (0, 3)


@settings(max_examples=200, deadline=None)
@given(roll=angle, pitch=st.floats(-1.5, 1.5), yaw=st.floats(-math.pi + 1e-6, math.pi - 1e-6))
def test_euler_round_trip_inside_the_principal_range(roll, pitch, yaw):
    """Inside (−π/2, π/2) pitch and (−π, π] yaw the Z-Y-X angles come back (roll wrapped)."""
    r, p, y = compiled.quaternion_to_euler(*compiled.euler_to_quaternion(roll, pitch, yaw))
    assert p == pytest.approx(pitch, abs=1e-9) and y == pytest.approx(yaw, abs=1e-9)
    assert math.remainder(r - roll, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


# ------------------------------------------------------------------ the samples
def test_batch_state_estimate_derives_what_each_state_estimate_derives():
    rng = np.random.default_rng(11)
    n = 12
    p = rng.normal(0.0, 3.0, (n, 3))
    p[:, 2] = np.abs(p[:, 2]) + 0.1
    p[::4, 2] = 0.0
    p[1::4, 2] = -1e-9
    est = BatchStateEstimate(p, rows(rng, n), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    for i in range(n):
        one = StateEstimate(0.0, tuple(p[i]), tuple(est.quaternion_wxyz[i]), tuple(est.velocity_body_mps[i]),
                            tuple(est.angular_velocity_radps[i]))
        assert tuple(est.velocity_world_mps[i]) == one.velocity_world_mps
        assert tuple(est.euler_rad[i]) == one.euler_rad
        assert bool(est.on_ground[i]) == one.on_ground == (p[i, 2] <= 0.0)
    assert est.on_ground.sum() == 6


def test_state_estimate_finite_and_ground():
    est = StateEstimate(0.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert est.is_finite and est.on_ground and est.velocity_world_mps == (1.0, 0.0, 0.0)
    assert est.euler_rad == (0.0, 0.0, 0.0)
    bad = StateEstimate(0.0, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert not bad.is_finite and not bad.on_ground
