"""Scenarios as data (config/scenarios/*.yaml, rfpid_experiments.scenarios) and headless flights of them.

What each shipped scenario must say is written out here from the issue (the MIL-F-8785C
"moderate" level is a wind at 20 ft of 30 kt = 15.4 m/s); the tick rate is read from
config/timing.yaml with plain YAML, not through the code under test.
"""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from rfpid_common.config_files import ConfigFileError
from rfpid_experiments import scenarios
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop, run_flight
from rfpid_sim.disturbances import Disturbances

NAMES = ("nominal", "windy", "gusty", "heavy", "motor_fault", "noisy")


def scenario_file(config_dir: Path, name: str) -> Path:
    return Path(config_dir) / "scenarios" / f"{name}.yaml"


@pytest.fixture
def damaged(tmp_path, config_dir):
    """A copy of config/ whose scenario files a test may damage."""
    copy = tmp_path / "config"
    shutil.copytree(config_dir, copy)
    return copy


# ------------------------------------------------------------------ the shipped files
def test_every_scenario_file_loads_and_the_six_exist(config_dir):
    files = sorted(p.stem for p in (Path(config_dir) / "scenarios").glob("*.yaml"))
    assert set(NAMES) <= set(files)
    assert scenarios.available(config_dir)[:6] == list(NAMES)            # report order
    for name in files:
        s = scenarios.load(config_dir, name)
        assert s.name == name and s.description and s.path == scenario_file(config_dir, name)
        Disturbances.from_params(s.plant)                                 # builds


def test_nominal_changes_nothing(config_dir):
    s = scenarios.load(config_dir, "nominal")
    assert s.plant == {} and s.layer() is None
    d = Disturbances.from_params(s.plant)
    assert d.wind.is_calm and d.sensor.is_ideal and d.mismatch.fault_rotor == 0 and d.mismatch.mass_factor == 1.0


def test_windy_is_5_mps_steady_plus_moderate_dryden(config_dir):
    d = Disturbances.from_params(scenarios.load(config_dir, "windy").plant)
    assert math.hypot(*d.wind.steady_mps[:2]) == pytest.approx(5.0) and d.wind.steady_mps[2] == 0.0
    assert d.wind.dryden_wind_at_6m_mps == pytest.approx(30 * 1852 / 3600, abs=0.05)   # 30 kt = 15.43 m/s
    assert d.wind.dryden_wind_at_6m_mps == 15.4
    assert d.wind.dryden_airspeed_mps == pytest.approx(5.0)               # the mean wind carries the field
    assert d.sensor.is_ideal and d.mismatch == type(d.mismatch)()


def test_gusty_is_4_mps_gusts_from_6_s(config_dir):
    w = Disturbances.from_params(scenarios.load(config_dir, "gusty").plant).wind
    assert w.gust_amplitude_mps and all(a == 4.0 for a in w.gust_amplitude_mps)
    assert min(w.gust_start_s) == 6.0
    assert len(set(w.gust_azimuth_rad)) == len(w.gust_azimuth_rad)       # each from a new direction
    assert w.steady_mps == (0.0, 0.0, 0.0) and w.dryden_wind_at_6m_mps == 0.0


def test_heavy_is_a_mass_factor_of_1_3(config_dir):
    m = Disturbances.from_params(scenarios.load(config_dir, "heavy").plant).mismatch
    assert m.mass_factor == 1.3 and m.inertia_factor == 1.0 and m.fault_rotor == 0


def test_motor_fault_is_rotor_1_at_0_8_from_8_s(config_dir):
    m = Disturbances.from_params(scenarios.load(config_dir, "motor_fault").plant).mismatch
    assert (m.fault_rotor, m.fault_thrust_fraction, m.fault_start_s) == (1, 0.8, 8.0)
    assert m.mass_factor == 1.0


def test_noisy_latency_is_8_ms_at_the_lockstep_tick(config_dir):
    s = Disturbances.from_params(scenarios.load(config_dir, "noisy").plant).sensor
    timing = yaml.safe_load((Path(config_dir) / "timing.yaml").read_text())["/**"]["ros__parameters"]
    assert timing["attitude_rate_hz"] == 250.0
    assert s.latency_ticks == 2 and s.latency_ticks / timing["attitude_rate_hz"] == pytest.approx(0.008)
    assert (s.position_noise_m > 0.0 and s.velocity_noise_mps > 0.0 and s.attitude_noise_rad > 0.0
            and s.rate_noise_radps > 0.0)


# ------------------------------------------------------------------ refusals
def refused(config_dir, name="windy"):
    with pytest.raises(ConfigFileError) as err:
        scenarios.load(config_dir, name)
    msg = str(err.value)
    assert "\n" not in msg, msg
    return msg


def test_unknown_scenario_lists_the_known_ones(config_dir):
    msg = refused(config_dir, "stormy")
    assert "'stormy'" in msg
    for name in NAMES:
        assert name in msg
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(config_dir, "figure8", "pid", seed=1, scenario="stormy")
    assert "stormy" in str(err.value) and "nominal" in str(err.value)


@pytest.mark.parametrize("name", ["../uav", ".hidden", "", "a/b"])
def test_a_path_is_not_a_scenario_name(config_dir, name):
    assert "not a scenario name" in refused(config_dir, name)


@pytest.mark.parametrize("text, words", [
    ("description: sets a gain\noverrides:\n  position_loop:\n    position_kp: [1.0, 1.0, 1.0]\n",
     ["overrides", "plant parameters only", "position_loop"]),
    ("description: a heavier frame\noverrides:\n  plant:\n    mass_kg: 2.0\n",
     ["plant.mass_kg", "unknown parameter", "wind.*, mismatch.*, fault.* and sensor.*"]),
    ("description: typo\noverrides:\n  plant:\n    wind: {steady_mp: [5.0, 0.0, 0.0]}\n",
     ["plant.wind.steady_mp", "unknown parameter"]),
    ("overrides:\n  plant:\n    wind: {steady_mps: [5.0, 0.0, 0.0]}\n", ["description"]),
    ("description: '  '\noverrides: {}\n", ["description"]),
    ("description: x\noverrides: {}\nnotes: y\n", ["description and overrides"]),
    ("description: int\noverrides:\n  plant:\n    wind: {steady_mps: [5, 0.0, 0.0]}\n",
     ["plant.wind.steady_mps[0]", "5.0"]),
    ("description: bad fraction\noverrides:\n  plant:\n    fault: {rotor: 1, thrust_fraction: 1.2}\n",
     ["plant.fault.thrust_fraction"]),
    ("description: lists\noverrides:\n  plant:\n    wind: {gust_amplitude_mps: [4.0, 4.0]}\n", ["plant.wind.gust_"]),
    ("description: bad yaml\noverrides: {plant: [\n", ["malformed YAML"]),
    ("description: envelope\noverrides:\n  plant:\n    envelope: {max_tilt_rad: 1.0}\n",
     ["plant.envelope.max_tilt_rad"]),
])
def test_damaged_scenarios_are_refused_naming_file_and_key(damaged, text, words):
    path = scenario_file(damaged, "windy")
    path.write_text(text)
    msg = refused(damaged, "windy")
    assert msg.startswith(str(path)), msg
    for w in words:
        assert w in msg, (w, msg)
    # A flight of it is refused with the same one line.
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(damaged, "figure8", "pid", seed=1, scenario="windy")
    assert str(err.value) == msg


def test_the_hint_is_only_given_for_unknown_keys(damaged):
    path = scenario_file(damaged, "heavy")
    path.write_text("description: x\noverrides:\n  plant:\n    mismatch: {mass_factor: 0.0}\n")
    msg = refused(damaged, "heavy")
    assert "plant.mismatch.mass_factor" in msg and "a scenario sets" not in msg


# ------------------------------------------------------------------ flights of a scenario
def test_heavy_changes_the_plant_not_the_controllers_model(config_dir):
    setup = load_run_setup(config_dir, "figure8", "pid", seed=1, scenario="heavy")
    assert setup.disturbances.mismatch.mass_factor == 1.3
    assert setup.airframe.mass_kg == 1.4                                   # the controllers' airframe
    assert setup.scenario.name == "heavy"
    loop = ClosedLoop(setup)
    assert loop.plant.params.mass_kg == pytest.approx(1.82) and loop.plant.nominal_params.mass_kg == 1.4
    nominal = load_run_setup(config_dir, "figure8", "pid", seed=1)
    assert nominal.scenario.name == "nominal" and nominal.disturbances == Disturbances()


def test_a_scenario_does_not_touch_the_controller_parameters(config_dir):
    base = load_run_setup(config_dir, "figure8", "pid", seed=1)
    for name in NAMES[1:]:
        s = load_run_setup(config_dir, "figure8", "pid", seed=1, scenario=name)
        assert (s.position, s.attitude, s.schedule, s.airframe, s.timing, s.envelope) == \
            (base.position, base.attitude, base.schedule, base.airframe, base.timing, base.envelope), name


def fly(config_dir, scenario, duration_s=3.0, seed=1):
    return run_flight(config_dir, "figure8", "pid", seed=seed, duration_s=duration_s, scenario=scenario)


@pytest.mark.parametrize("name", NAMES)
def test_a_short_flight_of_each_scenario(config_dir, name):
    r = fly(config_dir, name)
    assert r.status == "ok", r.status
    summary = r.summary()
    assert summary["scenario"] == name and summary["sim_duration_s"] == pytest.approx(3.0)
    assert np.all(np.isfinite(r.samples.position_m))
    assert summary["rmse_m"] < 1.0                                        # flown, not lost


def test_windy_changes_the_flight_gusty_not_before_its_first_gust(config_dir):
    nominal = fly(config_dir, "nominal", duration_s=8.0)
    windy = fly(config_dir, "windy", duration_s=8.0)
    gusty = fly(config_dir, "gusty", duration_s=8.0)
    t = nominal.samples.t_s
    assert np.array_equal(t, windy.samples.t_s) and np.array_equal(t, gusty.samples.t_s)
    d_windy = np.linalg.norm(windy.samples.position_m - nominal.samples.position_m, axis=1)
    assert d_windy[t <= 3.0].max() > 1e-3                                 # felt from the start (2 cm seen)
    # The first gust starts at 6 s with zero speed: every sample up to t = 6.0 s is the nominal one,
    # to the last bit (same seed, same drag draws, wind exactly zero).
    before = t <= 6.0
    assert np.array_equal(gusty.samples.position_m[before], nominal.samples.position_m[before])
    assert np.array_equal(gusty.samples.rotor_command_radps[before], nominal.samples.rotor_command_radps[before])
    d_gusty = np.linalg.norm(gusty.samples.position_m - nominal.samples.position_m, axis=1)
    assert d_gusty[t > 6.0].max() > 1e-3                                  # a 4 m/s gust moves it (2 cm seen)


def test_motor_fault_flies_nominal_until_8_s(config_dir):
    nominal = fly(config_dir, "nominal", duration_s=9.0)
    fault = fly(config_dir, "motor_fault", duration_s=9.0)
    t = nominal.samples.t_s
    before = t <= 8.0
    assert np.array_equal(fault.samples.position_m[before], nominal.samples.position_m[before])
    after = t > 8.0
    assert np.abs(fault.samples.euler_rad[after] - nominal.samples.euler_rad[after]).max() > 1e-3
