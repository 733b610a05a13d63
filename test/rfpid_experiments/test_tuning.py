"""The tuning protocol (rfpid tune): training routes only, the stated objective, the base chain, provenance."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml

import rfpid_experiments as rx
from rfpid_common.config_files import ConfigFileError
from rfpid_experiments import tuning
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_trajectory.routes import TEST_CASES, TRAINING_CASES

SEEDS = (1000,)


@pytest.fixture
def config(untuned_config_dir):
    """The shipped configuration without its tuned files (so the search starts from controller.yaml)."""
    return untuned_config_dir


def hand_cost(summary: dict) -> float:
    """The objective of the module docstring, written out again."""
    if summary["status"] != "ok":
        return 10.0
    return (summary["rmse_m"] + 0.001 * summary["control_effort_rms_radps"]
            + summary["saturation_time_s"] / summary["sim_duration_s"])


@pytest.mark.slow
@pytest.mark.process
def test_tuning_flies_only_training_routes_and_trial_zero_is_the_start(config):
    result = tuning.tune(config, "pid", budget=3, seeds=SEEDS, workers=2)
    assert result.routes_flown == sorted(TRAINING_CASES)
    assert not set(result.routes_flown) & set(TEST_CASES)
    # trial 0 flies the starting values (controller.yaml's PID): its objective by hand
    start = [hand_cost(rx.fly(case, "pid", seed, config_dir=config).summary)
             for case in TRAINING_CASES for seed in SEEDS]
    assert result.start_objective == pytest.approx(sum(start) / len(start), rel=1e-12)
    assert result.best_objective <= result.start_objective
    kp = result.parameters["position_loop"]["position_kp"]
    assert kp[0] == kp[1] == pytest.approx(result.best["position_loop.position_kp.xy"])
    assert kp[2] == pytest.approx(result.best["position_loop.position_kp.z"])


@pytest.mark.parametrize("cases", [("figure8",), ("train_circle", "urban"), ("saddle",)])
def test_a_test_route_is_refused(config, cases):
    with pytest.raises(ConfigFileError, match="refusing to tune on test route"):
        tuning.tune(config, "pid", budget=1, seeds=SEEDS, cases=cases)


def test_a_variant_starts_from_its_tuned_base(config):
    with pytest.raises(ConfigFileError, match=r"rfpid tune --controller pid. first"):
        tuning.tune(config, "fpid", budget=1, seeds=SEEDS)


@pytest.mark.slow
@pytest.mark.process
def test_the_tuned_file_is_what_the_variant_flies_with_its_provenance(config, tmp_path):
    out = subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", "tune", "--controller", "pid", "--budget", "2",
                          "--seeds", "1000", "--config-dir", str(config)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "best objective" in out.stdout
    path = config / "tuned" / "pid.yaml"
    assert f"wrote {path}" in out.stdout
    written = path.read_bytes()
    document = yaml.safe_load(written)
    provenance = document["provenance"]
    assert provenance["routes"] == sorted(TRAINING_CASES) and provenance["seeds"] == [1000]
    assert provenance["budget_trials"] == 2 and "rmse_m" in provenance["objective"]
    assert provenance["command"].startswith("rfpid tune --controller pid") and provenance["code_version"]
    setup = load_run_setup(config, "figure8", "pid")
    assert setup.tuned is not None and setup.tuned.path == path
    assert list(setup.position.position_kp) == pytest.approx(document["parameters"]["position_loop"]["position_kp"])
    # FPID now starts from it: its tuned file keeps PID's velocity gains and adds the fuzzy scaling
    fpid = tuning.tune(config, "fpid", budget=1, seeds=SEEDS)
    assert fpid.parameters["position_loop"]["velocity_kp"] == document["parameters"]["position_loop"]["velocity_kp"]
    assert "fuzzy.kp_scale" in fpid.parameters["position_loop"]
    assert fpid.base_file == path
    # the comparison report names the tuned file (and "untuned" for a variant without one)
    from rfpid_experiments.variants import tuning_note

    note = tuning_note({"pid": setup.tuned, "rfpid": None}, config)
    assert "tuned/pid.yaml" in note and "rfpid: **untuned**" in note
    json.dumps(provenance)  # provenance is plain data
    # one trial finds only the start, worse than the file's two trials: the file is kept, and said so
    again = subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", "tune", "--controller", "pid", "--budget", "1",
                            "--seeds", "1000", "--config-dir", str(config)], capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"kept {path}: its recorded objective {provenance['best_objective']:.4f} is no worse" in again.stdout
    assert path.read_bytes() == written


def _result(objective: float, seeds=(1000,)) -> tuning.TuneResult:
    """A tuning result as tune() returns one (no flights: write_tuned only files it)."""
    return tuning.TuneResult(variant="pid", best_objective=objective, start_objective=0.9, best={"x": 1.0},
                             parameters={"position_loop": {"position_kp": [1.0, 1.0, 1.0]}},
                             routes_flown=sorted(TRAINING_CASES), seeds=list(seeds), trials=3, wall_s=1.0,
                             base_file=None)


def _recorded(path) -> float:
    return yaml.safe_load(path.read_text())["provenance"]["best_objective"]


@pytest.mark.process   # the provenance's code_version asks git
def test_a_tuned_file_is_replaced_only_by_a_better_comparable_result_or_by_force(config):
    path = config / "tuned" / "pid.yaml"
    assert not path.exists()
    first = tuning.write_tuned(config, _result(0.5), "rfpid tune", 0)
    assert first == tuning.TunedWrite(path, True) and _recorded(path) == 0.5
    for objective in (0.8, 0.5):   # worse, and equal: kept, byte for byte
        before = path.read_bytes()
        kept = tuning.write_tuned(config, _result(objective), "rfpid tune", 0)
        assert not kept.written and kept.path == path and path.read_bytes() == before
        assert kept.reason == f"its recorded objective 0.5000 is no worse than the {objective:.4f} found now"
    better = tuning.write_tuned(config, _result(0.4), "rfpid tune", 0)
    assert better.written and _recorded(path) == 0.4
    forced = tuning.write_tuned(config, _result(0.9), "rfpid tune", 0, force=True)
    assert forced.written and _recorded(path) == 0.9


@pytest.mark.process   # the provenance's code_version asks git
def test_a_tuned_file_measured_otherwise_or_unreadable_is_kept_unless_forced(config, tmp_path):
    path = config / "tuned" / "pid.yaml"
    tuning.write_tuned(config, _result(0.5, seeds=(1000, 1001)), "rfpid tune", 0)
    kept = tuning.write_tuned(config, _result(0.1), "rfpid tune", 0)   # better, but on other seeds
    assert not kept.written and _recorded(path) == 0.5
    assert kept.reason.startswith("its objective 0.5000 was measured on routes train_circle, train_corners, "
                                  "train_lissajous, train_steps x seeds 1000, 1001")
    assert "cannot be compared" in kept.reason
    mine = tmp_path / "mine.yaml"
    for text in ("parameters: {}\n", "provenance: {best_objective: fast}\n", "{{{ not yaml\n"):
        mine.write_text(text)
        kept = tuning.write_tuned(config, _result(0.1), "rfpid tune", 0, out=mine)
        assert not kept.written and mine.read_text() == text
        assert kept.reason == "it records no objective this run can be compared with"
    assert tuning.write_tuned(config, _result(0.1), "rfpid tune", 0, out=mine, force=True).written


def test_objective_prices_effort_saturation_and_failure():
    ok = {"status": "ok", "rmse_m": 0.3, "control_effort_rms_radps": 100.0, "saturation_time_s": 2.0,
          "sim_duration_s": 20.0}
    assert tuning.flight_cost(ok) == pytest.approx(0.3 + 0.1 + 0.1)
    assert tuning.flight_cost({"status": "crashed: hit the ground"}) == 10.0


def test_the_command_in_the_provenance_names_no_path_of_this_machine(tmp_path):
    config = tmp_path / "somewhere" / "config_copy"
    argv = ["tune", "--controller", "pid", "--config-dir", str(config), "--out", str(config / "tuned" / "x.yaml"),
            "--seeds", "1000"]
    assert tuning.command_line(argv, config_dir=config) == (
        "rfpid tune --controller pid --config-dir config --out config/tuned/x.yaml --seeds 1000")
    assert tuning.command_line(["tune", "--out", str(tmp_path / "elsewhere.yaml")], config_dir=config) == (
        f"rfpid tune --out {tmp_path / 'elsewhere.yaml'}")   # outside the folder: as typed


def test_tune_does_not_write_into_the_installed_configuration_which_setup_replaces(tmp_path, capsys, monkeypatch):
    """Without --config-dir the tuned file went into the virtual environment's copy of config/,
    which the next scripts/setup_venv.sh silently replaced. Refused in one line before any flight;
    a configuration folder of one's own (or --out) is written as before."""
    from rfpid_bringup.cli import main
    from rfpid_common.config_files import default_config_dir, installed_copy

    installed = tmp_path / "venv" / "share" / "rfpid_bringup" / "config"
    monkeypatch.setenv("RFPID_CONFIG_DIR", str(installed))
    assert default_config_dir() == installed and installed_copy(installed)
    assert not installed_copy(tmp_path / "config") and not installed_copy(tmp_path / "share" / "config")
    assert main(["tune", "--controller", "pid", "--budget", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"rfpid tune: error: config-dir: {installed} is the installed copy of the configuration, "
                   "which the next setup or build replaces, so the tuned file is not written there; pass "
                   "--config-dir DIR (e.g. the repository's config/) or --out FILE")
    assert not installed.exists()


def test_the_shipped_tuned_files_record_no_machine_path():
    """Provenance is relative to the configuration folder: a file made on one machine names no
    folder of that machine."""
    import re

    from repo_paths import REPO

    for path in sorted((REPO / "config" / "tuned").glob("*.yaml")):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"(^|[\s'\"=])/(work|tmp|home|root|Users)/", text, re.M), path.name
        assert "--config-dir config" in text.split("parameters:")[0], path.name


def test_the_tune_help_states_the_protocol_the_code_runs():
    """`rfpid tune --help` is written by hand (it must not import the engine): it names every training
    route, the stability-check route and the raised limits of rfpid_experiments.tuning."""
    from rfpid_bringup.cli_tune import DESCRIPTION
    from rfpid_experiments.tuning import FAILURE_COST, LIMITS_CHECK_CASES, RAISED_LIMITS
    from rfpid_trajectory.routes import TRAINING_CASES

    text = " ".join(DESCRIPTION.split())
    assert f"training routes ({', '.join(TRAINING_CASES)})" in text
    assert f"also flies {', '.join(LIMITS_CHECK_CASES)} on every seed" in text
    r = {k.split(".", 1)[1]: v for k, v in RAISED_LIMITS.items()}
    assert (f"speed {r['max_speed_xy_mps']:g}/{r['max_speed_z_mps']:g} m/s, acceleration {r['max_accel_xy_mps2']:g} "
            f"m/s^2, tilt {r['max_tilt_rad']:g} rad") in text and r["max_accel_z_mps2"] == r["max_accel_xy_mps2"]
    assert f"adds {FAILURE_COST:g} / (their number)" in text


@pytest.mark.process
def test_a_candidate_stable_only_inside_the_clips_is_penalised(config):
    """The stability check: with the plant's tilt envelope at 0.7 rad (the shipped limits keep the
    vehicle below 0.6 rad), controller.yaml's PID flies train_steps and train_corners; with the limits
    raised (tilt 0.9 rad) it leaves the envelope on train_corners. So trial 0's objective is the
    training cost plus FAILURE_COST x 1/1 (one check flight, failed)."""
    uav = config / "uav.yaml"
    uav.write_text(uav.read_text().replace("max_tilt_rad: 1.5707963267948966", "max_tilt_rad: 0.7"))
    raised = rx.fly("train_corners", "pid", 1000, config_dir=config, overrides=dict(tuning.RAISED_LIMITS)).summary
    assert raised["status"].startswith("lost attitude")
    assert rx.fly("train_corners", "pid", 1000, config_dir=config).summary["status"] == "ok"
    result = tuning.tune(config, "pid", budget=1, seeds=SEEDS, cases=("train_steps",), workers=1)
    steps = hand_cost(rx.fly("train_steps", "pid", 1000, config_dir=config).summary)
    assert result.start_objective == pytest.approx(steps + 10.0, rel=1e-12)
