"""``rfpid config`` names the configuration folder the commands read, and why."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from repo_paths import REPO

import rfpid_common
from rfpid_bringup.cli import main

pytestmark = pytest.mark.core


def run(capsys, *argv) -> str:
    assert main(["config", *argv]) == 0
    return capsys.readouterr().out


def test_the_environment_variable_wins_and_is_named(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("RFPID_CONFIG_DIR", str(tmp_path))
    (tmp_path / "tuned").mkdir()
    (tmp_path / "tuned" / "pid.yaml").write_text("{}\n")
    item = json.loads(run(capsys, "--json"))
    assert item["config_dir"] == str(tmp_path) and item["why"] == "$RFPID_CONFIG_DIR"
    assert item["tuned"] == ["pid.yaml"] and item["exists"] and not item["installed_copy"]


def test_an_editable_install_reads_the_checkouts_config_and_a_copy_install_says_setup_replaces_it(capsys, monkeypatch):
    monkeypatch.delenv("RFPID_CONFIG_DIR", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    out = run(capsys)
    if Path(rfpid_common.__file__).resolve().is_relative_to(REPO / "src"):   # scripts/setup_venv.sh --dev
        assert out.splitlines()[0] == f"configuration folder: {REPO / 'config'}"
        assert "source checkout" in out and "pid.yaml" in out
    else:
        assert out.splitlines()[0] == f"configuration folder: {Path(sys.prefix) / 'share/rfpid_bringup/config'}"
        assert "the next scripts/setup_venv.sh replaces it" in out


def test_a_folder_named_like_an_installed_copy_is_called_one(capsys, monkeypatch, tmp_path):
    installed = tmp_path / "venv" / "share" / "rfpid_bringup" / "config"
    monkeypatch.setenv("RFPID_CONFIG_DIR", str(installed))
    out = run(capsys)
    assert "it does not exist" in out and "the next scripts/setup_venv.sh replaces it" in out
