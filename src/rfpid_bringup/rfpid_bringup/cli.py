"""The ``rfpid`` command.

Subcommands print ``--help``; errors in input are one line on stderr with exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from rfpid_bringup.cli_support import (
    EXIT_BAD_INPUT,
    EXIT_FLIGHT_FAILED,
    Parser,
    add_engine_arguments,
    add_foxglove_arguments,
    check_output_path,
    check_room,
    check_seed_run,
    headless_engine,
    print_summary,
    to_json,
)
from rfpid_bringup.process_supervisor import Terminated
from rfpid_common.config_files import ConfigFileError, default_config_dir


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config-dir", type=Path, default=None,
                   help="folder holding uav.yaml, timing.yaml, controller.yaml, routes.yaml "
                        "(default: $RFPID_CONFIG_DIR, else the installed share/rfpid_bringup/config)")


def _variant_names() -> str:
    """The variants of the installed config/variants.yaml, for --help (empty if it is unreadable)."""
    try:
        from rfpid_experiments.variants import load_variants, plugin_names

        plugins = plugin_names(default_config_dir())
        return ", ".join(load_variants(default_config_dir())) + (f"; plug-ins: {', '.join(plugins)}" if plugins else "")
    except ConfigFileError:
        return "see config/variants.yaml"


def _scenario_names() -> str:
    """The scenarios of the installed config/scenarios/, for --help."""
    from rfpid_experiments.scenarios import available

    return ", ".join(available(default_config_dir())) or "none"


def _vehicles(text: str) -> int:
    """``--vehicles``: an integer within the launcher's ``VEHICLES`` bounds (what this machine can
    run is checked by the launcher, which knows whether the flight is in real time)."""
    from rfpid_bringup.vehicle_capacity import check_vehicles_bounds
    from rfpid_common.parameter_spec import ConfigError

    try:
        return check_vehicles_bounds(int(text))
    except (ValueError, ConfigError) as err:
        raise argparse.ArgumentTypeError(str(err) if isinstance(err, ConfigError)
                                         else f"not an integer: {text!r}") from None


def _names(text: str) -> list[str]:
    """``a,b`` or ``a`` (an argument of a space- or comma-separated list)."""
    return [name for name in text.split(",") if name]


def _flat(lists: list[list[str]]) -> list[str]:
    return list(dict.fromkeys(name for names in lists for name in names))


def _add_flight(p: argparse.ArgumentParser) -> None:
    """The arguments of one flight, shared by ``run`` and ``launch``."""
    from rfpid_trajectory.routes import CASES

    p.add_argument("--case", required=True, choices=CASES,
                   help="reference route: figure-8 eq. (28), saddle eq. (29), urban (planned around obstacles), "
                        "a training route of `rfpid tune` (train_*), or waypoints (your own points: "
                        "config/waypoints.yaml, the trajectory parameter waypoints.file)")
    p.add_argument("--controller", default="pid", metavar="NAME",
                   help=f"controller variant of config/variants.yaml, flown with its tuned parameters when "
                        f"config/tuned/ has them (default: pid; installed: {_variant_names()})")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the disturbance (the random air-drag sequence; default: 0); same seed, same "
                        "disturbance (rfpid launch --vehicles N: vehicle i gets seed + i)")
    p.add_argument("--init-seed", type=int, default=None, metavar="S",
                   help="seed of the controller's initialisation (the RBF networks' initial centres; default: --seed)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="flight time in sim seconds (default: the route's own length, take-off and stop included)")
    p.add_argument("--scenario", default="nominal", metavar="NAME",
                   help=f"disturbances of config/scenarios/NAME.yaml the plant flies: wind, gusts, payload, rotor "
                        f"fault, odometry noise and latency (default: nominal, the paper's drag only; installed: "
                        f"{_scenario_names()})")
    p.add_argument("--waypoints", type=Path, default=None, metavar="FILE",
                   help="with --case waypoints: the waypoint file to fly (format: config/waypoints.yaml)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="rfpid",
        description="Quadrotor route tracking with cascade PID, fuzzy PID (FPID) and RBF-fuzzy PID (RFPID), "
                    "after 'Research on Route Tracking Controller of Quadrotor UAV Based on Fuzzy Logic and "
                    "RBF Neural Network'.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    _add_run_parser(sub)
    _add_compare_parser(sub)
    _add_launch_parser(sub)
    from rfpid_bringup import cli_analyze, cli_bags, cli_config, cli_controllers, cli_tune

    cli_tune.add_parsers(sub)
    cli_analyze.add_parsers(sub)
    cli_controllers.add_parsers(sub)
    cli_config.add_parsers(sub)
    cli_bags.add_parsers(sub)
    return parser




def _add_run_parser(sub) -> None:
    run = sub.add_parser(
        "run", help="fly one route headless (no DDS) and print its metrics",
        description="Fly one route in the simulator in this process, without ROS 2 communication, and print "
                    "the flight's metrics: reference and flown path length and their ratio (the paper's "
                    "Table 3), position RMSE per axis and 3-D, maximum error, attitude error ranges, control "
                    "effort and time at saturation. Exit status: 0 flight ok, 1 flight failed (status says "
                    "why), 2 bad input.")
    _add_flight(run)
    run.add_argument("--json", action="store_true",
                     help="print one JSON object on stdout instead of a readable summary")
    _add_common(run)


def _add_compare_parser(sub) -> None:
    from rfpid_trajectory.routes import TEST_CASES

    cmp_ = sub.add_parser(
        "compare", help="fly controllers x routes x seeds and write the comparison report",
        description="The paper's experiment, headless on every core (or through the node graph with --graph): "
                    "every controller variant flies every route with the same seeds, so the comparison is "
                    "paired. Variants fly their tuned parameters (config/tuned/, from `rfpid tune` on the "
                    "training routes) and the report says which. Writes comparison.md (Table 3 beside the "
                    "paper's, tracking metrics as mean +- 95% interval over seeds, paired comparisons with "
                    "Wilcoxon signed-rank p-values, Holm-corrected, and effect sizes) and comparison.json "
                    "(every flight's metrics) to the output folder, and prints the Markdown; flights.jsonl there "
                    "gets each flight's summary as it finishes, so a run killed on the way keeps them. Exit "
                    "status: 0, 2 bad input; Ctrl-C 130, SIGTERM 143, SIGHUP 129, each after the flights that "
                    "finished are written.")
    cmp_.add_argument("--controllers", nargs="+", type=_names, default=[["pid", "fpid", "rfpid"]], metavar="NAME",
                      help=f"controller variants (default: pid fpid rfpid; installed: {_variant_names()})")
    cmp_.add_argument("--cases", nargs="+", type=_names, default=[list(TEST_CASES)], metavar="CASE",
                      help=f"routes (default: the test routes {' '.join(TEST_CASES)})")
    cmp_.add_argument("--scenarios", nargs="+", type=_names, default=[["nominal"]], metavar="NAME",
                      help="scenarios of config/scenarios/ to fly every controller and route in, or 'all'; with more "
                           "than nominal the report adds the scenario x controller table, its figure and a verdict "
                           "per scenario (default: nominal; installed: " + _scenario_names() + ")")
    cmp_.add_argument("--seeds", type=int, default=30, metavar="N",
                      help="paired seeds per controller and route (default: 30)")
    cmp_.add_argument("--vary", choices=("both", "disturbance", "init"), default="both",
                      help="which random stream the seeds vary: both (default), only the disturbance (controller "
                           "initialisation fixed at --first-seed), or only the controller initialisation")
    cmp_.add_argument("--first-seed", type=int, default=0, metavar="S", help="seeds are S, S+1, ... (default: 0)")
    cmp_.add_argument("--duration", type=float, default=None, metavar="S",
                      help="flight time in sim seconds (default: each route's own)")
    cmp_.add_argument("--workers", type=int, default=None, metavar="N",
                      help="parallel worker processes (default: one per core)")
    add_engine_arguments(cmp_, "batch", "about 6x faster here: 21 s against 2 min for the default grid's 270 "
                                        "flights on 2 cores")
    cmp_.add_argument("--out", type=Path, default=None, metavar="DIR",
                      help="output folder (default: results/compare-<UTC time>)")
    cmp_.add_argument("--graph", action="store_true",
                      help="fly every run through the launched ROS 2 node graph (one after the other), record each "
                           "to <out>/runs/*.mcap and add the analysis report with figures in <out>/analysis/")
    _add_graph_processes(cmp_)
    cmp_.add_argument("--json", action="store_true", help="print the JSON document instead of the Markdown")
    _add_common(cmp_)


def _add_launch_parser(sub) -> None:
    launch = sub.add_parser(
        "launch", help="fly one route through the ROS 2 node graph",
        description="Bring up the plant, trajectory, position-loop and attitude-loop nodes (composed in this "
                    "process under one executor, the default, or with --processes each in a process of its own) "
                    "in an isolated ROS_DOMAIN_ID with localhost-only discovery, fly the route in lockstep sim "
                    "time (or paced to the wall clock with --real-time), print the same metrics as `rfpid run`, "
                    "and tear the graph down. If a node dies (or, composed, raises), name it and exit 1. Node "
                    "logs go to runs/logs/<time>/ (or --log-dir). Exit status: 0 every vehicle ok, 1 a flight "
                    "failed or a node died, 2 bad input; Ctrl-C 130, SIGTERM 143, SIGHUP 129, each after the "
                    "graph is torn down and the recording closed.")
    _add_flight(launch)
    _add_graph_processes(launch)
    launch.add_argument("--real-time", action="store_true",
                        help="pace the plant to the wall clock; reports loop-period jitter and deadline misses")
    launch.add_argument("--vehicles", type=_vehicles, default=1, metavar="N",
                        help="fly N vehicles in one graph under namespaces /uav1 ... /uavN (4 nodes each; "
                             "at most what this machine can run: 4 a CPU in lockstep, fewer in real time, and 29 "
                             "in any case; more is refused before anything starts)")
    from rfpid_bringup.graph_description import DEFAULT_START_SPACING_M, MAX_START_SPACING_M

    launch.add_argument("--start-spacing", type=float, default=DEFAULT_START_SPACING_M, metavar="M",
                        help=f"with --vehicles N: the vehicles start on a grid on the ground, M metres apart (0 to "
                             f"{MAX_START_SPACING_M:g}; default: {DEFAULT_START_SPACING_M:g}): /uav1 at the origin of "
                             f"map, the next ones along x, a new row (along y) every --start-columns vehicles; each "
                             f"flies the route in its own odom frame (uavN/odom), whose place in map its plant "
                             f"publishes on /uavN/odom_origin")
    launch.add_argument("--start-columns", type=int, default=None, metavar="C",
                        help="vehicles per row of the start grid, 1 to N (default: the square root of N, rounded up; "
                             "N for one row along x, 1 for one column along y)")
    launch.add_argument("--domain-id", type=int, default=None, metavar="ID", help="ROS_DOMAIN_ID (default: a free one)")
    launch.add_argument("--no-localhost-only", dest="localhost_only", action="store_false",
                        help="let discovery leave this machine (default: localhost only)")
    launch.add_argument("--log-dir", type=Path, default=None, metavar="DIR",
                        help="node logs (default: runs/logs/<UTC time>)")
    launch.add_argument("--record", type=Path, default=None, metavar="PATH",
                        help="MCAP file for the recording (default: "
                             "runs/<UTC time>_<case>_<controller>_seed<N>.mcap)")
    launch.add_argument("--no-record", dest="no_record", action="store_true", help="do not record the run")
    launch.add_argument("--json", action="store_true",
                        help="print one JSON object (per vehicle: {\"vehicles\": [...]})")
    add_foxglove_arguments(launch, "the flight live")
    _add_common(launch)


def _add_graph_processes(parser) -> None:
    """``--composed`` (default) / ``--processes``: how the graph's nodes are brought up."""
    how = parser.add_mutually_exclusive_group()
    how.add_argument("--composed", dest="composed", action="store_true", default=True,
                     help="the graph's nodes in the launcher's process under one executor, the recorder in its own "
                          "(default: about twice the lockstep speed of --processes, see bench/bench_graph.py)")
    how.add_argument("--processes", dest="composed", action="store_false",
                     help="each node in a process of its own, as `ros2 launch` starts them")


def _waypoint_overrides(args) -> dict | None:
    """``--waypoints FILE`` as the trajectory parameter it sets (only with ``--case waypoints``)."""
    if args.waypoints is None:
        return None
    if args.case != "waypoints":
        raise ConfigFileError(f"waypoints: --waypoints FILE flies with --case waypoints (got --case {args.case})")
    return {"trajectory.waypoints.file": str(args.waypoints.resolve())}


def cmd_run(args) -> int:
    from rfpid_experiments.flight_setup import replaced_note
    from rfpid_experiments.flights import fly

    flight = fly(args.case, args.controller, args.seed, init_seed=args.init_seed, duration_s=args.duration,
                 config_dir=args.config_dir, scenario=args.scenario, overrides=_waypoint_overrides(args))
    note = replaced_note(flight.replaced)
    if note:
        print(f"rfpid run: {note}", file=sys.stderr)
    if args.json:
        print(to_json(flight.summary))
    else:
        print_summary(flight.summary)
    return 0 if flight.status == "ok" else EXIT_FLIGHT_FAILED


#: What a compare writes, measured: a headless flight's summary in flights.jsonl and comparison.json
#: (about 2 KB; counted twice over), a graph flight's recording (about 120 KB per sim second) and
#: its figures and logs (about 1 MB).
RESULT_BYTES_PER_FLIGHT = 4_000
RECORDING_BYTES_PER_SIM_S = 150_000
GRAPH_BYTES_PER_FLIGHT = 1_000_000

#: The most flights one ``rfpid compare`` flies, headless and through the graph. Its results are
#: held for the paired statistics (~3 KB a flight), and at the batch engine's ~40 ms per figure-8
#: flight on 2 cores (a recorded graph flight: ~13 s) these grids take about an hour (or 4 hours):
#: a larger experiment is run in parts with --first-seed.
MAX_COMPARE_FLIGHTS = {"headless": 100_000, "graph": 1_000}


def compare_specs(args, config_dir: Path) -> list:
    """The flights of a comparison: scenarios x cases x seeds x controllers, the seeds varying the
    ``--vary`` stream; a grid larger than :data:`MAX_COMPARE_FLIGHTS` is refused before it is built."""
    from rfpid_experiments import scenarios
    from rfpid_experiments.flights import FlightSpec
    from rfpid_trajectory.routes import CASES

    cases, controllers = _flat(args.cases), _flat(args.controllers)
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise ConfigFileError(f"cases: unknown case {unknown[0]!r} (expected one of {', '.join(CASES)})")
    flown = scenarios.parse_list(",".join(_flat(args.scenarios)), config_dir)
    mode = "graph" if args.graph else "headless"
    per_seed = len(flown) * len(cases) * len(controllers)
    if per_seed * args.seeds > MAX_COMPARE_FLIGHTS[mode]:
        most = max(1, MAX_COMPARE_FLIGHTS[mode] // per_seed)
        raise ConfigFileError(
            f"seeds: {args.seeds} seeds make {per_seed * args.seeds:,} flights ({len(flown)} scenario(s) x "
            f"{len(cases)} case(s) x {len(controllers)} controller(s) x {args.seeds} seeds), more than the "
            f"{MAX_COMPARE_FLIGHTS[mode]:,} one {mode} compare flies; run at most --seeds {most} at a time "
            f"(--first-seed S for the next part)")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    pairs = {"both": [(s, s) for s in seeds], "disturbance": [(s, args.first_seed) for s in seeds],
             "init": [(args.first_seed, s) for s in seeds]}[args.vary]
    return [FlightSpec(case, ctrl, seed, init_seed, args.duration, {}, str(config_dir), scenario=scenario)
            for scenario in flown for case in cases for seed, init_seed in pairs for ctrl in controllers]


def cmd_compare(args) -> int:
    from rfpid_experiments.flight_setup import load_run_setup

    if args.seeds < 1:
        raise ConfigFileError(f"seeds: must be at least 1 (got {args.seeds})")
    if args.workers is not None and args.workers < 1:
        raise ConfigFileError(f"workers: must be at least 1 (got {args.workers})")
    engine = headless_engine(args)
    check_seed_run("first-seed", args.first_seed, args.seeds,
                   f"--first-seed {args.first_seed} and --seeds {args.seeds}")
    out = args.out or Path("results") / time.strftime("compare-%Y%m%dT%H%M%SZ", time.gmtime())
    check_output_path(out, "out", folder=True)
    config_dir = Path(args.config_dir or default_config_dir())
    specs = compare_specs(args, config_dir)
    setups = {}
    for spec in specs:  # validate every configuration before starting anything
        if (spec.case, spec.controller, spec.scenario) not in setups:
            setups[spec.case, spec.controller, spec.scenario] = load_run_setup(
                config_dir, spec.case, spec.controller, spec.seed, spec.duration_s, init_seed=spec.init_seed,
                scenario=spec.scenario)
    from rfpid_experiments.flight_setup import replaced_note

    need = len(specs) * RESULT_BYTES_PER_FLIGHT
    if args.graph:
        need += sum(GRAPH_BYTES_PER_FLIGHT + RECORDING_BYTES_PER_SIM_S * setups[s.case, s.controller, s.scenario]
                    .duration_s for s in specs)
    check_room(out, "out", need, f"the results of {len(specs):,} flights")
    note = replaced_note(entry for setup in setups.values() for entry in setup.replaced)
    if note:
        print(f"rfpid compare: {note}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    show = sys.stderr.isatty() or "RFPID_PROGRESS" in os.environ
    with _StopSignals() as stop:
        return _compare(args, engine, specs, setups, out, config_dir, show, stop)


class _StopSignals:
    """SIGTERM and SIGHUP stop a compare as Ctrl-C does: at once, the flights that finished are
    written, and the exit status is the signal's (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __enter__(self) -> "_StopSignals":
        import threading

        self.signum = signal.SIGINT
        self._saved = {}
        if threading.current_thread() is threading.main_thread():
            self._saved = {sig: signal.getsignal(sig) for sig in self.SIGNALS}
            for sig in (signal.SIGTERM, signal.SIGHUP):
                signal.signal(sig, self._raise)
        return self

    def _raise(self, signum, frame) -> None:
        self.signum = signum
        raise KeyboardInterrupt

    def hold(self) -> None:
        """From here on the finished flights are written whatever signal follows."""
        if self._saved:
            for sig in self.SIGNALS:
                signal.signal(sig, signal.SIG_IGN)

    @property
    def code(self) -> int:
        return 130 if self.signum == signal.SIGINT else 128 + self.signum

    @property
    def words(self) -> str:
        return "interrupted" if self.signum == signal.SIGINT else f"stopped by {signal.Signals(self.signum).name}"

    def __exit__(self, *exc) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def _compare(args, engine: str, specs: list, setups: dict, out: Path, config_dir: Path, show: bool,
             stop: _StopSignals) -> int:
    """The flights of a compare and its report (:func:`cmd_compare`, which checked every input)."""
    from tqdm import tqdm

    from rfpid_experiments.flights import GridInterrupted
    from rfpid_experiments.variants import tuning_note

    interrupted = False  # Ctrl-C, SIGTERM, SIGHUP: stop at once, report the flights that finished
    if engine != "batch":
        progress = tqdm(total=len(specs), desc="flights", unit="flight", file=sys.stderr, disable=not show)
    else:  # batches finish their flights together: count sim time flown, summed over vehicles
        total_s = sum(setups[s.case, s.controller, s.scenario].duration_s for s in specs)
        progress = tqdm(total=round(total_s, 3), desc=f"{len(specs)} flights", unit="vehicle-s", file=sys.stderr,
                        disable=not show, bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} vehicle-s "
                                                     "[{elapsed}<{remaining}, {rate_fmt}]")
    stream = _FlightStream(out)
    with progress as bar:
        try:
            if args.graph:
                results, recordings, interrupted = _compare_through_graph(specs, out, bar, args.composed, stop,
                                                                          stream)
            else:
                try:
                    results = [f.summary for f in _fly_headless(specs, engine, args, bar, stream)]
                except GridInterrupted as grid:
                    results, interrupted = [f.summary for f in grid.flights if f is not None], True
        finally:
            stream.close()
    if interrupted:
        stop.hold()
        if not results:
            (out / _FlightStream.NAME).unlink(missing_ok=True)   # empty
            print(f"rfpid compare: {stop.words}: 0 of {len(specs)} flights finished; nothing written", file=sys.stderr)
            return stop.code
    how = ("Flights through the launched ROS 2 node graph (lockstep), each recorded" if args.graph else
           f"Headless flights ({engine} engine{' on the Dask cluster at ' + args.dask if args.dask else ''})")
    how += "; the seeds vary " + {"both": "the disturbance and the controller initialisation",
                                  "disturbance": "only the disturbance (controller initialisation fixed)",
                                  "init": "only the controller initialisation (disturbance fixed)"}[args.vary]
    if engine == "batch" and not args.graph:
        from rfpid_experiments.batch_engine import per_flight_laws

        alone = sorted({f"{ctrl}: {', '.join(laws)}" for (_, ctrl, _), setup in setups.items()
                        if (laws := per_flight_laws(setup))})
        if alone:   # a plug-in without a form over rows: the batch engine flies its flights one by one
            how += f"; flown one flight at a time, the law having no form over rows ({'; '.join(alone)})"
    if interrupted:
        how += (f"; {'interrupted (Ctrl-C)' if stop.signum == signal.SIGINT else stop.words} after {len(results)} of "
                f"{len(specs)} flights: only those are in this report")
    tuned = {ctrl: setup.tuned for (_, ctrl, _), setup in setups.items()}
    flown = {s.scenario.name: s.scenario for s in setups.values()}
    controllers = list(dict.fromkeys(s.controller for s in specs))
    report, sentences, after_takeoff, cells = _report(results, flown, controllers, out, how,
                                                      tuning_note(tuned, config_dir))
    document = {"config_dir": str(config_dir), "vary": args.vary, "mode": "graph" if args.graph else "headless",
                "engine": engine, "dask": args.dask,
                "scenarios": {name: s.metadata() for name, s in flown.items()},
                "seeds": sorted({(s.seed, s.init_seed) for s in specs}),
                "tuned": {c: str(f.path) if f else None for c, f in tuned.items()},
                "results": results, "verdicts": sentences, "paired_comparisons": [cell.as_dict() for cell in cells],
                "verdicts_after_takeoff": after_takeoff,
                "interrupted": {"finished": len(results), "planned": len(specs)} if interrupted else None}
    if args.graph and not interrupted:  # an interrupted run skips the figures: `rfpid analyze` makes them
        from rfpid_experiments.analysis_report import write_report
        from rfpid_experiments.run_analysis import load_flight

        flights = [load_flight(path) for path in recordings]
        written = write_report(flights, out / "analysis")
        document["analysis"] = {k: str(v) for k, v in written.items() if k != "figures"}
        paths = [Path(p) for p in written.get("figures", [])]
        document["figures"] = [str(p) for p in paths]
        figures = "\n".join(f"![{p.stem}](analysis/{p.name})" for p in paths)
        report += f"\n## Figures\n\nFrom the recordings (`rfpid analyze {out / 'runs'}/*.mcap`); full report: " \
                  f"[analysis/report.md](analysis/report.md).\n\n{figures}\n"
    (out / "comparison.md").write_text(report)
    (out / "comparison.json").write_text(to_json(document, indent=1))
    print(to_json(document) if args.json else report)
    if interrupted:
        print(f"rfpid compare: {stop.words}: {len(results)} of {len(specs)} flights finished; wrote them to "
              f"{out / 'comparison.md'} and {out / 'comparison.json'}", file=sys.stderr)
        return stop.code
    print(f"rfpid compare: wrote {out / 'comparison.md'} and {out / 'comparison.json'}", file=sys.stderr)
    return 0


def _report(results: list[dict], flown: dict, controllers: list[str], out: Path, how: str, preamble: str) -> tuple:
    """(report markdown, verdict sentences, after-take-off sentences or None, paired cells) of a compare:
    the paper's report in one scenario, the scenario report (both RMSE windows) over several."""
    from rfpid_experiments import scenario_report
    from rfpid_experiments.comparison import markdown_report, verdicts
    from rfpid_experiments.statistics import DEFAULT_COMPARISONS, paired_comparisons, with_newcomers

    if len(flown) == 1:  # the paper's experiment, in one scenario
        only = next(iter(flown.values()))
        how += f"; scenario {only.name}: {only.description.rstrip('.')}"
        asked = with_newcomers(DEFAULT_COMPARISONS, controllers)
        report = markdown_report(results, how=how, preamble=preamble, comparisons=asked)
        return report, verdicts(results, asked), None, paired_comparisons(results, asked)
    # where does adaptation pay: scenario x controller
    asked = with_newcomers(scenario_report.SCENARIO_COMPARISONS, controllers)
    whole, after = (scenario_report.paired_cells(results, asked, metric) for metric in scenario_report.VERDICT_METRICS)
    report = scenario_report.markdown_report(results, list(flown.values()), out, how=how, preamble=preamble,
                                             cells=whole, cells_after_takeoff=after)
    return (report, [scenario_report.scenario_sentence(s, whole) for s in flown],
            [scenario_report.scenario_sentence(s, after) for s in flown], whole + after)


def _fly_headless(specs, engine: str, args, bar, stream: "_FlightStream"):
    """The flights of a headless compare, on ``engine`` and the machine(s) the arguments name;
    each finished flight's summary goes to ``stream`` at once."""
    from rfpid_experiments.flights import fly_grid

    def done(flight) -> None:
        stream.write(flight.summary)
        if engine == "scalar":
            bar.update(1)

    if engine == "scalar":
        return fly_grid(specs, args.workers, on_done=done)
    if args.dask is not None:
        from rfpid_experiments.cluster import fly_on_cluster

        return fly_on_cluster(specs, args.dask, on_progress=bar.update, on_done=done)
    from rfpid_experiments.batch_grid import fly_grid_batched

    return fly_grid_batched(specs, args.workers, on_progress=bar.update, on_done=done)


class _FlightStream:
    """``<out>/flights.jsonl``: each finished flight's summary, one JSON line, handed to the OS
    as it finishes, so a compare killed or stopped on the way keeps every flight it flew."""

    NAME = "flights.jsonl"

    def __init__(self, out: Path):
        self._file = open(out / self.NAME, "w", encoding="utf-8")

    def write(self, summary: dict) -> None:
        self._file.write(to_json(summary) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _compare_through_graph(specs, out: Path, bar, composed: bool, stop: _StopSignals,
                           stream: _FlightStream) -> tuple[list[dict], list[Path], bool]:
    """Fly ``specs`` one by one through the launched graph, recording each; summaries + files, and
    whether Ctrl-C, SIGTERM or SIGHUP stopped it (noted in ``stop``; the graph of the flight in
    progress torn down, its partial recording removed, the finished flights kept)."""
    from rfpid_bringup.launcher import LaunchError, launch_flight

    results, recordings = [], []
    for spec in specs:
        path = out / "runs" / f"{spec.scenario}_{spec.case}_{spec.controller}_seed{spec.seed}_init{spec.init_seed}.mcap"
        if path.exists():
            path.unlink()
        try:
            launched = launch_flight(Path(spec.config_dir), spec.case, spec.controller, spec.seed, spec.duration_s,
                                     init_seed=spec.init_seed, record=path, progress=False,
                                     log_dir=out / "logs" / path.stem, scenario=spec.scenario, composed=composed)
            summary = launched.summaries()[0]
            recordings.append(path)
        except (KeyboardInterrupt, Terminated) as why:   # the launcher stopped its graph first
            if isinstance(why, Terminated):
                stop.signum = why.signum
            path.unlink(missing_ok=True)
            return results, recordings, True
        except LaunchError as err:
            summary = {"case": spec.case, "controller": spec.controller, "scenario": spec.scenario, "seed": spec.seed,
                       "init_seed": spec.init_seed, "status": f"graph: {err}"}
        results.append(summary)
        stream.write(summary)
        bar.update(1)
    return results, recordings, False


def cmd_launch(args) -> int:
    from rfpid_bringup.launcher import LaunchError, default_recording, launch_flight, print_launch

    record = None if args.no_record else (args.record or default_recording(args.case, args.controller, args.seed))
    try:
        result = launch_flight(args.config_dir or default_config_dir(), args.case, args.controller, args.seed,
                               args.duration, init_seed=args.init_seed, real_time=args.real_time,
                               vehicles=args.vehicles, record=record,
                               log_dir=args.log_dir, domain_id=args.domain_id, localhost_only=args.localhost_only,
                               scenario=args.scenario, overrides=_waypoint_overrides(args), composed=args.composed,
                               start_spacing_m=args.start_spacing, start_columns=args.start_columns,
                               foxglove=args.foxglove, foxglove_host=args.foxglove_host,
                               announce=lambda line: print(f"rfpid launch: {line}", file=sys.stderr, flush=True),
                               progress=sys.stderr.isatty() or "RFPID_PROGRESS" in os.environ)
    except LaunchError as err:
        print(f"rfpid launch: error: {err}", file=sys.stderr)
        if err.detail:
            print(err.detail, file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    print_launch(result, args.json)
    return 0 if all(v.status == "ok" for v in result.vehicles) else EXIT_FLIGHT_FAILED


def _commands() -> dict:
    from rfpid_bringup import cli_analyze, cli_bags, cli_config, cli_controllers, cli_tune

    return {"run": cmd_run, "compare": cmd_compare, "launch": cmd_launch, "tune": cli_tune.cmd_tune,
            "analyze": cli_analyze.cmd_analyze, "controllers": cli_controllers.cmd_controllers,
            "config": cli_config.cmd_config, **cli_bags.COMMANDS}


def main(argv: list[str] | None = None) -> int:
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `rfpid ... | head` ends quietly
    args = build_parser().parse_args(argv)
    try:
        return _commands()[args.command](args)
    except ConfigFileError as err:
        print(f"rfpid {args.command}: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"rfpid {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated as stop:   # SIGTERM / SIGHUP, raised once what was started is stopped
        print(f"rfpid {args.command}: stopped by {stop.name}", file=sys.stderr)
        return stop.code


if __name__ == "__main__":
    sys.exit(main())
