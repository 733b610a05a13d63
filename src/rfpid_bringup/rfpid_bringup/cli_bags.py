"""``rfpid record``, ``rfpid replay`` and ``rfpid recover``: the recording subcommands.

Wiring into the main command (:mod:`rfpid_bringup.cli`)::

    from rfpid_bringup import cli_bags
    cli_bags.add_parsers(sub)          # in build_parser(), after the other subcommands
    COMMANDS.update(cli_bags.COMMANDS)

Each handler takes the parsed ``args``, returns an exit code, and raises
:class:`~rfpid_common.config_files.ConfigFileError` (one line) for bad input:
a missing file, a file that is not MCAP or is truncated, a replay rate ≤ 0,
an output that already exists. ``record`` and ``replay`` initialise and shut
down rclpy themselves and install their own SIGINT/SIGTERM/SIGHUP handlers: Ctrl-C
(or SIGTERM, SIGHUP) ends the recording with a complete file, and ends a replay
after the message in flight; both then exit 0. rclpy is imported only inside
the handlers, so ``rfpid --help`` stays fast.

``python -m rfpid_bringup.cli_bags SUBCOMMAND ...`` runs the same subcommands
without the rest of the ``rfpid`` command.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from rfpid_bringup.cli_support import EXIT_BAD_INPUT, Parser, add_foxglove_arguments, check_foxglove_host
from rfpid_common.config_files import ConfigFileError
from rfpid_recording.mcap_writer import COMPRESSIONS


def add_parsers(subparsers) -> None:
    """Register ``record``, ``replay`` and ``recover`` on an argparse subparsers object."""
    record = subparsers.add_parser(
        "record", help="record topics of a running graph into an MCAP file (like ros2 bag record)",
        description="Run the recorder node in this process and write every message of the chosen topics "
                    "(default: every topic of the graph, re-checked for new ones every 0.5 s) into one "
                    "MCAP file laid out as rosbag2 writes it: raw CDR bytes, the message definitions, the "
                    "publishers' offered QoS, and a metadata record. Log time is sim time (the header "
                    "stamp, or /clock). Latched topics are received even when published before the "
                    "recorder started. Ctrl-C, SIGTERM or SIGHUP finishes the file and exits 0; chunks reach the "
                    "disk at least every --flush-interval seconds, so after a SIGKILL 'rfpid recover' "
                    "saves all but the last seconds. The graph is the one of $ROS_DOMAIN_ID.")
    record.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.mcap",
                        help="file to write (must not exist)")
    record.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="topics to record (default: all except /rosout and /parameter_events)")
    record.add_argument("--metadata-json", default="{}", metavar="JSON",
                        help="JSON object stored in the file's 'rfpid' metadata record, e.g. "
                             "'{\"seed\": \"3\", \"controller\": \"rfpid\"}'")
    record.add_argument("--compression", choices=COMPRESSIONS, default="zstd", help="chunk compression (default: zstd)")
    record.add_argument("--flush-interval", type=float, default=1.0, metavar="S",
                        help="longest time a message stays in memory before its chunk is written (default: 1.0)")
    record.set_defaults(handler=cmd_record)

    replay = subparsers.add_parser(
        "replay", help="publish a recorded MCAP file onto the graph (like ros2 bag play)",
        description="Publish the messages of an MCAP file (recorded by 'rfpid record' or by rosbag2) in "
                    "log-time order, with their recorded types and QoS, paced by the wall clock times "
                    "--rate. /clock is re-published from the recording, or, when the recording has none "
                    "(or it is filtered out), generated from the log times. A progress bar goes to "
                    "stderr. Ctrl-C stops after the message in flight.")
    replay.add_argument("bag", type=Path, metavar="RUN.mcap", help="recorded file")
    replay.add_argument("--rate", type=float, default=1.0, metavar="R",
                        help="speed factor: 2.0 plays twice as fast (default: 1.0; must be > 0)")
    replay.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="replay only these topics")
    replay.add_argument("--loop", action="store_true", help="start again after the last message, until Ctrl-C")
    replay.add_argument("--no-clock", action="store_true",
                        help="do not generate /clock when the recording has none")
    replay.add_argument("--delay", type=float, default=0.0, metavar="S",
                        help="wait this long before the first message (default: 0)")
    replay.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="before the first message, wait up to S seconds until every replayed topic "
                             "(and a generated /clock) has a subscriber")
    replay.add_argument("--quiet", action="store_true", help="no progress bar")
    add_foxglove_arguments(replay, "the replayed run")
    replay.add_argument("--foxglove-wait", type=float, default=math.inf, metavar="S",
                        help="with --foxglove: start playing once a Foxglove client has subscribed, or after S "
                             "seconds (default: wait for a client; Ctrl-C stops)")
    replay.set_defaults(handler=cmd_replay)

    recover_p = subparsers.add_parser(
        "recover", help="rebuild an MCAP file whose recorder was killed",
        description="Read a broken MCAP file (a recorder killed by SIGKILL or a power cut leaves no "
                    "summary and a half-written chunk) front to back and write a new, complete file with "
                    "every message of every complete chunk, the schemas, channels and metadata. A damaged "
                    "chunk (one that does not decompress or fails its CRC, or whose record is garbled) is "
                    "skipped and every intact chunk after it kept. Prints how many messages and chunks it "
                    "saved, each damaged region it skipped and how many bytes it had to drop.")
    recover_p.add_argument("broken", type=Path, metavar="BROKEN.mcap", help="the damaged file (left unchanged)")
    recover_p.add_argument("fixed", type=Path, metavar="FIXED.mcap", help="the file to write (must not exist)")
    recover_p.set_defaults(handler=cmd_recover)


# --------------------------------------------------------------------- record


def cmd_record(args) -> int:
    from rclpy.parameter import Parameter

    from rfpid_common.parameter_spec import ConfigError
    from rfpid_recording.recorder_node import RecorderConfig

    values = {
        "output": str(args.output),
        "topics": list(args.topics),
        "metadata_json": args.metadata_json,
        "compression": args.compression,
        "flush_interval_s": float(args.flush_interval),
    }
    flags = {"output": "--output", "topics": "--topics", "metadata_json": "--metadata-json",
             "compression": "--compression", "flush_interval_s": "--flush-interval"}
    try:
        RecorderConfig.from_params(values)  # refuse bad input before touching DDS
    except ConfigError as err:
        raise ConfigFileError(f"{flags.get(err.key, err.key)}: {err.reason}") from None
    overrides = [Parameter("use_sim_time", value=True)]
    for name, value in values.items():
        if name == "topics":
            if value:
                overrides.append(Parameter(name, Parameter.Type.STRING_ARRAY, value))
        else:
            overrides.append(Parameter(name, value=value))
    return _run_recorder(overrides)


def _run_recorder(overrides) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rfpid_common.parameter_spec import ConfigError
    from rfpid_common.ros_node_support import StopFlag
    from rfpid_recording.recorder_node import EXIT_WRITE_FAILED, Recorder, spin_until_stopped

    stop = StopFlag().install()
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    recorder = None
    try:
        try:
            recorder = Recorder(parameter_overrides=overrides, context=context)
        except ConfigError as err:
            raise ConfigFileError(str(err)) from None
        except OSError as err:
            raise ConfigFileError(f"{err.filename or 'output'}: {err.strerror}") from None
        spin_until_stopped(recorder, stop)
        recorder.close()
        if recorder.write_failure is not None:   # a full disk: what is kept, and how to read it
            print(f"rfpid record: error: {recorder.write_failure}", file=sys.stderr)
            return EXIT_WRITE_FAILED
    finally:
        if recorder is not None:
            recorder.close()  # logs what it wrote
            recorder.destroy_node()
        rclpy.try_shutdown(context=context)
        stop.restore()
    return 0


# --------------------------------------------------------------------- replay


def cmd_replay(args) -> int:
    from rfpid_recording.bag_reader import BagError, open_summary
    from rfpid_recording.bag_replay import replay, select_topics

    if not math.isfinite(args.rate) or args.rate <= 0:
        raise ConfigFileError(f"--rate: must be a finite number > 0 (got {args.rate:g})")
    for flag, value in (("--delay", args.delay), ("--wait-for-subscribers", args.wait_for_subscribers)):
        if not math.isfinite(value) or value < 0:
            raise ConfigFileError(f"{flag}: must be a finite number >= 0 (got {value:g})")
    if math.isnan(args.foxglove_wait) or args.foxglove_wait < 0:
        raise ConfigFileError(f"--foxglove-wait: must be a number of seconds >= 0 (got {args.foxglove_wait:g})")
    try:
        summary = open_summary(args.bag)
        topics = select_topics(summary, args.topics)
    except BagError as err:
        raise ConfigFileError(str(err)) from None
    total = sum(summary.topics[name].message_count for name in topics)

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from tqdm import tqdm

    from rfpid_common.ros_node_support import StopFlag

    stop = StopFlag().install()
    served = None
    context = rclpy.Context()
    try:   # every way out restores the signal handlers (a refused Foxglove port too)
        if args.foxglove is not None:
            served = _serve_foxglove(args, summary, topics, stop)
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        with tqdm(total=None if args.loop else total, unit="msg", file=sys.stderr, disable=args.quiet,
                  desc=args.bag.name, dynamic_ncols=True) as bar:
            started = []

            def progress(topic: str, log_time_ns: int) -> None:
                if not started:  # time the bar from the first message, not from the waits before it
                    started.append(True)
                    bar.reset(total=bar.total)
                bar.update()

            try:
                report = replay(args.bag, rate=args.rate, topics=topics, loop=args.loop,
                                publish_clock=not args.no_clock, delay_s=args.delay,
                                wait_for_subscribers_s=args.wait_for_subscribers,
                                stop=lambda: stop.stop, progress=progress, context=context,
                                on_message=served.bridge.message if served is not None else None)
            except BagError as err:
                raise ConfigFileError(str(err)) from None
    finally:
        rclpy.try_shutdown(context=context)
        if served is not None:
            if not stop.stop:   # let the clients' queues drain before the server closes their connections
                time.sleep(FOXGLOVE_LINGER_S)
            served.stop()
        stop.restore()
    ending = "stopped" if report.interrupted else "done"
    skipped = f"; skipped {', '.join(report.skipped_topics)}" if report.skipped_topics else ""
    print(f"rfpid replay: {ending}: published {report.messages_published} messages on {len(report.topics)} "
          f"topics in {report.wall_s:.2f} s (clock: {report.clock}){skipped}", file=sys.stderr)
    return 0


#: Seconds the Foxglove server of ``rfpid replay --foxglove`` stays up after the last message.
FOXGLOVE_LINGER_S = 2.0


def _serve_foxglove(args, summary, topics: list[str], stop):
    """Start the Foxglove server of a replay, advertise the replayed ``topics`` (and the scene
    channels they feed) and wait for a client (``--foxglove-wait``)."""
    from rfpid_bringup.foxglove_bridge import AirframeShape, BridgeServer

    check_foxglove_host(args.foxglove_host)
    served = BridgeServer(args.foxglove_host, args.foxglove,
                          shape=AirframeShape.from_recording(summary.metadata.get("rfpid", {})))
    for topic in topics:
        served.bridge.advertise(topic, summary.topics[topic].type_name)
    print(f"rfpid replay: Foxglove WebSocket server at {served.url} (Foxglove: Open connection → Foxglove "
          f"WebSocket → {served.url})", file=sys.stderr, flush=True)
    if args.foxglove_wait > 0:
        print("rfpid replay: waiting for a Foxglove client to subscribe" + (
            "" if math.isinf(args.foxglove_wait) else f" (at most {args.foxglove_wait:g} s)"), file=sys.stderr,
              flush=True)
        deadline = time.monotonic() + args.foxglove_wait
        while not served.subscribed.wait(0.1) and not stop.stop and time.monotonic() < deadline:
            pass
        if served.subscribed.is_set():
            time.sleep(FOXGLOVE_SUBSCRIBE_SETTLE_S)   # a client subscribes to its channels one message at a time
    return served


#: After the first subscription, the time a client is given to subscribe to the rest [s].
FOXGLOVE_SUBSCRIBE_SETTLE_S = 0.5


# --------------------------------------------------------------------- recover


def cmd_recover(args) -> int:
    from rfpid_recording.mcap_recovery import NotMcapError, recover

    broken, fixed = Path(args.broken), Path(args.fixed)
    if not broken.is_file():
        raise ConfigFileError(f"{broken}: file not found")
    if fixed.exists():
        raise ConfigFileError(f"{fixed}: already exists; refusing to overwrite it")
    try:
        report = recover(broken, fixed)
    except (NotMcapError, ValueError) as err:
        raise ConfigFileError(str(err)) from None
    except OSError as err:
        raise ConfigFileError(f"{err.filename or fixed}: {err.strerror}") from None
    print(f"saved {report.messages_saved} messages in {report.chunks_saved} chunks from {broken} into {fixed}")
    for topic, count in sorted(report.topics.items()):
        print(f"  {topic}: {count}")
    for region in report.damaged:
        print(f"skipped {region.length} damaged bytes at byte {region.offset} ({region.reason})")
    trailing = report.bytes_dropped - sum(region.length for region in report.damaged)
    if trailing:
        print(f"dropped the last {trailing} bytes ({report.stop_reason})")
    if report.messages_without_channel:
        print(f"dropped {report.messages_without_channel} messages of intact chunks whose topic was defined only "
              f"in a damaged one")
    return 0


COMMANDS = {"record": cmd_record, "replay": cmd_replay, "recover": cmd_recover}


# --------------------------------------------------------------------- standalone


def main(argv: list[str] | None = None) -> int:
    """``python -m rfpid_bringup.cli_bags record|replay|recover ...`` (same behaviour as ``rfpid``)."""
    parser = Parser(prog="rfpid", description="Record, replay and recover MCAP runs.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    add_parsers(sub)
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ConfigFileError as err:
        print(f"rfpid {args.command}: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
