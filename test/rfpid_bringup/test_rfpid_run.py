"""`rfpid run`: cascade PID flies the three routes; bad input gives one line and exit 2."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hand_metrics import hand_metrics

from rfpid_bringup.cli import main
from rfpid_experiments.flight_setup import actuator_limits

# RMSE bounds for plain cascade PID with the paper's structure (no feedforward), set for
from rfpid_experiments.headless_run import run_flight

# RMSE bounds for plain cascade PID with the paper's structure (no feedforward), set for
# controller.yaml's untuned gains (the tuned ones of config/tuned/pid.yaml fly closer): the position loop
# is a P controller (kp = 3 1/s), so a reference moving at speed v is followed with a lag of about
# v / kp. Figure-8 and saddle move at up to ~1.6 m/s: a lag near 0.5 m at peak speed, so a 3-D
# RMSE of about 0.35 m (measured with seed 0: 0.357 m and 0.352 m). The urban route cruises at
# 5 m/s, so the lag reaches ~1.7 m (measured RMSE 1.46 m). Each bound is ~1.4x the measured value:
# loose enough for any seed's drag, tight enough that a broken or detuned loop fails.
RMSE_BOUNDS_M = {"figure8": 0.5, "saddle": 0.5, "urban": 2.0}


@pytest.mark.parametrize("case", ["figure8", "saddle", "urban"])
def test_pid_flies_each_route_ok(case, config_dir):
    result = run_flight(config_dir, case, "pid", seed=1)
    summary = result.summary()
    assert summary["status"] == "ok", summary["status"]
    assert summary["rmse_m"] < RMSE_BOUNDS_M[case], summary
    assert summary["max_error_m"] < 2 * RMSE_BOUNDS_M[case]
    assert 0.9 < summary["length_ratio"] < 1.6
    if case == "urban":  # the reference keeps 1 m clearance; the lagging vehicle must not hit a box
        assert summary["min_obstacle_distance_m"] > 0.0
    else:
        assert summary["min_obstacle_distance_m"] is None
    # Ends near the route's end.
    assert abs(result.samples.position_m[-1] - result.samples.reference_m[-1]).max() < 0.5


def test_same_seed_reproduces_bit_for_bit_and_seeds_differ(config_dir):
    a = run_flight(config_dir, "figure8", "pid", seed=4, duration_s=6.0)
    b = run_flight(config_dir, "figure8", "pid", seed=4, duration_s=6.0)
    c = run_flight(config_dir, "figure8", "pid", seed=5, duration_s=6.0)
    assert (a.samples.position_m == b.samples.position_m).all()
    assert not (a.samples.position_m == c.samples.position_m).all()


def test_json_output_has_the_documented_keys(capsys, config_dir):
    code = main(["run", "--case", "figure8", "--controller", "pid", "--seed", "2", "--duration", "4",
                 "--json", "--config-dir", str(config_dir)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("case", "controller", "seed", "sim_duration_s", "reference_length_m", "flown_length_m",
                "length_ratio", "rmse_m", "rmse_xyz_m", "max_error_m", "status"):
        assert key in out
    assert out["sim_duration_s"] == pytest.approx(4.0)
    assert out["seed"] == 2 and out["status"] == "ok"
    # The printed numbers are the metrics of that flight's samples, recomputed without compute_metrics.
    result = run_flight(config_dir, "figure8", "pid", seed=2, duration_s=4.0)
    for key, value in hand_metrics(result.samples, actuator_limits(result.setup)).items():
        assert out[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_readable_summary(capsys, config_dir):
    assert main(["run", "--case", "saddle", "--duration", "3", "--config-dir", str(config_dir)]) == 0
    out = capsys.readouterr().out
    assert "length ratio" in out and "RMSE" in out


def run_cli(*args):
    """The installed console script, as a user runs it."""
    exe = Path(sys.executable).with_name("rfpid")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rfpid_bringup.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120)


def run_main(capsys, *args):
    """The command's ``main`` in this process (what the console script calls, without a Python
    start-up per case): ``(exit code, stdout, stderr)``, argparse's exits included."""
    try:
        code = main(list(args))
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["rfpid", *args], code, out, err)


def one_line_error(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in proc.stderr
    for n in needles:
        assert n in err, err
    return err


@pytest.mark.process
def test_help_of_every_subcommand():
    top = run_cli("--help")
    assert top.returncode == 0 and "run" in top.stdout
    sub = run_cli("run", "--help")
    assert sub.returncode == 0 and "--case" in sub.stdout and "--seed" in sub.stdout


@pytest.mark.process
def test_unknown_case_from_the_console_script():
    one_line_error(run_cli("run", "--case", "moon"), "moon")


def test_unknown_case_and_controller(capsys):
    one_line_error(run_main(capsys, "run", "--case", "moon"), "moon")
    one_line_error(run_main(capsys, "run", "--case", "figure8", "--controller", "lqr"), "lqr")


def test_bad_duration(capsys):
    one_line_error(run_main(capsys, "run", "--case", "figure8", "--duration", "-1"), "duration")
    one_line_error(run_main(capsys, "run", "--case", "figure8", "--duration", "nan"), "duration")


@pytest.fixture
def config_copy(tmp_path, config_dir):
    """A copy to damage; without config/tuned/, whose values would lay over a damaged controller.yaml."""
    dst = tmp_path / "config"
    shutil.copytree(config_dir, dst, ignore=shutil.ignore_patterns("tuned"))
    return dst


@pytest.mark.process
def test_missing_config_file(config_copy):
    (config_copy / "controller.yaml").unlink()
    one_line_error(run_cli("run", "--case", "figure8", "--config-dir", str(config_copy)), "controller.yaml",
                   "not found")


def test_malformed_config_file(config_copy, capsys):
    (config_copy / "uav.yaml").write_text("/**:\n  ros__parameters:\n    mass_kg: [1.4\n")
    one_line_error(run_main(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy)), "uav.yaml",
                   "malformed")


@pytest.mark.parametrize("file,old,new,key", [
    ("uav.yaml", "mass_kg: 1.4", "mass_kg: -1.4", "mass_kg"),
    ("uav.yaml", "mass_kg: 1.4", "mass_kg: 2", "mass_kg"),             # integer for a double
    ("uav.yaml", "torque_coefficient: 1.779e-7", "torque_coefficient: 0.0", "torque_coefficient"),  # eq. (3) singular
    ("controller.yaml", "max_tilt_rad: 0.6", "max_tilt_rad: 3.0", "max_tilt_rad"),
    ("controller.yaml", "yaw_mode: hold", "yaw_mode: spin", "yaw_mode"),
    ("controller.yaml", "velocity_kp: [8.0, 8.0, 8.0]", "velocity_kp: [8.0, 8.0]", "velocity_kp"),
    ("timing.yaml", "position_rate_hz: 50.0", "position_rate_hz: 60.0", "position_rate_hz"),
    ("controller.yaml", "max_tilt_rad: 0.6", "max_tilt_rad: 0.6\n    max_tlit_rad: 0.5", "max_tlit_rad"),
])
def test_out_of_range_or_wrong_value_names_file_and_key(config_copy, capsys, file, old, new, key):
    path = config_copy / file
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    one_line_error(run_main(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy)), file, key)


def test_diverging_flight_reports_status_not_numbers(config_copy, capsys):
    """A wildly mistuned attitude loop loses the vehicle: status says why and metrics are null."""
    path = config_copy / "controller.yaml"
    text = path.read_text()
    for old, new in (("angle_kp: [10.0, 10.0, 3.0]", "angle_kp: [400.0, 400.0, 3.0]"),
                     ("max_rate_radps: [3.5, 3.5, 2.0]", "max_rate_radps: [90.0, 90.0, 2.0]"),
                     ("max_angular_accel_radps2: 200.0", "max_angular_accel_radps2: 90000.0")):
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    code = main(["run", "--case", "figure8", "--json", "--config-dir", str(config_copy)])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["status"].startswith("lost attitude"), out["status"]
    assert out["rmse_m"] is None and out["length_ratio"] is None
