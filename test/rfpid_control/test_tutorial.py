"""docs/writing_a_controller.md, run: its files written, its commands run in order, in an environment
of its own layered over the project's (so installing the tutorial's plug-in leaves the suite's
environment as it is)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from repo_paths import REPO

pytestmark = [pytest.mark.process, pytest.mark.slow]

TUTORIAL = REPO / "docs" / "writing_a_controller.md"
BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def blocks() -> list[tuple[str, str | None, str]]:
    """(language, file it is, text) of every fenced block, in order."""
    out = []
    for lang, info, text in BLOCK.findall(TUTORIAL.read_text()):
        file = re.search(r"file=(\S+)", info)
        out.append((lang, file.group(1) if file else None, text))
    return out


def layered_venv(folder: Path) -> Path:
    """A virtual environment whose site-packages reads the suite's (a .pth), with an ``rfpid`` of its own."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True)
    child = Path(subprocess.run([str(folder / "bin" / "python"), "-c", "import sysconfig; "
                                 "print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True,
                                check=True).stdout.strip())
    (child / "_rfpid_suite.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    rfpid = folder / "bin" / "rfpid"
    rfpid.write_text(f"#!{folder / 'bin' / 'python'}\n"
                     "import sys\nfrom rfpid_bringup.cli import main\nsys.exit(main())\n")
    rfpid.chmod(0o755)
    return folder


def test_the_tutorials_commands_run_and_do_what_it_says(tmp_path):
    venv = layered_venv(tmp_path / "venv")
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}", "VIRTUAL_ENV": str(venv),
           "RFPID": str(REPO),
           # The installed configuration is found in the suite's environment, as a ROS 2 install indexes it.
           "AMENT_PREFIX_PATH": os.pathsep.join(filter(None, (sys.prefix, os.environ.get("AMENT_PREFIX_PATH"))))}
    env.pop("PYTHONPATH", None)
    ran = []
    for lang, file, text in blocks():
        if file is not None:
            (work / file).parent.mkdir(parents=True, exist_ok=True)
            (work / file).write_text(text)
        elif lang == "bash":
            done = subprocess.run(["bash", "-euo", "pipefail", "-c", text], cwd=work, env=env, capture_output=True,
                                  text=True, timeout=900)
            assert done.returncode == 0, (text, done.stdout[-3000:], done.stderr[-3000:])
            ran.append((text, done.stdout))
    assert len(ran) == 4
    assert "small_angle_pd  (my-controller 0.1.0)" in ran[0][1]
    tuned = work / "my_config" / "tuned" / "small_angle_pd.yaml"
    assert "budget_trials: 3" in tuned.read_text()
    report = (work / "my_comparison" / "comparison.md").read_text()
    assert "small_angle_pd: `tuned/small_angle_pd.yaml`" in report
    assert "flown one flight at a time, the law having no form over rows (small_angle_pd: small_angle_pd (position))" \
        in report
    # The suite's own environment never saw the tutorial's plug-in.
    from importlib import metadata
    assert not [e for e in metadata.entry_points(group="rfpid.controllers") if e.name == "small_angle_pd"]
