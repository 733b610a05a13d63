"""The workspace builds with colcon for `ros2 run`, and installs with pip into a venv."""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest
from repo_paths import REPO

pytestmark = pytest.mark.process

PACKAGES = tuple(sorted(p.name for p in (REPO / "src").iterdir() if (p / "package.xml").exists()))
COLCON = Path(sys.executable).with_name("colcon")


def console_scripts(pkg: str) -> list[str]:
    """Executable names declared in a package's setup.py."""
    namespace: dict = {}
    text = (REPO / "src" / pkg / "setup.py").read_text()
    start = text.index("CONSOLE_SCRIPTS = ")
    end = text.index("\n\n", start)
    exec(text[start:end], namespace)  # the literal list only
    return [entry.split("=")[0].strip() for entry in namespace["CONSOLE_SCRIPTS"]]


@pytest.fixture(scope="module")
def colcon_workspace(tmp_path_factory) -> Path:
    """A clean workspace holding a copy of this repository as a clone has it (the files git
    tracks plus new ones it does not ignore), built with ``colcon build``."""
    ws = tmp_path_factory.mktemp("ws")
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for name in filter(None, files):
        if (REPO / name).is_file():
            (ws / "src" / "rfpid" / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, ws / "src" / "rfpid" / name)
    proc = subprocess.run([str(COLCON), "build", "--event-handlers", "console_direct-"], cwd=ws,
                          capture_output=True, text=True, timeout=900, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return ws


@pytest.mark.slow
def test_colcon_build_puts_executables_where_ros2_run_looks(colcon_workspace):
    ws = colcon_workspace
    for pkg in PACKAGES:
        prefix = ws / "install" / pkg
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
        assert (prefix / "share" / pkg / "package.xml").exists()
        for exe in console_scripts(pkg):
            assert os.access(prefix / "lib" / pkg / exe, os.X_OK), f"{pkg}/{exe} not in lib/{pkg}"
    share = ws / "install" / "rfpid_bringup" / "share" / "rfpid_bringup"
    assert (share / "config" / "uav.yaml").exists()
    assert (share / "launch" / "rfpid.launch.py").exists()


def sourced(ws: Path, command: str, cwd: Path, env: dict | None = None, timeout: float = 300):
    """``command`` in bash after ``source install/setup.sh`` (what a user types), run in ``cwd``
    (outside the source tree), with no RFPID_CONFIG_DIR."""
    env = {k: v for k, v in (env or os.environ).items() if k not in ("RFPID_CONFIG_DIR", "PYTHONPATH")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # the venv's python3
    script = f". {ws / 'install' / 'setup.sh'} && {command}"
    return subprocess.Popen(["bash", "-c", script], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_installed_workspace_runs_from_install_with_its_installed_config(colcon_workspace, tmp_path):
    ws = colcon_workspace
    install = ws / "install"
    where = sourced(ws, "python3 -c 'import rfpid_common, rfpid_experiments;"
                        "from rfpid_common.config_files import default_config_dir;"
                        "print(rfpid_common.__file__); print(rfpid_experiments.__file__); print(default_config_dir())'",
                    tmp_path)
    out, err = where.communicate(timeout=60)
    assert where.returncode == 0, err
    common, experiments, config = out.split()
    assert Path(common).is_relative_to(install) and Path(experiments).is_relative_to(install)
    assert Path(config) == install / "rfpid_bringup" / "share" / "rfpid_bringup" / "config"
    run = sourced(ws, "rfpid run --case figure8 --controller rfpid --duration 2 --json", tmp_path)
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, err
    assert json.loads(out)["status"] == "ok"


@pytest.mark.slow
def test_each_node_alone_from_install_reads_the_installed_config(colcon_workspace, tmp_path, ros_env):
    """Started with only ``--ros-args --params-file <installed file>``, outside the source tree:
    each node comes up and ends cleanly on SIGINT; the position loop and the trajectory node
    read their rule and obstacle files from the installed config (a damaged installed copy is
    refused, naming it)."""
    ws = colcon_workspace
    config = ws / "install" / "rfpid_bringup" / "share" / "rfpid_bringup" / "config"
    files = " ".join(f"--params-file {config / f}"
                     for f in ("uav.yaml", "timing.yaml", "controller.yaml", "routes.yaml"))
    nodes = {"rfpid_sim": ["rfpid_plant"], "rfpid_control": ["rfpid_position_loop", "rfpid_attitude_loop"],
             "rfpid_trajectory": ["rfpid_trajectory"]}
    for pkg, executables in nodes.items():
        for exe in executables:
            proc = sourced(ws, f"exec {ws / 'install' / pkg / 'lib' / pkg / exe} --ros-args {files}", tmp_path, ros_env)
            lines = []   # stderr, read as it comes: the node says when it is up
            reader = threading.Thread(target=lambda: lines.extend(iter(proc.stderr.readline, "")), daemon=True)
            reader.start()
            deadline = time.monotonic() + 60.0
            while not any(" up: " in line for line in lines) and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert proc.poll() is None and any(" up: " in line for line in lines), f"{exe}: {''.join(lines)[-2000:]}"
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
            reader.join(10)
            err = "".join(lines)
            assert proc.returncode == 0 and "Traceback" not in err, f"{exe}: {err[-2000:]}"
    damaged = {"fuzzy_rules.yaml": ("rfpid_control", "rfpid_position_loop", "-p controller:=fpid"),
               "urban_obstacles.yaml": ("rfpid_trajectory", "rfpid_trajectory", "-p case:=urban")}
    for name, (pkg, exe, extra) in damaged.items():
        original = (config / name).read_text()
        (config / name).write_text("{ not yaml")
        try:
            proc = sourced(ws, f"exec {ws / 'install' / pkg / 'lib' / pkg / exe} --ros-args {files} {extra}",
                           tmp_path, ros_env)
            out, err = proc.communicate(timeout=60)
        finally:
            (config / name).write_text(original)
        assert proc.returncode == 2, f"{exe}: {err[-2000:]}"
        assert str(config / name) in err and "Traceback" not in err


@pytest.mark.slow
def test_pip_wheels_carry_console_scripts_package_index_and_config(tmp_path):
    for pkg in PACKAGES:
        proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                               "-q", "-w", str(tmp_path), str(REPO / "src" / pkg)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        wheel = next(tmp_path.glob(f"{pkg}-*.whl"))
        names = zipfile.ZipFile(wheel).namelist()
        assert any(n.endswith(f"share/ament_index/resource_index/packages/{pkg}") for n in names)
        entry_points = [n for n in names if n.endswith("entry_points.txt")]
        text = zipfile.ZipFile(wheel).read(entry_points[0]).decode() if entry_points else ""
        for exe in console_scripts(pkg):
            assert f"{exe} =" in text or f"{exe}=" in text
        if pkg == "rfpid_bringup":
            assert any(n.endswith("share/rfpid_bringup/config/uav.yaml") for n in names)


def test_this_environment_has_the_rfpid_command():
    """The venv the README builds: `rfpid` is a console script beside its python."""
    exe = Path(sys.executable).with_name("rfpid")
    proc = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "run" in proc.stdout
