"""The example plug-in's own tests (examples/rfpid_example_controller/tests), run as its author runs
them: pytest in that folder, against the installed plug-in."""

from __future__ import annotations

import subprocess
import sys

import pytest
from repo_paths import REPO

pytestmark = pytest.mark.process


def test_the_example_plugins_own_tests_pass():
    tests = REPO / "examples" / "rfpid_example_controller" / "tests"
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tests)],
                          cwd=tests.parent, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert " passed" in done.stdout and "failed" not in done.stdout
