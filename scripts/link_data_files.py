"""Link each package's data files into the virtual environment, as colcon's --symlink-install does.

``scripts/setup_venv.sh --dev`` installs the packages editable, which installs no data files; this
links every file of each ``setup.py``'s ``data_files`` (the ament index markers, ``package.xml``,
the launch file) into the prefix, one symbolic link per file, so that the ament index and
``share/rfpid_bringup/launch`` hold what a build would install and edits show through at once.
The parameter files are copied instead: the commands of an editable install read the checkout's
``config/`` itself (rfpid_common.config_files), and the copy in ``share/rfpid_bringup/config`` is
the configuration as set up, against which ``rfpid run`` names a value a user changed that a
tuned file replaces. ``--remove`` deletes the links an earlier run made (every link under
``share/`` that points into this checkout), so that no install writes through them.

    python scripts/link_data_files.py PREFIX [--remove]
"""

from __future__ import annotations

import os
import shutil
import sys
from distutils.core import run_setup
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("rfpid_common", "rfpid_sim", "rfpid_control", "rfpid_trajectory", "rfpid_recording", "rfpid_experiments",
            "rfpid_bringup")


def remove_links(prefix: Path) -> int:
    removed = 0
    for path in (prefix / "share").rglob("*"):
        if path.is_symlink() and Path(os.readlink(path)).is_relative_to(REPO):
            path.unlink()
            removed += 1
    return removed


def link(prefix: Path) -> int:
    made = 0
    cwd = os.getcwd()
    for package in PACKAGES:
        folder = REPO / "src" / package
        try:
            dist = run_setup(str(folder / "setup.py"), stop_after="init")
        finally:
            os.chdir(cwd)   # the setup scripts chdir to their folder
        for destination, files in dist.data_files:
            for name in files:
                source = (folder / name).resolve()
                target = prefix / destination / source.name
                target.parent.mkdir(parents=True, exist_ok=True)
                if target.is_symlink() or target.exists():
                    target.unlink()
                if Path(destination).parts[:3] == ("share", "rfpid_bringup", "config"):
                    shutil.copyfile(source, target)
                else:
                    target.symlink_to(source)
                made += 1
    return made


def main(argv: list[str]) -> int:
    if not argv or argv[0].startswith("-"):
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    prefix = Path(argv[0]).resolve()
    if "--remove" in argv[1:]:
        remove_links(prefix)
    else:
        print(f"[setup] linked (config: copied) {link(prefix)} data files into {prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
