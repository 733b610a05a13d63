"""The batch engine flies the scalar engine's flights (issue #14): every flight of a grid of routes ×
controllers × seeds × scenarios, flown together in one batch, has the metrics and status of the
same flight flown alone by ``rfpid run``'s engine (ClosedLoop), bit for bit (both engines call the same
kernels, one with N rows, the other with one) — failing flights included, which must leave the batch
without disturbing the others."""

from __future__ import annotations

import numpy as np
import pytest

from rfpid_experiments.batch_engine import controller_kind, fly_batch, load_setups, per_flight_laws, plant_kind
from rfpid_experiments.flight_metrics import METRIC_KEYS
from rfpid_experiments.flights import FlightSpec, fly_spec

DURATION_S = 3.0
CONTROLLERS = ("pid", "fpid", "rfpid", "se3", "pid_ff", "rfpid_const_jacobian", "rfpid_no_adaptation", "pid_ff_l1",
               "se3_l1", "indi", "rfpid_emod")
SCENARIOS = ("nominal", "windy", "gusty", "heavy", "motor_fault", "noisy")
CASES = ("figure8", "saddle", "urban")


def _numbers(value, path=""):
    """(path, number) of every number in a metric value (a number, None, or lists / dicts of them)."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{path}[{i}]")
    else:
        yield path, value


def assert_same_flight(batch: dict, scalar: dict) -> None:
    assert batch["status"] == scalar["status"], (batch["status"], scalar["status"])
    assert batch["sim_duration_s"] == scalar["sim_duration_s"]
    for key in METRIC_KEYS:
        got, want = dict(_numbers(batch[key])), dict(_numbers(scalar[key]))
        assert got.keys() == want.keys(), key
        for path, w in want.items():
            g = got[path]
            if w is None or g is None:
                assert g is w, (key, path, g, w)
            else:   # exactly: the same bits (NaN is not expected in metrics of a judged flight)
                assert g == w, (key + path, g, w, scalar["case"], scalar["controller"], scalar["scenario"])


def _grid() -> list[FlightSpec]:
    """Every scenario with every controller (two seeds in nominal and windy), each pair on one
    route, the route turning with the pair's place in the grid, so that every scenario flies every
    route and every controller flies every route, in two scenarios or more (a covering of the three
    pairs of factors; the full cross product only flew each pair more often)."""
    specs = []
    for i, scenario in enumerate(SCENARIOS):
        for j, controller in enumerate(CONTROLLERS):
            seeds = (0, 7) if scenario in ("nominal", "windy") else (3,)
            specs += [FlightSpec(CASES[(i + j + n) % len(CASES)], controller, seed, duration_s=DURATION_S,
                                 scenario=scenario) for n, seed in enumerate(seeds)]
    # Failing flights: a tilt bound of 3° the plant passes at a different tick for each controller
    # (a reason at a tick of the flight), and a track lost after 0.2 s above 5 cm (judged on the
    # samples afterwards).
    tight_tilt = {"plant.envelope.max_tilt_rad": 0.05}
    tight_track = {"plant.envelope.max_tracking_error_m": 0.05, "plant.envelope.lost_track_after_s": 0.2}
    specs += [FlightSpec("figure8", c, 1, duration_s=DURATION_S, overrides=tight_tilt) for c in ("pid", "rfpid", "se3")]
    specs += [FlightSpec("saddle", c, 2, duration_s=DURATION_S, overrides=tight_track) for c in ("fpid", "rfpid")]
    return specs


@pytest.fixture(scope="module")
def grid_flights():
    specs = _grid()
    progress = []
    return specs, fly_batch(specs, on_progress=progress.append), progress


@pytest.mark.slow
def test_a_grid_flown_in_one_batch_equals_every_flight_flown_alone(grid_flights):
    specs, flights, _ = grid_flights
    assert [f.spec for f in flights] == specs
    pairs = {(a, b) for s in specs
             for a, b in ((s.scenario, s.case), (s.controller, s.case), (s.scenario, s.controller))}
    assert pairs >= {(a, b) for x, y in ((SCENARIOS, CASES), (CONTROLLERS, CASES), (SCENARIOS, CONTROLLERS))
                     for a in x for b in y}
    setups = load_setups(specs)
    assert len({plant_kind(s) for s in setups}) == 1        # one plant for every flight (late odometry included)
    # pid, fpid, rfpid (two Jacobians), frozen rfpid, se3, L1 on the cascade and on SE(3), INDI (it reads
    # the IMU and rotor speeds, which the batch engine gives its rows)
    assert not any(per_flight_laws(s) for s in setups)
    assert len({controller_kind(s) for s in setups}) == 9
    for spec, flight in zip(specs, flights):
        assert_same_flight(flight.summary, fly_spec(spec, keep_samples=False).summary)


def test_failing_flights_fail_with_the_scalar_reason_and_the_others_fly_on(grid_flights):
    specs, flights, _ = grid_flights
    statuses = [f.status for f in flights]
    assert sum(s.startswith("lost attitude") for s in statuses) == 3, statuses
    assert sum(s.startswith("lost track") for s in statuses) == 2, statuses
    assert statuses.count("ok") == len(specs) - 5


def test_progress_counts_every_vehicle_second_flown(grid_flights):
    """The progress bar's vehicle-seconds add up to the sim time the flights flew (a failed flight
    counts up to its last sample)."""
    _, flights, progress = grid_flights
    assert len(progress) > 10
    assert sum(progress) == pytest.approx(sum(f.summary["sim_duration_s"] for f in flights), rel=1e-9)


@pytest.mark.slow
def test_a_full_length_rfpid_flight_in_wind_equals_the_scalar_one_sample_by_sample():
    """20 s of RFPID in wind with turbulence: the time series themselves, not only the metrics."""
    specs = [FlightSpec("figure8", "rfpid", seed, scenario="windy") for seed in (0, 1)]
    batch = fly_batch(specs, keep_samples=True)
    for spec, flight in zip(specs, batch):
        alone = fly_spec(spec)
        assert flight.status == alone.status == "ok"
        for name in ("position_m", "euler_rad", "euler_setpoint_rad", "rotor_command_radps", "thrust_setpoint_n"):
            got, want = getattr(flight.samples, name), getattr(alone.samples, name)
            assert got.shape == want.shape
            assert np.array_equal(got, want), name
        assert_same_flight(flight.summary, alone.summary)


def test_a_seed_out_of_range_is_refused_naming_it():
    from rfpid_common.config_files import ConfigFileError

    with pytest.raises(ConfigFileError, match="seed"):
        fly_batch([FlightSpec("figure8", "pid", 0, duration_s=1.0), FlightSpec("figure8", "pid", -1, duration_s=1.0)])


def test_a_route_gone_non_finite_in_flight_fails_that_flight_only_as_the_scalar_engine_fails_it():
    """A caller's route that turns NaN at t = 1 s (validated routes never do): that flight fails
    with the scalar engine's reason and samples; the flight beside it in the batch is unchanged."""
    import dataclasses

    from rfpid_experiments.batch_engine import fly_setups
    from rfpid_experiments.headless_run import ClosedLoop

    setups = load_setups([FlightSpec("figure8", "rfpid", seed, duration_s=DURATION_S) for seed in (0, 1)])
    good = setups[0].route

    class TurnsNaN(type(good)):
        def sample(self, t_s):
            ref = good.sample(t_s)
            if t_s >= 1.0:
                return dataclasses.replace(ref, position_m=np.full(3, np.nan))
            return ref

    broken = TurnsNaN.__new__(TurnsNaN)
    broken.__dict__.update(good.__dict__)
    setups[1] = dataclasses.replace(setups[1], route=broken)
    batch = fly_setups(setups)
    for setup, result in zip(setups, batch):
        alone = ClosedLoop(setup).run()
        assert_same_flight(result.summary(), alone.summary())
    assert batch[0].status == "ok"
    assert batch[1].status == "reference: non-finite position at t=1.000 s"
    assert len(batch[1].samples.t_s) == 250
