"""The SE(3) position law's kernels (rfpid_control.se3_position_law) against the pre-kernel scalar law
(oracles.se3_reference), bit for bit, through Se3PositionLaw (one row) and BatchSe3PositionLaw (N rows),
on random states that reach the vertical and horizontal acceleration bounds, the tilt bound, the thrust
clip, both yaw modes and Shepperd's four branches. The law's behaviour is tested by hand in
test_se3_control.py."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.se3_reference import ReferenceSe3PositionLaw
from oracles.se3_reference import matrix_to_quaternion as reference_matrix_to_quaternion
from oracles.se3_reference import quaternion_to_matrix as reference_quaternion_to_matrix

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate
from rfpid_control.position_loop import BatchReference, PositionLoopConfig
from rfpid_control.se3_position_law import (
    BatchSe3PositionLaw,
    Se3PositionGains,
    Se3PositionLaw,
    matrix_to_quaternion,
    matrix_to_quaternion_array,
)

AF = QuadrotorParams.from_params({})
DT = 0.02


@dataclass
class _Ref:
    position_m: tuple
    velocity_mps: tuple
    acceleration_mps2: tuple
    yaw_rad: float


def _config(rng, i):
    return PositionLoopConfig.from_params({
        "law": "se3", "max_accel_xy_mps2": float(rng.choice([1.0, 8.0, 50.0])),
        "max_accel_z_mps2": float(rng.choice([1.0, 8.0, 50.0])), "max_tilt_rad": float(rng.choice([0.1, 0.6, 1.4])),
        "thrust_min_fraction": float(rng.choice([0.0, 0.05, 0.2])),
        "thrust_max_fraction": float(rng.choice([0.6, 0.9, 1.0])), "yaw_mode": ("hold", "track")[i % 2]})


def _gains(rng):
    return Se3PositionGains(tuple(rng.uniform(0.0, 100.0, 3).tolist()), tuple(rng.uniform(0.0, 30.0, 3).tolist()))


_WARM = Se3PositionLaw(_config(np.random.default_rng(0), 0), _gains(np.random.default_rng(0)), AF, DT).update(
    StateEstimate(0.0, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    _Ref((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.01, 1.0, 10.0]))
def test_kernels_equal_the_oracle_bit_for_bit_per_row_and_for_one_vehicle(seed, scale):
    rng = np.random.default_rng(seed)
    n, steps = 8, 5
    configs = [_config(rng, i) for i in range(n)]
    gains = [_gains(rng) for _ in range(n)]
    batch = BatchSe3PositionLaw(configs, gains, [AF] * n, DT)
    scalar = [Se3PositionLaw(c, g, AF, DT) for c, g in zip(configs, gains)]
    oracle = [ReferenceSe3PositionLaw(c, g, AF) for c, g in zip(configs, gains)]
    for _ in range(steps):
        p = rng.uniform(-3.0, 3.0, (n, 3)) * scale
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        est = BatchStateEstimate(p, q, rng.normal(0.0, 2.0, (n, 3)) * scale, rng.normal(0.0, 1.0, (n, 3)))
        ref = BatchReference(rng.uniform(-4.0, 4.0, (n, 3)) * scale, rng.normal(0.0, 2.0, (n, 3)) * scale,
                             rng.normal(0.0, 4.0, (n, 3)) * scale, rng.uniform(-4.0, 4.0, n))
        sp = batch.update(est, ref)
        acc = batch.commanded_acceleration(est, ref)
        for i in range(n):
            row = StateEstimate(0.0, tuple(p[i].tolist()), tuple(q[i].tolist()),
                                tuple(est.velocity_body_mps[i].tolist()), (0.0, 0.0, 0.0))
            r = _Ref(tuple(ref.position_m[i].tolist()), tuple(ref.velocity_mps[i].tolist()),
                     tuple(ref.acceleration_mps2[i].tolist()), float(ref.yaw_rad[i]))
            want_a = oracle[i].commanded_acceleration(row, r)
            want_q, want_f = oracle[i].update(row, r)
            assert tuple(acc[i].tolist()) == want_a == scalar[i].commanded_acceleration(row, r)
            got = scalar[i].update(row, r)
            assert got.quaternion_wxyz == want_q and got.thrust_n == want_f
            assert tuple(sp.quaternion_wxyz[i].tolist()) == want_q and sp.thrust_n[i] == want_f


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4), st.sampled_from([None, 0, 1, 2, 3]))
def test_shepperds_method_equals_the_oracle_in_every_branch(q, small):
    q = np.array(q, dtype=float)
    if small is not None:
        q[small] = 0.0          # tr <= 0 and the x, y, z branches when w is zero
    if not np.linalg.norm(q) > 1e-3:
        q = np.array([0.3, -0.5, 0.2, 0.7])
    r = reference_quaternion_to_matrix(q / np.linalg.norm(q))
    want = reference_matrix_to_quaternion(r)
    assert matrix_to_quaternion(r) == want
    assert tuple(matrix_to_quaternion_array(np.array([r, r]))[1].tolist()) == want


def test_all_four_branches_are_reached():
    half = math.sqrt(0.5)
    for q in ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, half, half)):
        r = reference_quaternion_to_matrix(q)
        assert matrix_to_quaternion(r) == reference_matrix_to_quaternion(r)
