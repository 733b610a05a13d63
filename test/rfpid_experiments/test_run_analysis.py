"""`rfpid analyze`: a recording gives the numbers of `rfpid run`, figures and a report; bad input, one line.

Recordings are made without DDS (test/recorded_flight.py): headless flights converted tick by tick
into the graph's messages and written with Rosbag2McapWriter, as the recorder leaves them.
"""

from __future__ import annotations

import argparse
import json
import math
import re

import numpy as np
import pytest
from hand_metrics import hand_metrics
from hypothesis import given, settings
from hypothesis import strategies as st
from recorded_flight import metadata, record_flight, write_recording
from repo_paths import CONFIG_DIR
from scipy import stats

from rfpid_bringup.cli_analyze import add_parsers
from rfpid_common.config_files import ConfigFileError
from rfpid_experiments.analysis_report import (
    aggregate,
    comparison_table,
    paper_comparison_table,
    paper_table3,
    summarise,
    write_report,
)
from rfpid_experiments.flight_metrics import METRIC_KEYS, FlightSamples
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import run_flight
from rfpid_experiments.run_analysis import analyze, load_flight, overshoot_m, settling_times_s
from rfpid_recording.mcap_writer import Rosbag2McapWriter

DURATION_S = 3.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """name → (RunResult, path): exact recordings (traced) of PID and RFPID, one rebuilt from a
    result alone under a namespace, and an urban flight with its obstacles."""
    folder = tmp_path_factory.mktemp("recordings")
    out = {}
    for name, case, controller, seed, ns in (("pid", "figure8", "pid", 0, ""), ("rfpid", "figure8", "rfpid", 0, ""),
                                             ("urban", "urban", "pid", 0, "/uav1")):
        path = folder / f"{name}.mcap"
        out[name] = (record_flight(load_run_setup(CONFIG_DIR, case, controller, seed, DURATION_S), path, ns), path)
    result = run_flight(CONFIG_DIR, "figure8", "pid", seed=1, duration_s=DURATION_S)
    out["rebuilt"] = (result, write_recording(result, folder / "rebuilt.mcap", "/uav2"))
    return out


def assert_close(a, b, tol=1e-12):
    if a is None or b is None:
        assert a is None and b is None, (a, b)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_close(a[k], b[k], tol)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_close(x, y, tol)
    else:
        assert abs(a - b) <= tol * max(1.0, abs(a)), (a, b)


# ------------------------------------------------------------------ same samples, same numbers

@pytest.mark.parametrize("name", ["pid", "rfpid", "urban", "rebuilt"])
def test_metrics_equal_the_headless_run(recordings, name):
    result, path = recordings[name]
    flight = load_flight(path)
    got = analyze(flight)
    assert result.status == "ok" and got["status"] == "ok"
    assert_close(result.metrics, {k: got[k] for k in result.metrics})
    # ... and both are the metrics of the samples, recomputed here without compute_metrics.
    boxes = [(b.min_m, b.max_m) for b in flight.obstacles] or None
    expected = hand_metrics(result.samples, flight.limits, boxes)
    assert_close(expected, {k: got[k] for k in expected}, tol=1e-9)
    assert (got["min_obstacle_distance_m"] is None) == (name != "urban")
    summary = result.summary()
    for key in ("case", "controller", "seed", "sim_duration_s"):
        assert got[key] == summary[key]
    s, r = flight.samples, result.samples
    assert got["samples"] == len(r.t_s) and got["skipped_ticks"] == 0
    assert (s.position_m == r.position_m).all() and (s.reference_m == r.reference_m).all()
    assert (s.rotor_command_radps == r.rotor_command_radps).all()
    if name != "rebuilt":  # traced: the very messages of the graph, bit for bit
        assert (s.euler_rad == r.euler_rad).all() and (s.euler_setpoint_rad == r.euler_setpoint_rad).all()
        assert got["rmse_m"] == result.metrics["rmse_m"]


def test_namespace_found_or_given(recordings):
    path = recordings["urban"][1]
    assert load_flight(path).namespace == "/uav1"
    assert load_flight(path, "uav1").namespace == "/uav1"
    assert load_flight(path, "/uav1/").namespace == "/uav1"
    with pytest.raises(ConfigFileError, match=r"missing topic\(s\) in namespace /uav9: odom, reference"):
        load_flight(path, "uav9")


def test_a_rosbag2_folder_with_one_file_is_read(recordings, tmp_path):
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "bag_0.mcap").write_bytes(recordings["pid"][1].read_bytes())
    assert load_flight(folder).samples.t_s[-1] == pytest.approx(DURATION_S)
    (folder / "bag_1.mcap").write_bytes(b"")
    with pytest.raises(ConfigFileError, match="exactly one .mcap file"):
        load_flight(folder)


def test_two_namespaces_need_a_choice(recordings, tmp_path):
    path = tmp_path / "two.mcap"
    with Rosbag2McapWriter(path, metadata=metadata(recordings["pid"][0])) as w:
        for ns in ("/a", "/b"):
            w.add_topic(f"{ns}/odom", "nav_msgs/msg/Odometry")
    with pytest.raises(ConfigFileError, match="several namespaces have an odom topic .*/a, /b.*--namespace"):
        load_flight(path)


def test_urban_recording_has_route_and_obstacles(recordings):
    result, path = recordings["urban"]
    flight = load_flight(path)
    boxes = result.setup.route.obstacle_map.boxes
    assert len(flight.obstacles) == len(boxes) == 12
    for got, box in zip(flight.obstacles, boxes):
        assert got.name == box.name
        np.testing.assert_allclose(got.min_m, box.min_m, atol=1e-9)
        np.testing.assert_allclose(got.max_m, box.max_m, atol=1e-9)
    assert flight.route_m.shape[1] == 3 and len(flight.route_m) > 100


def test_rfpid_adaptive_state_is_read(recordings):
    flight = load_flight(recordings["rfpid"][1])
    assert flight.controller == "rfpid"
    for series, names in ((flight.gains, ("x.kp", "z.kd")), (flight.fuzzy, ("x.kp0", "y.rule_21")),
                          (flight.rbf, ("x.kp1", "z.rbf_jacobian", "y.identification_error", "x.resets"))):
        assert series is not None and all(n in series for n in names)
        assert np.all(np.diff(series.t_s) > 0) and not np.isnan(series.values).any()
    # Gains in use are the fuzzy output plus the RBF compensation, clipped at 0 (§IV, Fig. 7).
    kp = flight.gains["x.kp"]
    assert np.allclose(kp, np.maximum(flight.fuzzy["x.kp0"] + flight.rbf["x.kp1"], 0.0), atol=1e-9)
    assert np.ptp(kp) > 0  # scheduled, not fixed
    final = analyze(flight)["final_adaptive_state"]
    assert final["gains"]["x"]["kp"] == kp[-1]
    assert final["rbf"]["z"]["rbf_jacobian"] == flight.rbf["z.rbf_jacobian"][-1]
    assert "rule_01" not in final["fuzzy"]["x"] and final["fuzzy"]["x"]["kp0"] == flight.fuzzy["x.kp0"][-1]
    pid = analyze(load_flight(recordings["pid"][1]))["final_adaptive_state"]
    used = load_run_setup(CONFIG_DIR, "figure8", "pid").position   # the PID gains that flight flew (tuned or not)
    assert pid["fuzzy"] is None and pid["rbf"] is None
    assert pid["gains"]["x"] == {"kp": used.position_kp[0], "ki": used.position_ki[0], "kd": used.position_kd[0]}


def test_attitude_windows_split_the_whole_flight_range(recordings):
    got = analyze(load_flight(recordings["pid"][1]))
    for name, (lo, hi) in got["attitude_error_range_rad"].items():
        start, rest = got["attitude_error_range_start_rad"][name], got["attitude_error_range_rest_rad"][name]
        assert min(start[0], rest[0]) == lo and max(start[1], rest[1]) == hi
    short = analyze(load_flight(recordings["pid"][1]), attitude_split_s=10.0)
    assert short["attitude_error_range_rest_rad"] is None


def _samples(t, position, reference):
    n = len(t)
    return FlightSamples(t, position, reference, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4)), np.zeros(n))


def test_settling_and_overshoot_of_textbook_step_responses():
    """Oracles: a first-order lag enters the 5 % band at τ·ln 20; an underdamped second-order
    step overshoots by exp(−ζπ/√(1−ζ²))."""
    t = np.arange(0.0, 20.0, 1e-3)
    tau, zeta, wn = 0.5, 0.3, 4.0
    first = 1.0 - np.exp(-t / tau)
    wd = wn * math.sqrt(1 - zeta ** 2)
    second = 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    position = np.column_stack([first, second, np.zeros_like(t)])
    reference = np.column_stack([np.ones_like(t), np.ones_like(t), np.zeros_like(t)])
    reference[0, :2] = 0.0  # the step happens after the first sample: the start is part of the range
    s = _samples(t, position, reference)
    settle = settling_times_s(s, np.array([0.05, 0.05, 0.05]))
    assert settle[0] == pytest.approx(tau * math.log(20.0), abs=2e-3)
    assert settle[2] == 0.0
    assert overshoot_m(s)[1] == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-4)
    assert overshoot_m(s)[0] == 0.0
    late = _samples(t, position + np.array([0.0, 0.0, 1.0]) * (t[:, None] > 19.0), reference)
    assert settling_times_s(late, np.array([0.05, 0.05, 0.05]))[2] is None  # outside at the end


def test_status_absent_reads_unknown(recordings, tmp_path):
    result, _ = recordings["rebuilt"]
    path = write_recording(result, tmp_path / "nostatus.mcap", metadata_override={"status": None})
    assert analyze(load_flight(path))["status"] == "unknown"


@pytest.mark.parametrize("status", ["plant state running", "crashed: hit the ground"])
def test_a_flight_that_is_not_ok_has_null_metrics_in_every_output(recordings, tmp_path, capsys, status):
    """An unfinished flight (a recovered recording whose plant was still running) and a crashed one:
    no RMSE on stdout, in analysis.json or in report.md, although their samples would give one."""
    result, _ = recordings["rebuilt"]
    path = write_recording(result, tmp_path / "failed.mcap", metadata_override={"status": status})
    a = analyze(load_flight(path))
    assert a["status"] == status and a["samples"] == len(result.samples.t_s)
    for key in (*METRIC_KEYS, "attitude_error_range_start_rad", "attitude_error_range_rest_rad",
                "settling_time_s", "overshoot_m", "overshoot_percent"):
        assert a[key] is None, key
    args = parser().parse_args(["analyze", str(path), "--out", str(tmp_path / "o"), "--json"])
    assert args.handler(args) == 0
    run = json.loads(capsys.readouterr().out)["runs"][0]
    written = json.loads((tmp_path / "o" / "analysis.json").read_text())["runs"][0]
    assert run["status"] == written["status"] == status
    assert run["rmse_m"] is None and written["rmse_m"] is None
    assert f"{result.metrics['rmse_m']:.4f}" not in (tmp_path / "o" / "report.md").read_text()
    args = parser().parse_args(["analyze", str(path), "--out", str(tmp_path / "o2")])
    assert args.handler(args) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if status in line)
    assert f"{result.metrics['rmse_m']:.4f}" not in row


# ------------------------------------------------------------------ bad input: one line naming the file

def one_line(err: pytest.ExceptionInfo, path, *needles) -> str:
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


def test_not_mcap(tmp_path):
    for name, data in (("text.mcap", b"this is not a recording\n" * 10), ("empty.mcap", b"")):
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(ConfigFileError) as err:
            load_flight(path)
        one_line(err, path, "not an MCAP file")
    with pytest.raises(ConfigFileError) as err:
        load_flight(tmp_path / "absent.mcap")
    one_line(err, tmp_path / "absent.mcap", "file not found")


def test_truncated(recordings, tmp_path):
    data = recordings["pid"][1].read_bytes()
    for cut in (len(data) - 10, len(data) // 2, 40, 9):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        with pytest.raises(ConfigFileError) as err:
            load_flight(path)
        one_line(err, path, "truncated MCAP file", "recover")


def test_damaged_inside(recordings, tmp_path):
    data = bytearray(recordings["pid"][1].read_bytes())
    middle = len(data) // 3
    data[middle:middle + 64] = bytes(b ^ 0x5A for b in data[middle:middle + 64])
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(ConfigFileError) as err:
        load_flight(path)
    one_line(err, path, "damaged MCAP file")


def test_missing_topics(recordings, tmp_path):
    result, _ = recordings["rebuilt"]
    path = write_recording(result, tmp_path / "notopics.mcap", skip_topics=("rotor_command", "thrust_setpoint"))
    with pytest.raises(ConfigFileError) as err:
        load_flight(path)
    one_line(err, path, "missing topic(s)", "thrust_setpoint, rotor_command")


@pytest.mark.parametrize("override, needles", [
    ({"tick_ns": None}, ("lacks key(s) tick_ns",)),
    ({"case": None, "thrust_max_n": None}, ("lacks key(s) case, thrust_max_n",)),
    ({"seed": "zero"}, ("'seed' is not an integer", "'zero'")),
    ({"thrust_min_n": "nan"}, ("'thrust_min_n' is not a finite number",)),
    ({"tick_ns": "0"}, ("'tick_ns' must be positive",)),
])
def test_bad_metadata(recordings, tmp_path, override, needles):
    result, _ = recordings["rebuilt"]
    path = write_recording(result, tmp_path / "md.mcap", metadata_override=override)
    with pytest.raises(ConfigFileError) as err:
        load_flight(path)
    one_line(err, path, *needles)


def test_no_metadata_record(tmp_path):
    path = tmp_path / "nometa.mcap"
    with Rosbag2McapWriter(path) as w:
        w.add_topic("/odom", "nav_msgs/msg/Odometry")
    with pytest.raises(ConfigFileError) as err:
        load_flight(path)
    one_line(err, path, "no 'rfpid' metadata record", "tick_ns")


# ------------------------------------------------------------------ independent reader

def test_rosbags_reads_the_test_recording(recordings):
    from rosbags.highlevel import AnyReader

    result, path = recordings["urban"]
    with AnyReader([path]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics["/uav1/odom"] == "nav_msgs/msg/Odometry"
        assert topics["/uav1/reference"] == "trajectory_msgs/msg/MultiDOFJointTrajectory"
        conn = [c for c in reader.connections if c.topic == "/uav1/odom"]
        positions = [reader.deserialize(raw, c.msgtype).pose.pose.position
                     for c, _, raw in reader.messages(connections=conn)]
    assert len(positions) == len(result.samples.t_s)
    assert positions[-1].z == result.samples.position_m[-1, 2]


# ------------------------------------------------------------------ statistics and tables

@pytest.mark.parametrize("n,t_975", [(2, 12.706205), (3, 4.302653), (5, 2.776445), (6, 2.570582),
                                     (11, 2.228139), (31, 2.042272)])
def test_summarise_uses_the_tabulated_t_quantile(n, t_975):
    values = [float(i) for i in range(n)]  # 0 … n−1: mean (n − 1)/2, s² = n(n + 1)/12
    mean, half = summarise(values)
    assert mean == pytest.approx((n - 1) / 2)
    assert half == pytest.approx(t_975 * math.sqrt(n * (n + 1) / 12 / n), rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=40))
def test_summarise_is_the_t_interval(values):
    mean, half = summarise(values)
    assert mean == pytest.approx(np.mean(values), rel=1e-9, abs=1e-6)
    sem = stats.sem(values)
    expected = 0.0 if sem == 0 else (lambda lo_hi: (lo_hi[1] - lo_hi[0]) / 2)(
        stats.t.interval(0.95, len(values) - 1, loc=np.mean(values), scale=sem))
    assert half == pytest.approx(expected, rel=1e-7, abs=1e-6)


def test_summarise_edge_cases():
    assert summarise([2.5])[0] == 2.5 and math.isnan(summarise([2.5])[1])
    assert all(math.isnan(v) for v in summarise([]))
    assert summarise([1.0, None, 3.0]) == summarise([1.0, 3.0]) == summarise([1.0, math.nan, 3.0])
    assert summarise([4.0, 4.0]) == (4.0, 0.0)


def run_row(seed, ratio, status="ok", controller="pid", case="figure8"):
    ok = status == "ok"
    return {"case": case, "controller": controller, "seed": seed, "status": status,
            "reference_length_m": 20.0 if ok else None, "flown_length_m": 20.0 * ratio if ok else None,
            "length_ratio": ratio if ok else None, "rmse_m": 0.3 if ok else None,
            "rmse_xyz_m": [0.2, 0.1, 0.05] if ok else None, "max_error_m": 0.5 if ok else None,
            "attitude_error_range_rad": {"roll": [-0.1 * (seed + 1), 0.1], "pitch": [-0.2, 0.2], "yaw": [0.0, 0.01]}
            if ok else None, "control_effort_rms_radps": 8.0 if ok else None,
            "saturation_time_s": 0.0 if ok else None}


def test_comparison_table_groups_seeds_and_leaves_failed_runs_out():
    rows = [run_row(0, 1.0), run_row(1, 1.1), run_row(2, 1.2), run_row(3, None, status="crashed: tilt"),
            run_row(0, 0.9, controller="rfpid"), run_row(0, 1.5, case="saddle")]
    agg = {(e["case"], e["controller"]): e for e in aggregate(rows)}
    pid = agg[("figure8", "pid")]
    assert pid["runs"] == 4 and pid["runs_used"] == 3 and pid["seeds_used"] == [0, 1, 2]
    mean, half = pid["length_ratio"]
    assert mean == pytest.approx(1.1)
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * np.std([1.0, 1.1, 1.2], ddof=1) / math.sqrt(3))
    assert pid["attitude_error_range_rad"]["roll"] == [pytest.approx(-0.3), 0.1]  # envelope over seeds
    table = comparison_table(rows)
    lines = table.strip().splitlines()
    assert len(lines) == 2 + 3  # header, rule, one row per (case, controller)
    assert lines[2].startswith("| figure8 | PID | 3 ok / 1 failed (crashed 1): 0, 1, 2; failed: 3 |")
    assert f"1.1000 ± {half:.4f}" in lines[2]
    assert "| figure8 | RFPID | 1 ok: 0 |" in lines[3] and "0.9000 |" in lines[3]  # one run: no interval
    assert lines[4].startswith("| saddle | PID |")


def test_paper_table3_and_ratio_comparison():
    paper = paper_table3()
    assert paper["figure8"]["input_m"] == 6.5860 and paper["urban"]["flown_m"]["rfpid"] == 101.6529
    assert paper["saddle"]["flown_m"] == {"pid": 16.6184, "fpid": 17.8612, "rfpid": 16.0779}
    assert paper["urban"]["ratio"]["pid"] == pytest.approx(104.2573 / 92.3035)
    table = paper_comparison_table([run_row(0, 1.0), run_row(1, 1.2)], "figure8")
    assert "| PID | 11.7091 | 6.5860 | 1.7779 | 22.000 ± 25.412 | 20.000 ± 0.000 | 1.1000 ± 1.2706 |" in table
    assert "| RFPID | 9.8881 | 6.5860 | 1.5014 | — | — | — |" in table


# ------------------------------------------------------------------ report, figures, CLI

@pytest.mark.slow
def test_report_figures_and_json(recordings, tmp_path):
    flights = [load_flight(recordings[n][1]) for n in ("pid", "rfpid", "rebuilt", "urban")]
    files = write_report(flights, tmp_path / "out")
    report = files["report"].read_text()
    names = {p.name for p in files["figures"]}
    assert names == {f"figure8_{k}.png" for k in ("routes", "axes", "euler_error", "gains", "rbf")} | \
        {f"urban_{k}.png" for k in ("routes", "axes", "euler_error", "gains")}
    for png in files["figures"]:
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert sorted(links) == sorted(names)  # relative links to the files written beside the report
    assert "| figure8 | PID | 2 ok: 0, 1 |" in report and "| figure8 | RFPID | 1 ok: 0 |" in report
    assert "| PID | 11.7091 | 6.5860 | 1.7779 |" in report and "| PID | 104.2573 | 92.3035 | 1.1295 |" in report
    doc = json.loads(files["json"].read_text())
    assert len(doc["runs"]) == 4 and doc["paper_table3"]["saddle"]["input_m"] == 15.7399
    assert {(e["case"], e["controller"]) for e in doc["aggregates"]} == {
        ("figure8", "pid"), ("figure8", "rfpid"), ("urban", "pid")}


def parser():
    p = argparse.ArgumentParser(prog="rfpid")
    add_parsers(p.add_subparsers(dest="command"))
    return p


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as done:
        parser().parse_args(["analyze", "--help"])
    out = capsys.readouterr().out
    assert done.value.code == 0
    for word in ("RUN.mcap", "--out", "--json", "--namespace", "Table 3", "report.md", "Exit status"):
        assert word in out


def test_cli_json_and_progress(recordings, tmp_path, capsys):
    args = parser().parse_args(["analyze", str(recordings["pid"][1]), str(recordings["rfpid"][1]),
                                "--out", str(tmp_path / "o"), "--json"])
    assert args.handler(args) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert [r["controller"] for r in doc["runs"]] == ["pid", "rfpid"]
    assert doc["runs"][0]["rmse_m"] == recordings["pid"][0].metrics["rmse_m"]
    result = recordings["pid"][0]
    expected = hand_metrics(result.samples, load_flight(recordings["pid"][1]).limits)
    assert_close(expected, {k: doc["runs"][0][k] for k in expected}, tol=1e-9)
    assert "[2/2] reading" in captured.err
    assert (tmp_path / "o" / "report.md").exists()


def test_cli_readable_default_out_and_bad_input(recordings, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = parser().parse_args(["analyze", str(recordings["urban"][1])])
    assert args.handler(args) == 0
    out = capsys.readouterr().out
    assert "urban" in out and "RMSE" in out and "report: results/analysis-" in out
    assert len(list((tmp_path / "results").glob("analysis-*/report.md"))) == 1
    bad = tmp_path / "bad.mcap"
    bad.write_text("nope")
    args = parser().parse_args(["analyze", str(bad)])
    with pytest.raises(ConfigFileError, match="not an MCAP file"):
        args.handler(args)


def test_a_recording_with_two_publishers_of_odometry_is_cross_talk_not_a_flight():
    """Finding 3 of issue #12: a recording that holds two plants' odometry analysed 'ok'. Per tick,
    a meaningful message wins over junk, junk alone stays (the metrics then fail), and two different
    meaningful ones are cross-talk."""
    import math

    from nav_msgs.msg import Odometry

    from rfpid_common.ros_interface import fill_odometry
    from rfpid_common.state_estimate import StateEstimate
    from rfpid_experiments.run_analysis import messages_by_tick

    def odom(k, z):
        msg = Odometry()
        fill_odometry(msg, k * 4_000_000, StateEstimate(0.0, (0.0, 0.0, z), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3,
                                                        (0.0,) * 3))
        return msg

    junk = odom(1, 1.0)
    junk.pose.pose.orientation.w = 0.0            # zero quaternion
    off_grid = odom(2, 5.0)
    off_grid.header.stamp.nanosec += 1
    nan_only = odom(3, math.nan)
    by_tick, conflict = messages_by_tick([odom(0, 1.0), odom(0, 1.0), junk, odom(1, 2.0), off_grid, odom(2, 3.0),
                                          nan_only], 4_000_000, "odom")
    assert conflict is None                       # an identical repeat (a re-send) is no conflict
    assert [by_tick[k].pose.pose.position.z for k in (0, 1, 2)] == [1.0, 2.0, 3.0]
    assert math.isnan(by_tick[3].pose.pose.position.z)
    _, conflict = messages_by_tick([odom(0, 1.0), odom(1, 2.0), odom(1, 2.5)], 4_000_000, "odom")
    assert conflict == "two different messages for tick 1"
