"""PID, FPID and RFPID under one interface; `rfpid compare`; bad adaptive-config input."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rfpid_bringup.cli import main
from rfpid_experiments.batch_engine import fly_batch
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.flights import FlightSpec
from rfpid_experiments.headless_run import ClosedLoop

SEEDS = range(10)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["fpid", "rfpid"])
def test_adaptive_controllers_fly_every_route_on_ten_seeds(controller, config_dir):
    # On the batch engine, which flies each of these flights as the scalar one does
    # (test_batch_engine.py), in a fraction of the time.
    specs = [FlightSpec(case, controller, seed, config_dir=str(config_dir))
             for case in ("figure8", "saddle", "urban") for seed in SEEDS]
    results = [f.summary for f in fly_batch(specs)]
    bad = [(r["case"], r["seed"], r["status"]) for r in results if r["status"] != "ok"]
    assert not bad, bad
    # Same sanity bounds as plain PID (test_rfpid_run.py): adaptive gains must not make it worse than that.
    bounds = {"figure8": 0.5, "saddle": 0.5, "urban": 2.0}
    assert all(r["rmse_m"] < bounds[r["case"]] for r in results), [(r["case"], r["rmse_m"]) for r in results]


def test_each_step_exposes_gains_fuzzy_activations_and_rbf_internals(config_dir):
    setup = load_run_setup(config_dir, "figure8", "rfpid", seed=3, duration_s=4.0)
    loop = ClosedLoop(setup)
    result = loop.run()
    assert result.status == "ok"
    sched = loop.schedules["position"]
    for axis in range(3):
        info = sched.last[axis]
        assert info.rule_activations is not None and len(info.rule_activations) == 21
        assert 0.0 < info.rule_activations.max() <= 1.0
        assert np.isfinite(info.rbf_jacobian) and np.isfinite(info.identification_error)
    # What the gains are (fuzzy inference, k0 + k1) is checked against independent expectations
    # in test_adaptive_closed_loop.py.
    # PID: fixed gains from the config, no schedule internals.
    setup = load_run_setup(config_dir, "figure8", "pid", seed=3, duration_s=1.0)
    pid = ClosedLoop(setup)
    pid.run()
    c = setup.position
    assert pid.position_loop.gains_in_use[0] == (c.position_kp[0], c.position_ki[0], c.position_kd[0])


def test_schedule_takes_changed_fuzzy_ranges_and_pid_gains_while_flying(config_dir):
    """What a run-time parameter change does (``ChannelSchedule.apply_config``, called by the
    position-loop node): the new eq. (18) ranges and scales are used from the next step on,
    and PID mode uses the PIDs' current gains."""
    from dataclasses import replace

    from rfpid_control.fuzzy_scheduler import FuzzyGainScheduler

    setup = load_run_setup(config_dir, "figure8", "fpid", seed=0, duration_s=1.0)
    loop = ClosedLoop(setup)
    sched = loop.schedules["position"]
    wider = replace(setup.schedule.fuzzy["position"], e_range_m=4.0, kp_scale=0.5)
    changed = replace(setup.schedule, fuzzy={**setup.schedule.fuzzy, "position": wider})
    before = sched(0, 1.0, 0.3, 0.0, 0.0)
    sched.apply_config(changed, mode="fpid")  # the YAML's controller is pid; the run's is fpid
    after = sched(0, 1.0, 0.3, 0.0, 0.0)
    assert after == FuzzyGainScheduler(sched.rule_base, wider).infer(1.0, 0.3) != before
    sched.apply_config(changed, mode="pid")
    loop.position_loop.position_pid[0].kp = 2.5
    assert sched(0, 1.0, 0.3, 0.0, 0.0) == (2.5, 0.0, 0.0)


def test_velocity_loop_can_be_scheduled_too(tmp_path, config_dir):
    cfg = tmp_path / "config"
    shutil.copytree(config_dir, cfg)
    path = cfg / "controller.yaml"
    path.write_text(path.read_text().replace("scheduled_loops: [position]", "scheduled_loops: [position, velocity]"))
    loop = ClosedLoop(load_run_setup(cfg, "figure8", "rfpid", seed=1, duration_s=8.0))
    result = loop.run()
    assert result.status == "ok"
    assert set(loop.schedules) == {"position", "velocity"}
    assert loop.schedules["velocity"].last[0].rule_activations is not None


def test_same_seed_same_rfpid_flight(config_dir):
    a = ClosedLoop(load_run_setup(config_dir, "saddle", "rfpid", seed=7, duration_s=5.0)).run()
    b = ClosedLoop(load_run_setup(config_dir, "saddle", "rfpid", seed=7, duration_s=5.0)).run()
    assert (a.samples.position_m == b.samples.position_m).all()


@pytest.mark.process
def test_compare_small_grid_fills_every_column(tmp_path, capsys, config_dir):
    out = tmp_path / "cmp"
    code = main(["compare", "--cases", "figure8", "--seeds", "2", "--duration", "5", "--workers", "2",
                 "--out", str(out), "--config-dir", str(config_dir)])
    assert code == 0
    report = (out / "comparison.md").read_text()
    doc = json.loads((out / "comparison.json").read_text())
    assert len(doc["results"]) == 6 and all(r["status"] == "ok" for r in doc["results"])
    sections = {s.split("\n", 1)[0]: s for s in report.split("\n## ")[1:]}
    table3 = [line for line in sections["Table 3: flight distance"].splitlines()
              if line.split("|")[1:2] in ([" PID "], [" FPID "], [" RFPID "])]
    metrics = [line for line in sections["Tracking metrics"].splitlines() if line.startswith("| figure8 |")]
    paired = [line for line in sections["Paired comparisons"].splitlines() if line.startswith("| figure8 |")]
    assert len(table3) == 3 and len(metrics) == 3 and len(paired) == 3
    for row in table3 + metrics + paired:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert all(c and c not in ("–", "—", "nan") for c in cells), row
    assert "11.7091" in report  # the paper's Table 3 value beside ours
    # FPID vs PID, RFPID vs FPID, RFPID vs PID; two seeds: exact p ≥ 2/2² = 0.5, never significant
    assert [v.split(":")[1].strip() for v in doc["verdicts"]] == ["FPID vs PID", "RFPID vs FPID", "RFPID vs PID"]
    assert all(v.startswith("figure8: ") and "no significant difference" in v and "/2 seeds" in v
               for v in doc["verdicts"])


def rfpid_cli(*args):
    exe = Path(sys.executable).with_name("rfpid")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rfpid_bringup.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120)


@pytest.mark.process
@pytest.mark.parametrize("file,old,new,needles", [
    ("fuzzy_rules.yaml", None, "unknown set", ["fuzzy_rules.yaml", "kp0", "unknown set"]),
    ("fuzzy_rules.yaml", None, "outside universe", ["fuzzy_rules.yaml", "sets.kp0"]),
    ("controller.yaml", "learning_rate: 0.3", "learning_rate: -0.3", ["controller.yaml", "rbf.learning_rate"]),
    ("controller.yaml", "learning_rate: 0.3", "learning_rate: .nan", ["controller.yaml", "rbf.learning_rate"]),
    ("controller.yaml", "scheduled_loops: [position]", "scheduled_loops: [attitude]",
     ["controller.yaml", "scheduled_loops"]),
    ("controller.yaml", "e_range_m: 2.0\n      ec_range_mps: 2.0", "e_range_m: 0.0\n      ec_range_mps: 2.0",
     ["controller.yaml", "fuzzy.e_range_m"]),
])
def test_bad_adaptive_config_gives_one_line_error(tmp_path, config_dir, file, old, new, needles):
    import yaml
    cfg = tmp_path / "config"
    shutil.copytree(config_dir, cfg, ignore=shutil.ignore_patterns("tuned"))   # tuned values would lay over the damage
    path = cfg / file
    if old is None:  # edit the rule base structurally
        doc = yaml.safe_load(path.read_text())
        if new == "unknown set":
            doc["rules"][3]["kp0"] = "huge"
        else:
            first = next(iter(doc["sets"]["kp0"]))
            doc["sets"]["kp0"][first] = [-1.0, 0.0, 1.0]
        path.write_text(yaml.safe_dump(doc))
    else:
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))
    proc = rfpid_cli("run", "--case", "figure8", "--controller", "rfpid", "--config-dir", str(cfg))
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for n in needles:
        assert n in err, err
