"""Shared test fixtures: the repository's config folder; the hypothesis profile.

Property tests draw the same examples on every run (profile ``ci``, the default): a test run
gives the same verdict on the same code. ``HYPOTHESIS_PROFILE=explore`` draws fresh random
examples on each run (1000 for a test that sets no count of its own) to look for new
counterexamples; add each one found as an ``@example``.
"""

import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

REPO = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO / "config"


@pytest.fixture
def config_dir() -> Path:
    return CONFIG_DIR


@pytest.fixture
def untuned_config_dir(tmp_path) -> Path:
    """The shipped configuration without config/tuned/: every variant flies controller.yaml's values
    (for tests whose expectations are those values)."""
    import shutil

    copy = tmp_path / "config_untuned"
    shutil.copytree(CONFIG_DIR, copy, ignore=shutil.ignore_patterns("tuned"))
    return copy


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for child processes: an isolated localhost DDS domain, unbuffered output."""
    from rfpid_bringup.ros_environment import isolated_ros_env

    env = isolated_ros_env()
    env["PYTHONUNBUFFERED"] = "1"
    return env
