"""The workspace builds with colcon for `ros2 run`, and installs with pip into a venv."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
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


def test_colcon_build_puts_executables_where_ros2_run_looks(tmp_path):
    ws = tmp_path / "ws"
    shutil.copytree(REPO / "src", ws / "src")
    shutil.copytree(REPO / "config", ws / "config")
    shutil.copy(REPO / "colcon.meta", ws / "colcon.meta")
    proc = subprocess.run([str(COLCON), "build", "--event-handlers", "console_direct-"], cwd=ws,
                          capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for pkg in PACKAGES:
        prefix = ws / "install" / pkg
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
        assert (prefix / "share" / pkg / "package.xml").exists()
        for exe in console_scripts(pkg):
            assert os.access(prefix / "lib" / pkg / exe, os.X_OK), f"{pkg}/{exe} not in lib/{pkg}"
    assert (ws / "install" / "rfpid_bringup" / "share" / "rfpid_bringup" / "config" / "uav.yaml").exists()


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
