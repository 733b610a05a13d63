"""SimTiming: how the three rates nest, and the schedule a closed-loop run follows with them.

docs/architecture.md "Timing": physics 1 kHz (one RK4 step) ≥ attitude loop 250 Hz (the
lockstep tick, 4 RK4 steps) ≥ position loop 50 Hz (every 5th tick).
"""

import math

import numpy as np
import pytest

from rfpid_common.parameter_spec import ConfigError
from rfpid_common.sim_timing import SimTiming
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop


def test_default_dividers():
    t = SimTiming.from_params({})
    assert t.ticks_per_position_update == 5          # 250 Hz / 50 Hz
    assert t.physics_steps_per_tick == 4             # 1000 Hz / 250 Hz
    assert t.tick_s == pytest.approx(0.004, rel=1e-15)


def test_shipped_timing_yaml_gives_the_same_dividers(config_dir):
    t = load_run_setup(config_dir, "figure8", "pid", 0, 0.1).timing
    assert (t.physics_rate_hz, t.attitude_rate_hz, t.position_rate_hz) == (1000.0, 250.0, 50.0)
    assert (t.physics_steps_per_tick, t.ticks_per_position_update) == (4, 5)


@pytest.mark.parametrize("rates, steps, ticks", [
    ((1000.0, 500.0, 100.0), 2, 5),
    ((2000.0, 250.0, 25.0), 8, 10),
    ((600.0, 200.0, 200.0), 3, 1),     # equal rates: a divider of 1
    ((1000.0, 1000.0, 12.5), 1, 80),   # fractional slow rate that still divides
])
def test_other_nesting_rates(rates, steps, ticks):
    t = SimTiming.from_params(dict(zip(("physics_rate_hz", "attitude_rate_hz", "position_rate_hz"), rates)))
    assert (t.physics_steps_per_tick, t.ticks_per_position_update) == (steps, ticks)


@pytest.mark.parametrize("rates, key", [
    ((1000.0, 300.0, 50.0), "attitude_rate_hz"),    # 1000/300 = 3.33
    ((1000.0, 250.0, 60.0), "position_rate_hz"),    # 250/60 = 4.17
    ((1000.0, 250.0, 500.0), "position_rate_hz"),   # slower loop faster than the tick
    ((100.0, 250.0, 50.0), "attitude_rate_hz"),     # tick faster than physics
    ((1000.0, 250.0, 49.9), "position_rate_hz"),    # close to 5, but not a whole number
])
def test_non_dividing_rates_are_refused_naming_the_key(rates, key):
    values = dict(zip(("physics_rate_hz", "attitude_rate_hz", "position_rate_hz"), rates))
    with pytest.raises(ConfigError) as err:
        SimTiming.from_params(values)
    assert err.value.key == key
    assert "must divide" in str(err.value) and "whole number" in str(err.value)
    assert "\n" not in str(err.value)


def test_closed_loop_runs_the_position_loop_on_every_fifth_tick_and_4_rk4_steps_per_tick(config_dir):
    """The schedule of `ClosedLoop.run` (headless_run): the real run with the real divider
    from SimTiming. The position loop's update is wrapped to record the tick it ran on
    (from the odometry time stamp it received); the plant's step counter gives the RK4
    steps of each tick."""
    setup = load_run_setup(config_dir, "figure8", "pid", seed=0, duration_s=0.4)   # 100 ticks
    loop = ClosedLoop(setup)
    tick_s = 0.004
    position_ticks = []
    inner = loop.position_loop.update

    def recording_update(est, ref):
        position_ticks.append(est.t_s / tick_s)
        return inner(est, ref)

    loop.position_loop.update = recording_update
    steps_after_tick = []
    result = loop.run(on_tick=lambda k, n: steps_after_tick.append((k, loop.plant.step_count)))
    assert result.status == "ok"

    n_ticks = 100
    assert len(result.samples.t_s) == n_ticks + 1
    ticks = [round(t) for t in position_ticks]
    assert np.allclose(position_ticks, ticks, atol=1e-9)
    assert ticks == list(range(0, n_ticks + 1, 5))          # 0, 5, …, 100: 21 updates
    assert steps_after_tick == [(k, 4 * k) for k in range(1, n_ticks + 1)]

    # The setpoint the attitude loop used is the one of the last position tick: it
    # changes only on multiples of 5, and is held for the four ticks in between.
    thrust = result.samples.thrust_setpoint_n
    changes = [k for k in range(1, n_ticks + 1) if thrust[k] != thrust[k - 1]]
    assert changes and all(k % 5 == 0 for k in changes)
    for k in range(n_ticks + 1):
        m = k - k % 5
        assert thrust[k] == thrust[m]
        assert np.array_equal(result.samples.euler_setpoint_rad[k], result.samples.euler_setpoint_rad[m])
    assert math.isfinite(float(thrust[-1]))


# ------------------------------------------------------------ the whole-number tolerance: 1e-9 of the fast rate

def rates(physics, attitude, position):
    return {"physics_rate_hz": physics, "attitude_rate_hz": attitude, "position_rate_hz": position}


def test_a_rate_written_to_ten_digits_still_divides():
    """1000 Hz / (1000/3 Hz) written as 333.3333333: 3 × 333.3333333 = 999.9999999, 1e-7 Hz off,
    a relative 1e-10, inside the 1e-9 tolerance; 333.33333 (1e-5 Hz off, 1e-8) is not."""
    t = SimTiming.from_params(rates(1000.0, 333.3333333, 333.3333333 / 2))
    assert (t.physics_steps_per_tick, t.ticks_per_position_update) == (3, 2)
    with pytest.raises(ConfigError) as err:
        SimTiming.from_params(rates(1000.0, 333.33333, 333.33333))
    assert err.value.key == "attitude_rate_hz"
    # The same on the slow side, at 250 Hz: 250 / 50.000000001 is 5 − 1e-10 (relative 2e-11).
    assert SimTiming.from_params(rates(1000.0, 250.0, 50.000000001)).ticks_per_position_update == 5


def test_the_tolerance_bound_itself_is_accepted():
    """Rates chosen so the mismatch is exactly 1e-9 of the fast rate in doubles: the fast rate
    91552.734375 Hz times 1e-9 rounds to 3·2⁻¹⁵ exactly, and the fast rate plus 3·2⁻¹⁵ is a double
    (a multiple of its spacing 2⁻³⁶). That equal-rate pair divides (once)."""
    fast = 91552.734375
    d = 3 * 2.0 ** -15
    assert 1e-9 * fast == d and (fast + d) - fast == d
    t = SimTiming.from_params(rates(fast, fast + d, fast + d))
    assert (t.physics_steps_per_tick, t.ticks_per_position_update) == (1, 1)
    with pytest.raises(ConfigError):                      # one spacing further is refused
        SimTiming.from_params(rates(fast, fast + d + 2.0 ** -36, 50.0))
