"""``rfpid controllers``: the controller plug-ins installed here (rfpid_control.controller_plugins).

Wiring into :mod:`rfpid_bringup.cli`: call :func:`add_parsers` with the subparsers; the command
runs :func:`cmd_controllers`.
"""

from __future__ import annotations

import argparse
import json

from rfpid_control.controller_plugins import API_VERSION, ENTRY_POINT_GROUP, LOOPS, installed


def add_parsers(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "controllers", help="list the installed controller plug-ins",
        description=f"List the control laws installed in this environment: every entry of the Python entry-point "
                    f"group {ENTRY_POINT_GROUP} (interface version {API_VERSION}; ours, cascade and se3, are "
                    f"registered the same way), with the distribution and version that provide it, the loops it "
                    f"has a law for, its parameters and telemetry, and whether the batch engine flies it over "
                    f"rows. A plug-in that cannot be loaded is listed with the reason. The `law` parameter of the "
                    f"position and attitude loops names one; `--controller NAME` flies a plug-in that "
                    f"config/variants.yaml does not name. docs/writing_a_controller.md shows how to write one.")
    p.add_argument("--json", action="store_true", help="one JSON object per plug-in instead of the table")
    return p


def describe() -> list[dict]:
    """One dict per installed plug-in, by name."""
    out = []
    for name, entry in installed().items():
        item = {"name": name, "origin": entry.origin, "version": entry.version, "error": entry.error}
        if entry.plugin is not None:
            item["description"] = entry.plugin.description
            item["loops"] = {}
            for loop in LOOPS:
                law = entry.plugin.law(loop)
                if law is not None:
                    item["loops"][loop] = {"parameters": [s.name for s in law.specs], "telemetry": list(law.telemetry),
                                           "gain_sources": list(law.gain_sources), "batch": law.batch is not None,
                                           "description": law.description}
        out.append(item)
    return out


def cmd_controllers(args) -> int:
    items = describe()
    if args.json:
        for item in items:
            print(json.dumps(item))
        return 0
    for item in items:
        print(f"{item['name']}  ({item['origin']} {item['version']})")
        if item["error"]:
            print(f"    cannot be used: {item['error']}")
            continue
        if item["description"]:
            print(f"    {item['description']}")
        for loop, law in item["loops"].items():
            engine = "batch engine over rows" if law["batch"] else "one flight at a time"
            print(f"    {loop} law: {law['description'] or '-'}; gain sources {', '.join(law['gain_sources'])}; "
                  f"{engine}")
            if law["parameters"]:
                print(f"      parameters: {', '.join(law['parameters'])}")
            if law["telemetry"]:
                print(f"      telemetry: {', '.join(law['telemetry'])}")
    return 0


__all__ = ["add_parsers", "cmd_controllers", "describe"]
