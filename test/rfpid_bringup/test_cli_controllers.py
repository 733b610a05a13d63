"""Every tool on a controller plug-in: `rfpid controllers` lists ours and the example with their origin
(and a broken one with its reason); `rfpid run`, `compare` (batch and scalar engine, and --graph)
and `tune --budget 3` fly the example plug-in (examples/rfpid_example_controller) as they fly ours."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
import yaml
from fake_plugins import write
from repo_paths import CONFIG_DIR

from rfpid_bringup.cli import main

pytestmark = pytest.mark.process


def rfpid(*argv, env=None, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", *argv], capture_output=True, text=True,
                          env=env, timeout=timeout)


def test_rfpid_controllers_lists_ours_and_the_example_with_their_origin(capsys):
    assert main(["controllers", "--json"]) == 0
    items = {d["name"]: d for d in map(json.loads, capsys.readouterr().out.splitlines())}
    assert {"cascade", "se3", "pd_ff"} <= set(items)
    assert (items["pd_ff"]["origin"], items["pd_ff"]["version"]) == ("rfpid-example-controller", "0.1.0")
    assert items["pd_ff"]["loops"]["position"]["telemetry"] == ["a_cmd.x", "a_cmd.y", "a_cmd.z"]
    assert items["pd_ff"]["loops"]["position"]["batch"] is True and "attitude" not in items["pd_ff"]["loops"]
    assert items["cascade"]["loops"]["position"]["gain_sources"] == ["pid", "fpid", "rfpid"]
    assert main(["controllers"]) == 0
    table = capsys.readouterr().out
    assert "pd_ff  (rfpid-example-controller 0.1.0)" in table and "cascade  (rfpid_control 0.1.0)" in table


def test_a_broken_plugin_is_listed_with_its_reason_and_refused_in_one_line_when_flown(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (str(write(tmp_path / "site")),
                                                                        os.environ.get("PYTHONPATH"))))}
    listed = rfpid("controllers", env=env)
    assert listed.returncode == 0, listed.stderr
    assert ("    cannot be used: plug-in broken_import: cannot be loaded (rfpid_no_such_module:PLUGIN): "
            "ModuleNotFoundError: No module named 'rfpid_no_such_module'") in listed.stdout
    assert "pd_ff  (rfpid-example-controller 0.1.0)" in listed.stdout   # the others are unaffected
    run = rfpid("run", "--case", "figure8", "--controller", "broken_import", env=env)
    assert run.returncode == 2 and run.stderr.strip().count("\n") == 0, run.stderr
    assert run.stderr.startswith("rfpid run: error: controller: plug-in broken_import: cannot be loaded")
    flown = rfpid("run", "--case", "figure8", "--controller", "raises_late", "--duration", "1", "--json", env=env)
    assert flown.returncode == 1, flown.stderr   # a failed flight: its summary, exit 1
    summary = json.loads(flown.stdout)
    assert summary["status"] == "plug-in raises_late: position law: update raised RuntimeError: boom"
    assert summary["rmse_m"] is None


def test_compare_flies_the_plugin_on_both_engines_alike_and_asks_whether_it_beats_the_baselines(tmp_path):
    common = ["compare", "--controllers", "pid_ff", "pd_ff", "--cases", "figure8", "--seeds", "2", "--duration", "2",
              "--json"]
    batch = rfpid(*common, "--out", str(tmp_path / "batch"))
    scalar = rfpid(*common, "--engine", "scalar", "--out", str(tmp_path / "scalar"))
    assert batch.returncode == scalar.returncode == 0, batch.stderr + scalar.stderr
    b = json.loads((tmp_path / "batch" / "comparison.json").read_text())
    s = json.loads((tmp_path / "scalar" / "comparison.json").read_text())
    key = lambda r: (r["controller"], r["seed"])   # noqa: E731
    assert sorted(b["results"], key=key) == sorted(s["results"], key=key)   # bit for bit
    assert all(r["status"] == "ok" for r in b["results"]) and {r["controller"] for r in b["results"]} == {"pid_ff",
                                                                                                        "pd_ff"}
    assert [(c["comparison"]["a"], c["comparison"]["b"]) for c in b["paired_comparisons"]] == [("pd_ff", "pid_ff")]
    assert "does pd_ff beat pid_ff?" in (tmp_path / "batch" / "comparison.md").read_text()


@pytest.mark.slow
def test_compare_through_the_graph_flies_the_plugin_and_plots_its_telemetry(tmp_path):
    out = tmp_path / "graph"
    done = rfpid("compare", "--graph", "--controllers", "pd_ff", "--cases", "figure8", "--seeds", "1", "--duration",
                 "1.5", "--out", str(out))
    assert done.returncode == 0, done.stderr
    document = json.loads((out / "comparison.json").read_text())
    assert [r["status"] for r in document["results"]] == ["ok"]
    headless = rfpid("run", "--case", "figure8", "--controller", "pd_ff", "--duration", "1.5", "--json")
    assert json.loads(headless.stdout)["rmse_m"] == document["results"][0]["rmse_m"]
    assert (out / "analysis" / "figure8_telemetry.png").stat().st_size > 10_000


def test_tune_tunes_the_plugin_by_the_protocol_on_its_own_space(tmp_path):
    config = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, config)
    done = rfpid("tune", "--controller", "pd_ff", "--budget", "3", "--config-dir", str(config))
    assert done.returncode == 0, done.stderr
    tuned = yaml.safe_load((config / "tuned" / "pd_ff.yaml").read_text())
    assert tuned["provenance"]["routes"] == ["train_circle", "train_corners", "train_lissajous", "train_steps"]
    assert tuned["provenance"]["budget_trials"] == 3
    assert set(tuned["provenance"]["space"]) == {"position_loop.pd_ff.kp_per_s2.xy", "position_loop.pd_ff.kp_per_s2.z",
                                                 "position_loop.pd_ff.kd_per_s.xy", "position_loop.pd_ff.kd_per_s.z"}
    assert set(tuned["parameters"]["position_loop"]) == {"pd_ff.kp_per_s2", "pd_ff.kd_per_s"}
    # A run of the variant flies the tuned file and its report says so.
    report = rfpid("compare", "--controllers", "pd_ff", "--cases", "figure8", "--seeds", "1", "--duration", "1",
                   "--config-dir", str(config), "--out", str(tmp_path / "cmp"))
    assert report.returncode == 0, report.stderr
    assert "- pd_ff: `tuned/pd_ff.yaml` — 3 trials on train_circle" in (tmp_path / "cmp" / "comparison.md").read_text()
