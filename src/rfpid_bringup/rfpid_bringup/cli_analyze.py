"""``rfpid analyze``: metrics, figures and a Markdown report from recorded flights.

Wiring into :mod:`rfpid_bringup.cli`: call :func:`add_parsers` with the
subparsers object in ``build_parser`` and register ``COMMANDS["analyze"] =
cmd_analyze`` (the parser also sets ``handler=cmd_analyze``). The handler
returns the exit code; bad input raises
:class:`~rfpid_common.config_files.ConfigFileError`, which ``cli.main``
prints as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rfpid_bringup.cli_support import to_json, value_text
from rfpid_common.config_files import ConfigFileError

DESCRIPTION = """\
Analyse recorded flights (MCAP files written by `rfpid launch`/the recorder, or rosbag2 bag
folders holding one .mcap) from the recordings alone: the metrics of `rfpid run` (reference and
flown path length and their ratio, the paper's Table 3; position RMSE per axis and 3-D; maximum
error; attitude error ranges; control effort; time at saturation), plus Euler-angle error ranges
over t <= 2 s and after (as in the paper's Figs. 10 and 13), per-axis settling time and overshoot,
and the final adaptive state (gains, fuzzy outputs, RBF Jacobian) when recorded.

Writes into the output folder: report.md (per case: a table of every controller, mean +- 95 %
confidence interval over seeds when several runs share case and controller, the paper's Table 3
beside ours as flown/reference ratios, and the figures), analysis.json (every number), and PNG
figures per case: <case>_routes.png (3-D and top view, Figs. 8/11/14), <case>_axes.png (x, y, z
against time, Figs. 9/12/15), <case>_euler_error.png (Figs. 10/13), <case>_gains.png and, for
RFPID recordings, <case>_rbf.png.

Exit status: 0 done, 2 bad input (a file that is missing, not MCAP, truncated, or lacks the
rfpid metadata keys or the topics odom, reference, attitude_setpoint, thrust_setpoint,
rotor_command)."""


def add_parsers(subparsers) -> argparse.ArgumentParser:
    """Register ``analyze`` on ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    p = subparsers.add_parser(
        "analyze", help="metrics, figures and a report from recorded flights (MCAP)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+", type=Path, metavar="RUN.mcap",
                   help="recorded flight(s); several cases and controllers may be mixed")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: results/analysis-<YYYYmmdd-HHMMSS> in the current folder)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (the per-run metrics, aggregates and written files) "
                        "instead of a readable table")
    p.add_argument("--namespace", default=None, metavar="NS",
                   help="vehicle namespace of the topics, e.g. uav1 for /uav1/odom "
                        "(default: the one namespace that has an odom topic)")
    p.set_defaults(handler=cmd_analyze)
    return p


def _default_out() -> Path:
    base = Path("results") / f"analysis-{time.strftime('%Y%m%d-%H%M%S')}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def _print_table(analyses: list[dict], files: dict) -> None:
    header = ("case", "controller", "seed", "status", "ratio", "RMSE [m]", "max err [m]", "effort [rad/s]",
              "sat. [s]", "file")
    rows = [(a["case"], a["controller"], str(a["seed"]), a["status"], value_text(a["length_ratio"], ".4f"),
             value_text(a["rmse_m"], ".4f"), value_text(a["max_error_m"], ".4f"),
             value_text(a["control_effort_rms_radps"], ".2f"),
             value_text(a["saturation_time_s"], ".3f"), Path(a["file"]).name) for a in analyses]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    for line in (header, tuple("-" * w for w in widths), *rows):
        print("  ".join(cell.ljust(w) if i in (0, 1, 3, 9) else cell.rjust(w)
                        for i, (cell, w) in enumerate(zip(line, widths))).rstrip())
    print(f"\nreport: {files['report']}\nnumbers: {files['json']}\nfigures: {len(files['figures'])} PNG in "
          f"{Path(files['report']).parent}")


def cmd_analyze(args) -> int:
    from rfpid_experiments.analysis_report import aggregate, jsonable, write_report
    from rfpid_experiments.run_analysis import analyze, load_flight

    paths = list(args.recordings)
    progress = len(paths) > 1
    flights, analyses = [], []
    for i, path in enumerate(paths, 1):
        if progress:
            print(f"[{i}/{len(paths)}] reading {path}", file=sys.stderr, flush=True)
        flight = load_flight(path, args.namespace)
        flights.append(flight)
        analyses.append(analyze(flight))
    out = args.out if args.out is not None else _default_out()
    if out.exists() and not out.is_dir():
        raise ConfigFileError(f"{out}: --out must be a folder, and this is a file")
    if progress:
        print(f"writing figures and report into {out}", file=sys.stderr, flush=True)
    files = write_report(flights, out, analyses)
    if args.json:
        print(to_json(jsonable({"runs": analyses, "aggregates": aggregate(analyses),
                                    "report": str(files["report"]), "analysis_json": str(files["json"]),
                                    "figures": [str(p) for p in files["figures"]]})))
    else:
        _print_table(analyses, files)
    return 0


__all__ = ["add_parsers", "cmd_analyze"]
