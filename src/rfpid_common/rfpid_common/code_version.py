"""The code version a recording or a tuned file was made with."""

from __future__ import annotations

import subprocess
from importlib import metadata
from pathlib import Path


def code_version() -> str:
    """``rfpid <package version>`` plus ``git describe`` of the source tree when there is one."""
    try:
        version = metadata.version("rfpid_common")
    except metadata.PackageNotFoundError:
        version = "source"
    try:
        described = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                                   timeout=5, cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        described = ""
    return f"rfpid {version}" + (f" ({described})" if described else "")
