"""The tracking envelope: a flight whose tracking error stays above a bound for a while has lost
track and fails, with the same status headless, through the graph's samples and from a recording.

Regression: "ok" used to mean only "stayed inside the flight volume" — a figure-8 at 4x speed flew
off and ended "ok" at RMSE 41.9 m, max error 81.9 m. The flights here lose track within every
other limit: a position loop mistuned to a tenth of its gain lags ever further behind the urban
route, at up to 5 m/s, without leaving the volume or tilting (rfpid_sim.tracking_envelope,
rfpid_experiments.flight_outcome).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from repo_paths import CONFIG_DIR

from rfpid_common.config_files import ConfigFileError
from rfpid_common.parameter_spec import ConfigError
from rfpid_experiments import flights
from rfpid_experiments.flight_metrics import ActuatorLimits, FlightSamples
from rfpid_experiments.flight_outcome import judge_flight
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_sim.tracking_envelope import SPECS, TrackingEnvelope

TICK_S = 0.004
LIMITS = ActuatorLimits(1000.0, 1.0, 20.0, 500.0)


def line(errors_m, dt=TICK_S, t0=0.0):
    """(t, position, reference) with the vehicle |error| behind the reference along x."""
    e = np.asarray(errors_m, dtype=float)
    t = t0 + dt * np.arange(len(e))
    ref = np.column_stack([t, np.zeros_like(t), np.ones_like(t)])
    return t, ref - np.column_stack([e, np.zeros_like(e), np.zeros_like(e)]), ref


def samples_of(t, position, reference) -> FlightSamples:
    n = len(t)
    return FlightSamples(t_s=t, position_m=position, reference_m=reference, euler_rad=np.zeros((n, 3)),
                         euler_setpoint_rad=np.zeros((n, 3)), rotor_command_radps=np.full((n, 4), 500.0),
                         thrust_setpoint_n=np.full(n, 10.0))


# ------------------------------------------------------------------ the check on samples

def test_an_error_above_the_bound_for_the_hold_time_loses_track_at_its_end():
    # 2 m bound, 1 s hold at 4 ms: the error is 3 m from sample 100 (t = 0.400 s) on; the hold is
    # met at sample 350 (t = 1.400 s), where the error is still 3 m.
    env = TrackingEnvelope(2.0, 1.0)
    errors = [0.5] * 100 + [3.0] * 400
    reason = env.violation(*line(errors))
    assert reason == "lost track: tracking error above 2 m for 1 s from t=0.400 s (3.00 m at t=1.400 s)"
    assert "\n" not in reason


def test_a_run_one_sample_short_of_the_hold_is_no_failure_and_a_break_restarts_it():
    env = TrackingEnvelope(2.0, 1.0)
    # 250 samples above span 249 ticks = 0.996 s: not yet 1 s.
    assert env.violation(*line([0.0] * 10 + [3.0] * 250 + [0.0] * 10)) is None
    # 251 samples span exactly 1 s: lost at the last of them (t = (10 + 250) * 4 ms = 1.040 s).
    assert env.violation(*line([0.0] * 10 + [3.0] * 251)).endswith("from t=0.040 s (3.00 m at t=1.040 s)")
    # Two runs of 0.8 s with one sample at the bound between them (not above it: strict): no failure.
    assert env.violation(*line([3.0] * 200 + [2.0] + [3.0] * 200)) is None
    # A NaN error is not above the bound: it breaks the run (and fails the metrics instead).
    assert env.violation(*line([3.0] * 200 + [math.nan] + [3.0] * 200)) is None
    # The second, long run is the one that loses track.
    reason = env.violation(*line([3.0] * 200 + [0.0] + [5.0] * 300))
    assert reason == "lost track: tracking error above 2 m for 1 s from t=0.804 s (5.00 m at t=1.804 s)"


def test_the_error_is_the_3d_distance():
    # 1.2, 1.6, 0 m off on x and y: 2.0 m, at the bound, not above it; 1.2, 1.6, 0.1: 2.0025 m, above.
    t = TICK_S * np.arange(300)
    ref = np.zeros((300, 3))
    assert TrackingEnvelope(2.0, 1.0).violation(t, np.tile([1.2, 1.6, 0.0], (300, 1)), ref) is None
    assert TrackingEnvelope(2.0, 1.0).violation(t, np.tile([1.2, 1.6, 0.1], (300, 1)), ref) is not None


def test_zero_hold_fails_at_the_first_sample_above_and_zero_bound_disables_the_check():
    errors = [0.0] * 3 + [2.5] + [0.0] * 3
    assert TrackingEnvelope(2.0, 0.0).violation(*line(errors)) == \
        "lost track: tracking error 2.50 m above 2 m at t=0.012 s"
    assert TrackingEnvelope(0.0, 1.0).violation(*line([1e6] * 1000)) is None
    assert TrackingEnvelope(2.0, 1.0).violation(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))) is None


def test_parameters_are_specs_with_units_ranges_and_the_shipped_values():
    by_name = {s.name: s for s in SPECS}
    assert set(by_name) == {"envelope.max_tracking_error_m", "envelope.lost_track_after_s"}
    assert "[m]" in by_name["envelope.max_tracking_error_m"].description
    assert "[s]" in by_name["envelope.lost_track_after_s"].description
    assert TrackingEnvelope.from_params({}) == TrackingEnvelope() == TrackingEnvelope(10.0, 1.0)
    for key, bad in (("envelope.max_tracking_error_m", -1.0), ("envelope.lost_track_after_s", -0.5),
                     ("envelope.max_tracking_error_m", 5)):
        with pytest.raises(ConfigError) as err:
            TrackingEnvelope.from_params({key: bad})
        assert err.value.key == key
    plant = yaml.safe_load((CONFIG_DIR / "uav.yaml").read_text())["plant"]["ros__parameters"]["envelope"]
    assert (plant["max_tracking_error_m"], plant["lost_track_after_s"]) == (10.0, 1.0)
    setup = load_run_setup(CONFIG_DIR, "figure8", "pid", 0, 1.0)
    assert setup.tracking == TrackingEnvelope(10.0, 1.0)
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "figure8", "pid", 0, 1.0, overrides={"plant.envelope.lost_track_after_s": -1.0})
    assert "plant.envelope.lost_track_after_s" not in str(err.value) and "envelope.lost_track_after_s" in str(err.value)


def test_the_plant_node_declares_the_tracking_parameters_it_does_not_check():
    # config/uav.yaml goes to the plant node as a parameters file: it must accept these keys.
    from rfpid_sim.plant_node import SPECS as PLANT_SPECS

    assert {"envelope.max_tracking_error_m", "envelope.lost_track_after_s"} <= {s.name for s in PLANT_SPECS}


# ------------------------------------------------------------------ which failure wins

def test_earliest_failure_wins():
    env = TrackingEnvelope(2.0, 1.0)
    lost = samples_of(*line([0.0] * 100 + [3.0] * 300))            # loses track at t = 1.400 s
    fine = samples_of(*line([0.0] * 400))
    volume = "left the flight volume: x=101.00 m outside [-20, 100] at t=1.604 s"
    # The plant stopped the flight after its samples: a lost track inside them came first.
    assert judge_flight(volume, lost, env, LIMITS).status.startswith("lost track: tracking error above 2 m "
                                                                     "for 1 s from t=0.400 s")
    # Tracking fine until the plant's failure: the plant's reason.
    assert judge_flight(volume, fine, env, LIMITS).status == volume
    # The plant flew to the end: lost track fails it, and "unknown" (a recording without status) too.
    assert judge_flight("ok", lost, env, LIMITS).status.startswith("lost track:")
    assert judge_flight("unknown", lost, env, LIMITS).status.startswith("lost track:")
    out = judge_flight("ok", fine, env, LIMITS)
    assert out.status == "ok" and out.metrics["max_error_m"] == 0.0


# ------------------------------------------------------------------ whole flights

MISTUNED = {"position_loop.position_kp": [0.3, 0.3, 0.3]}  # 1/s: the tuned PID has 5-6 1/s


def hand_lost_track(samples, bound_m, hold_s):
    """(start, lost) times of the first run above the bound lasting hold_s, by a plain loop."""
    start = None
    for t, p, r in zip(samples.t_s, samples.position_m, samples.reference_m):
        e = math.sqrt(sum((a - b) ** 2 for a, b in zip(p, r)))
        if e > bound_m:
            start = t if start is None else start
            if t - start >= hold_s - 1e-9:
                return start, t, e
        else:
            start = None
    return None


def test_a_mistuned_flight_that_stays_in_the_volume_loses_track_and_its_metrics_are_null():
    flight = flights.fly("urban", "pid", 0, overrides=MISTUNED, config_dir=CONFIG_DIR)
    start, lost, error = hand_lost_track(flight.samples, 10.0, 1.0)
    assert flight.status == (f"lost track: tracking error above 10 m for 1 s from t={start:.3f} s "
                             f"({error:.2f} m at t={lost:.3f} s)")
    # It stayed sane: inside the volume, flown to the end of the route.
    assert flight.summary["sim_duration_s"] == pytest.approx(load_run_setup(CONFIG_DIR, "urban", "pid").duration_s,
                                                             abs=TICK_S)
    assert (flight.samples.position_m.min(axis=0) >= [-20.0, -20.0, 0.0]).all()
    assert (flight.samples.position_m.max(axis=0) <= [100.0, 100.0, 40.0]).all()
    assert flight.summary["rmse_m"] is None and flight.summary["max_error_m"] is None
    # The same flight with the check off flew "ok", as every such flight did before.
    off = flights.fly("urban", "pid", 0, overrides={**MISTUNED, "plant.envelope.max_tracking_error_m": 0.0},
                      config_dir=CONFIG_DIR)
    assert off.status == "ok" and off.summary["max_error_m"] > 10.0


def test_blown_away_by_a_gale_loses_track_before_leaving_the_volume():
    """Steady 25 m/s wind: the vehicle cannot hold against it and is carried off; it loses track
    first, and the status says so, not the later exit from the volume."""
    gale = {"plant.wind.steady_mps": [25.0, 0.0, 0.0]}
    flight = flights.fly("figure8", "pid", 0, overrides=gale, config_dir=CONFIG_DIR)
    assert flight.status.startswith("lost track: tracking error above 10 m for 1 s"), flight.status
    start, lost, _ = hand_lost_track(flight.samples, 10.0, 1.0)
    assert f"from t={start:.3f} s" in flight.status
    unbounded = flights.fly("figure8", "pid", 0, overrides={**gale, "plant.envelope.max_tracking_error_m": 0.0},
                            config_dir=CONFIG_DIR)
    assert unbounded.status.startswith("left the flight volume"), unbounded.status
    t_left = float(unbounded.status.rsplit("t=", 1)[1].split()[0])
    assert lost < t_left


def test_cli_run_exits_1_with_the_reason_and_null_metrics(tmp_path, capsys):
    import shutil

    from rfpid_bringup.cli import main

    copy = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, copy)
    uav = copy / "uav.yaml"
    text = uav.read_text()
    assert "max_tracking_error_m: 10.0" in text
    uav.write_text(text.replace("max_tracking_error_m: 10.0", "max_tracking_error_m: 0.05"))
    code = main(["run", "--case", "figure8", "--duration", "4", "--json", "--config-dir", str(copy)])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["status"].startswith("lost track: tracking error above 0.05 m for 1 s from t=")
    assert all(out[k] is None for k in ("rmse_m", "max_error_m", "length_ratio", "reference_length_m"))


# ------------------------------------------------------------------ the same status through the graph
# and from its recording

def _config_copy(tmp_path, bound_m: str | None = None):
    import shutil

    copy = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, copy)
    if bound_m is not None:
        uav = copy / "uav.yaml"
        text = uav.read_text()
        assert "max_tracking_error_m: 10.0\n      lost_track_after_s: 1.0" in text
        uav.write_text(text.replace("max_tracking_error_m: 10.0\n      lost_track_after_s: 1.0",
                                    f"max_tracking_error_m: {bound_m}\n      lost_track_after_s: 0.3"))
    (copy / "scenarios" / "gale.yaml").write_text(
        "description: a steady 25 m/s gale toward +x, more than the vehicle can fly against\n"
        "overrides:\n  plant:\n    wind:\n      steady_mps: [25.0, 0.0, 0.0]\n")
    return copy


@pytest.mark.slow
@pytest.mark.graph
@pytest.mark.parametrize("what", ["plant ok, tight bound", "plant failed later"])
def test_a_launched_flight_and_its_recording_lose_track_exactly_as_headless(what, tmp_path):
    """Lockstep graph flights: (a) a shipped PID figure-8 under a 0.2 m / 0.3 s envelope, which
    the plant flies to the end; (b) the gale, where the plant stops the flight when the vehicle
    leaves the volume at t = 8.06 s, after it lost track at 1.86 s (so the launcher must judge the
    samples of a flight the plant failed). Headless, launched and analysed: the same status."""
    from rfpid_bringup.launcher import launch_flight
    from rfpid_experiments.headless_run import ClosedLoop
    from rfpid_experiments.run_analysis import analyze, load_flight

    tight = what.startswith("plant ok")
    config = _config_copy(tmp_path, "0.2" if tight else None)
    scenario, duration = ("nominal", 3.0) if tight else ("gale", 9.0)
    headless = ClosedLoop(load_run_setup(config, "figure8", "pid", 0, duration, scenario=scenario)).run()
    assert headless.status.startswith("lost track: tracking error above"), headless.status
    record = tmp_path / "run.mcap"
    result = launch_flight(config, "figure8", "pid", 0, duration, progress=False, log_dir=tmp_path / "logs",
                           record=record, scenario=scenario, composed=True)
    vehicle = result.vehicles[0]
    assert vehicle.plant_status["state"] == ("ok" if tight else "failed")
    if not tight:
        assert vehicle.plant_status["reason"].startswith("left the flight volume")
    assert vehicle.status == headless.status
    summary = result.summaries()[0]
    assert summary["status"] == headless.status and summary["rmse_m"] is None
    assert summary["sim_duration_s"] == pytest.approx(headless.summary()["sim_duration_s"], abs=1e-9)
    analysed = analyze(load_flight(record))
    assert analysed["status"] == headless.status


def test_a_recording_is_judged_by_the_envelope_it_was_flown_with(tmp_path):
    """rfpid analyze reads the envelope from the recording: metadata keys when present, else the
    plant section of the uav.yaml in config_yaml, else the defaults; a bad value names the file."""
    from recorded_flight import write_recording

    from rfpid_experiments.headless_run import run_flight
    from rfpid_experiments.run_analysis import analyze, load_flight, tracking_envelope

    result = run_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=3.0)
    assert result.status == "ok"
    uav = (CONFIG_DIR / "uav.yaml").read_text()
    tight = uav.replace("max_tracking_error_m: 10.0\n      lost_track_after_s: 1.0",
                        "max_tracking_error_m: 0.2\n      lost_track_after_s: 0.3")
    assert tight != uav
    config_yaml = f"# controller.yaml\n{(CONFIG_DIR / 'controller.yaml').read_text()}\n# uav.yaml\n{tight}\n" \
                  f"# variants.yaml\nnot: [yaml"
    assert tracking_envelope(tmp_path, {"config_yaml": config_yaml}) == TrackingEnvelope(0.2, 0.3)
    assert tracking_envelope(tmp_path, {}) == TrackingEnvelope()
    assert tracking_envelope(tmp_path, {"config_yaml": config_yaml, "envelope.max_tracking_error_m": "3.0",
                                        "envelope.lost_track_after_s": "0.0"}) == TrackingEnvelope(3.0, 0.0)
    with pytest.raises(ConfigFileError) as err:
        tracking_envelope(tmp_path, {"envelope.max_tracking_error_m": "-1.0", "envelope.lost_track_after_s": "1.0"})
    assert str(tmp_path) in str(err.value) and "envelope.max_tracking_error_m" in str(err.value)
    # The same headless flight (ok at 10 m / 1 s), recorded with the tight envelope: lost track at
    # the time a plain loop finds, and `ok` again when analysed with the shipped one.
    path = write_recording(result, tmp_path / "tight.mcap", metadata_override={"config_yaml": config_yaml})
    flight = load_flight(path)
    start, lost, error = hand_lost_track(flight.samples, 0.2, 0.3)
    assert analyze(flight)["status"] == (f"lost track: tracking error above 0.2 m for 0.3 s from t={start:.3f} s "
                                         f"({error:.2f} m at t={lost:.3f} s)")
    assert analyze(flight, tracking=TrackingEnvelope())["status"] == "ok"
