"""The example plug-in's law against values worked out by hand, its rows against its one vehicle,
and its registration. Run with ``python -m pytest examples/rfpid_example_controller/tests``."""

from __future__ import annotations

import math
from importlib import metadata

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rfpid_example_controller.pd_ff import PLUGIN, PdFfLaw, PdFfRows

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate, euler_to_quaternion
from rfpid_control.controller_plugins import LawContext, check_plugin
from rfpid_control.position_loop import BatchReference, PositionLoopConfig

AIR = QuadrotorParams.from_params({})          # m = 1.4 kg, g = 9.81 m/s^2, f_max = 44.785 N, c_d in [0.07, 0.075]
M, G = 1.4, 9.81
DEFAULTS = {"pd_ff.kp_per_s2": [9.0, 9.0, 16.0], "pd_ff.kd_per_s": [6.0, 6.0, 8.0], "pd_ff.drag_compensation": True}


class Ref:
    def __init__(self, p=(0.0, 0.0, 1.0), v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), yaw=0.0):
        self.position_m, self.velocity_mps, self.acceleration_mps2, self.yaw_rad = (np.array(p), np.array(v),
                                                                                   np.array(a), yaw)


def law(values=None, **config) -> PdFfLaw:
    return PdFfLaw(LawContext("pd_ff", "position", {**DEFAULTS, **(values or {})},
                              PositionLoopConfig.from_params(config), AIR, 0.02))


def est(p=(0.0, 0.0, 1.0), yaw=0.0, v_body=(0.0, 0.0, 0.0)) -> StateEstimate:
    return StateEstimate(0.0, p, euler_to_quaternion(0.0, 0.0, yaw), v_body, (0.0, 0.0, 0.0))


def test_the_entry_point_names_the_plugin_and_it_keeps_interface_1():
    (ep,) = [e for e in metadata.entry_points(group="rfpid.controllers") if e.name == "pd_ff"]
    assert ep.value == "rfpid_example_controller.pd_ff:PLUGIN" and ep.load() is PLUGIN
    assert check_plugin("pd_ff", PLUGIN) is PLUGIN


def test_hover_on_the_reference_is_level_thrust_equal_to_the_weight():
    sp = law().update(est(), Ref())
    assert sp.thrust_n == pytest.approx(M * G, rel=1e-15)
    assert sp.quaternion_wxyz == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-15)


def test_one_metre_behind_in_x_pitches_forward_by_atan_of_kp_over_g():
    # a = (9 * 1, 0, 0); F = m (9, 0, g): pitch = atan2(9, 9.81) = 0.7420 rad, more than the 0.6 rad tilt bound,
    # so a_x is cut to g tan(0.6) = 6.7222 m/s^2 and the pitch is exactly the bound.
    pd = law()
    sp = pd.update(est(p=(-1.0, 0.0, 1.0)), Ref())
    assert pd.telemetry() == pytest.approx([G * math.tan(0.6), 0.0, 0.0], rel=1e-12)
    roll, pitch, yaw = sp.euler_rad
    assert (roll, yaw) == pytest.approx((0.0, 0.0), abs=1e-12) and pitch == pytest.approx(0.6, abs=1e-12)
    assert sp.thrust_n == pytest.approx(M * G / math.cos(0.6), rel=1e-12)
    # Inside the bound: 0.1 m behind, a_x = 0.9, pitch = atan(0.9 / 9.81).
    sp = law().update(est(p=(-0.1, 0.0, 1.0)), Ref())
    assert sp.euler_rad[1] == pytest.approx(math.atan2(0.9, G), abs=1e-12)
    assert sp.thrust_n == pytest.approx(M * math.hypot(0.9, G), rel=1e-12)


def test_drag_is_compensated_with_the_middle_of_the_airframes_range():
    # At 2 m/s along x on the reference (no error): a_x = c_d / m * |v| v = 0.0725 / 1.4 * 2 * 2.
    pd = law()
    pd.update(est(v_body=(2.0, 0.0, 0.0)), Ref(v=(2.0, 0.0, 0.0)))
    assert pd.telemetry()[0] == pytest.approx(0.0725 / 1.4 * 4.0, rel=1e-12)
    off = law({"pd_ff.drag_compensation": False})
    off.update(est(v_body=(2.0, 0.0, 0.0)), Ref(v=(2.0, 0.0, 0.0)))
    assert off.telemetry() == [0.0, 0.0, 0.0]


def test_heading_held_from_the_first_update_or_tracked_and_the_tilt_turns_with_it():
    pd = law()
    pd.update(est(yaw=0.5), Ref(yaw=1.0))
    sp = pd.update(est(yaw=0.2, p=(0.0, -0.1, 1.0)), Ref(yaw=1.0))   # 0.1 m to the right of the reference in y
    assert sp.euler_rad[2] == pytest.approx(0.5, abs=1e-12)          # hold: the first heading
    # Body y points at yaw 0.5 + pi/2 in map; the force (0, 0.9 m, m g) leans toward +y map: roll < 0 by
    # -atan2(0.9 cos 0.5, ...) and pitch from the part along the heading.
    fx, fy = 0.9 * math.sin(0.5), 0.9 * math.cos(0.5)
    assert sp.euler_rad[1] == pytest.approx(math.atan2(fx, G), abs=1e-12)
    assert sp.euler_rad[0] == pytest.approx(math.atan2(-fy, math.hypot(fx, G)), abs=1e-12)
    assert law(yaw_mode="track").update(est(yaw=0.5), Ref(yaw=1.0)).euler_rad[2] == pytest.approx(1.0, abs=1e-12)


def test_thrust_is_clipped_into_the_loops_fractions():
    sp = law().update(est(p=(0.0, 0.0, 10.0)), Ref())        # far above: a_z = -8 (clip), f = m (g - 8) = 2.534 N
    assert sp.thrust_n == pytest.approx(max(M * (G - 8.0), 0.05 * AIR.max_thrust_n), rel=1e-12)
    sp = law().update(est(p=(0.0, 0.0, -10.0)), Ref())       # far below: f = m (g + 8) = 24.93 N < 0.9 f_max
    assert sp.thrust_n == pytest.approx(M * (G + 8.0), rel=1e-12)


finite = st.floats(-50.0, 50.0, allow_nan=False)
vec = st.tuples(finite, finite, finite)


@settings(max_examples=60, deadline=None)
@given(states=st.lists(st.tuples(vec, vec, st.floats(-3.0, 3.0), vec, vec, vec, st.floats(-3.0, 3.0)),
                       min_size=1, max_size=6))
def test_the_rows_equal_one_vehicle_at_a_time_bit_for_bit(states):
    contexts = [LawContext("pd_ff", "position", DEFAULTS, PositionLoopConfig.from_params({}), AIR, 0.02)] * len(states)
    rows = PdFfRows(contexts)
    q = np.array([euler_to_quaternion(0.0, 0.0, s[2]) for s in states])
    batch_est = BatchStateEstimate(np.array([s[0] for s in states]), q, np.array([s[1] for s in states]),
                                   np.zeros((len(states), 3)))
    ref = BatchReference(np.array([s[3] for s in states]), np.array([s[4] for s in states]),
                         np.array([s[5] for s in states]), np.array([s[6] for s in states]))
    out = rows.update(batch_est, ref)
    for i, s in enumerate(states):
        one = PdFfLaw(contexts[i]).update(StateEstimate(0.0, s[0], tuple(q[i]), s[1], (0.0, 0.0, 0.0)),
                                          Ref(s[3], s[4], s[5], s[6]))
        assert one.quaternion_wxyz == tuple(out.quaternion_wxyz[i]) and one.thrust_n == out.thrust_n[i]
        assert all(math.isfinite(c) for c in one.quaternion_wxyz)
