"""``rfpid config``: which configuration folder the commands read, and why (rfpid_common.config_files).

Wiring into :mod:`rfpid_bringup.cli`: call :func:`add_parsers` with the subparsers; the command
runs :func:`cmd_config`.
"""

from __future__ import annotations

import argparse
import json

from rfpid_common.config_files import config_dir_candidates, installed_copy


def add_parsers(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "config", help="print the configuration folder in use",
        description="Print the configuration folder that `rfpid run`, `compare`, `launch` and `tune` read when "
                    "--config-dir is not given, why that one (in order: $RFPID_CONFIG_DIR, the ament index of a "
                    "sourced ROS 2 install, the source checkout of an editable install, the copy installed into "
                    "the virtual environment), whether edits there last (an installed copy is replaced by the "
                    "next scripts/setup_venv.sh), and the tuned files it holds.")
    p.add_argument("--json", action="store_true", help="one JSON object instead of the lines")
    return p


def describe() -> dict:
    """The folder in use, why, whether setup replaces it, its tuned files, and the places passed over."""
    (folder, why), *others = config_dir_candidates()
    tuned = folder / "tuned"
    return {"config_dir": str(folder), "why": why, "exists": folder.is_dir(), "installed_copy": installed_copy(folder),
            "tuned": sorted(p.name for p in tuned.glob("*.yaml")) if tuned.is_dir() else [],
            "passed_over": [{"config_dir": str(p), "why": w} for p, w in others if p != folder]}


def cmd_config(args) -> int:
    item = describe()
    if args.json:
        print(json.dumps(item))
        return 0
    print(f"configuration folder: {item['config_dir']}")
    print(f"  from {item['why']}" + ("" if item["exists"] else "; it does not exist"))
    if item["installed_copy"]:
        print("  an installed copy: the next scripts/setup_venv.sh replaces it; edit the repository's config/ and "
              "re-run setup, or use scripts/setup_venv.sh --dev (editable), or pass --config-dir")
    print(f"  tuned files: {', '.join(item['tuned']) or 'none'}")
    for other in item["passed_over"]:
        print(f"  passed over: {other['config_dir']} ({other['why']})")
    return 0


__all__ = ["add_parsers", "cmd_config", "describe"]
