"""What every ``rfpid`` subcommand shares: exit statuses, the one-line-error parser, the checks of
arguments made before anything runs (output paths, domain id, runs of seeds), the flight summary.

It imports nothing of the CLI's own modules, so ``cli``, ``cli_bags``,
``cli_analyze`` and ``launcher`` all import it without a circle.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

from rfpid_bringup.ros_environment import VALID_DOMAIN_IDS
from rfpid_common.config_files import ConfigFileError
from rfpid_common.parameter_spec import SEED_MAX

EXIT_BAD_INPUT = 2
EXIT_FLIGHT_FAILED = 1


def check_output_path(path: Path, key: str, *, folder: bool) -> None:
    """Refuse, before anything runs, an output this command could not write (ConfigFileError
    naming ``key`` and the path): ``folder`` an output folder (it may exist as a folder), else a
    file to create (not an existing folder). What does not exist yet must be creatable: its
    nearest existing parent is a writable folder."""
    path = Path(path)
    if path.exists():
        if folder and not path.is_dir():
            raise ConfigFileError(f"{key}: {path}: is a file, not a folder")
        if not folder and path.is_dir():
            raise ConfigFileError(f"{key}: {path}: is a folder, not a file")
        if folder and not os.access(path, os.W_OK | os.X_OK):
            raise ConfigFileError(f"{key}: {path}: folder is not writable")
        return
    parent = nearest_existing(path.absolute().parent)
    if not parent.is_dir():
        raise ConfigFileError(f"{key}: {path}: cannot be created ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigFileError(f"{key}: {path}: cannot be created ({parent} is not writable)")


def nearest_existing(path: Path) -> Path:
    """``path``, or its nearest parent that exists."""
    path = Path(path).absolute()
    while not path.exists():
        path = path.parent
    return path


def check_room(path: Path, key: str, need_bytes: float, what: str) -> None:
    """Refuse, before anything runs, an output of about ``need_bytes`` that the file system of
    ``path`` has no room for (ConfigFileError naming ``key``, the need and the free space)."""
    free = shutil.disk_usage(nearest_existing(path)).free
    if need_bytes > free:
        raise ConfigFileError(f"{key}: {what} need about {need_bytes / 1e6:,.1f} MB in {path}, which has "
                              f"{free / 1e6:,.1f} MB free")


def check_domain_id(domain_id: int) -> None:
    """Refuse a ``--domain-id`` outside :data:`VALID_DOMAIN_IDS` (ConfigFileError naming it)."""
    if domain_id not in VALID_DOMAIN_IDS:
        runs, start = [], VALID_DOMAIN_IDS[0]
        for prev, cur in zip(VALID_DOMAIN_IDS, VALID_DOMAIN_IDS[1:] + (None,)):
            if cur != prev + 1:
                runs.append(f"{start}-{prev}")
                start = cur
        raise ConfigFileError(f"domain-id: {domain_id} is not a ROS_DOMAIN_ID that localhost discovery can use "
                              f"(valid: {', '.join(runs)})")


def check_seed_run(key: str, first: int, count: int, what: str) -> None:
    """Refuse seeds ``first`` … ``first + count - 1`` unless all lie in [0, SEED_MAX], the nodes'
    range (ConfigFileError naming ``key``); ``what`` says where the run of seeds comes from."""
    if first < 0:
        raise ConfigFileError(f"{key}: must be an integer in [0, 2^31) (got {first})")
    last = first + count - 1
    if last > SEED_MAX:
        raise ConfigFileError(f"{key}: {what} run to seed {last}, past 2^31 - 1 = {SEED_MAX} "
                              f"(seeds are integers in [0, 2^31); got {first})")


class Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line (its default), plus the usage hint."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def to_json(document, indent: int | None = None) -> str:
    """``json.dumps`` that refuses a NaN or an infinity (ValueError) instead of writing the
    ``NaN``/``Infinity`` that JSON does not have: summaries carry ``null`` for what a flight could
    not give (rfpid_experiments.flight_outcome), and this is the guard that they do."""
    return json.dumps(document, allow_nan=False, indent=indent)


def value_text(value, fmt: str, unit: str = "", missing: str = "—") -> str:
    """``value`` formatted, or ``missing`` for None (a metric the flight could not give)."""
    return missing if value is None else f"{value:{fmt}}{unit}"


def print_summary(summary: dict) -> None:
    print(f"case {summary['case']}, controller {summary['controller']}, seed {summary['seed']}: "
          f"{summary['sim_duration_s']:.2f} s simulated, status: {summary['status']}")
    if summary["status"] != "ok":
        return
    rx, ry, rz = summary["rmse_xyz_m"] or (None, None, None)
    rows = [
        ("reference path length", value_text(summary["reference_length_m"], ".3f", " m")),
        ("flown path length", value_text(summary["flown_length_m"], ".3f", " m")),
        ("length ratio (flown/ref)", value_text(summary["length_ratio"], ".4f",
                                                missing="— (the reference did not move)")),
        ("position RMSE 3-D", value_text(summary["rmse_m"], ".4f", " m")),
        ("position RMSE x / y / z", " / ".join(value_text(v, ".4f") for v in (rx, ry, rz)) + " m"),
        ("max position error", value_text(summary["max_error_m"], ".4f", " m")),
    ]
    for name, (lo, hi) in (summary["attitude_error_range_rad"] or {}).items():
        rows.append((f"{name} error range", f"[{lo:+.3f}, {hi:+.3f}] rad"))
    rows += [
        ("control effort (RMS rotor cmd - hover)", value_text(summary["control_effort_rms_radps"], ".2f", " rad/s")),
        ("time at saturation", value_text(summary["saturation_time_s"], ".3f", " s")),
    ]
    if summary.get("min_obstacle_distance_m") is not None:
        rows.append(("closest approach to an obstacle", f"{summary['min_obstacle_distance_m']:.3f} m"))
    width = max(len(n) for n, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")


def add_engine_arguments(p, default: str, why: str) -> None:
    """--engine and --dask of the headless experiments (compare, tune); ``why``: the reason for the
    default. Read them back with :func:`headless_engine`."""
    p.set_defaults(default_engine=default)
    p.add_argument("--engine", choices=("batch", "scalar"), default=None,
                   help=f"headless engine (default: {default}, {why}; batch with --dask): batch flies many flights at "
                        "once as arrays (rfpid_experiments.batch_engine), scalar flies each in a Python loop of its "
                        "own; both call the same kernels and give the same metrics, bit for bit")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="send the flights, in batches, to the Dask distributed scheduler at ADDRESS (e.g. "
                        "tcp://host:8786; workers started from the same installation, see docs/user_guide.md) "
                        "instead of this machine's cores")


def headless_engine(args) -> str:
    """The engine the arguments ask for; a one-line ConfigFileError for a combination that cannot fly."""
    if getattr(args, "graph", False):
        if args.dask is not None or args.engine is not None:
            raise ConfigFileError("engine: --graph flies through the node graph; --engine and --dask are for "
                                  "headless flights")
        return "graph"
    if args.dask is not None and args.engine == "scalar":
        raise ConfigFileError("dask: the cluster flies the batch engine; drop --engine scalar")
    return args.engine or ("batch" if args.dask is not None else args.default_engine)


#: ``--foxglove`` without a port: Foxglove's default WebSocket port.
FOXGLOVE_DEFAULT_PORT = 8765


def _foxglove_port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port in 0-65535 (0: any free port), got {port}")
    return port


def add_foxglove_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """``--foxglove [PORT]`` and ``--foxglove-host HOST`` (launch and replay)."""
    parser.add_argument("--foxglove", type=_foxglove_port, nargs="?", const=FOXGLOVE_DEFAULT_PORT, default=None,
                        metavar="PORT",
                        help=f"serve {what} to the Foxglove app over a WebSocket (foxglove-sdk) on PORT (default "
                             f"{FOXGLOVE_DEFAULT_PORT}; 0: any free port): every topic as it is, a 3-D scene per "
                             f"vehicle and named gain/error channels; open it in Foxglove with Open connection → "
                             f"Foxglove WebSocket, and the layout docs/foxglove_layout.json")
    parser.add_argument("--foxglove-host", default="127.0.0.1", metavar="HOST",
                        help="address the Foxglove server binds to (default 127.0.0.1, this machine only; 0.0.0.0 "
                             "lets another machine connect to ws://<this machine>:PORT)")


def check_foxglove_host(host: str) -> str:
    """Refuse a ``--foxglove-host`` that is not an address of this machine to bind to (one line)."""
    import socket

    try:
        socket.getaddrinfo(host, None)
    except (socket.gaierror, UnicodeError) as err:
        raise ConfigFileError(f"foxglove-host: {host!r} is not an address this machine can bind to ({err})") from None
    return host
