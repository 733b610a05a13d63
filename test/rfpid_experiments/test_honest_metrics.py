"""Honest metrics: a summary never carries a NaN or an infinity, a flight whose metrics cannot be
computed fails with a reason, and reports count failed flights per cell instead of averaging them.

Regressions (adversarial probe):
* NaN / inf injected on a topic left the flight "ok" while the launch JSON said ``"rmse_m": Infinity``;
* ``rfpid run --duration 0.001`` printed ``"length_ratio": NaN``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections import Counter

import numpy as np
import pytest
from recorded_flight import write_recording
from repo_paths import CONFIG_DIR

from rfpid_bringup.cli import main
from rfpid_bringup.cli_support import print_summary, to_json
from rfpid_experiments import scenario_report
from rfpid_experiments.analysis_report import aggregate, comparison_table, write_report
from rfpid_experiments.comparison import markdown_report
from rfpid_experiments.flight_metrics import ActuatorLimits, FlightSamples
from rfpid_experiments.flight_outcome import finite_or_none, judge_flight
from rfpid_experiments.headless_run import run_flight
from rfpid_experiments.run_analysis import analyze, load_flight
from rfpid_experiments.statistics import failure_counts, failure_kind, outcome_text, paired_comparisons, usable
from rfpid_sim.tracking_envelope import TrackingEnvelope

LIMITS = ActuatorLimits(1000.0, 1.0, 20.0, 500.0)


def strict_json(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (which JSON does not have)."""
    def refuse(name):
        raise AssertionError(f"non-finite number {name} in JSON")
    return json.loads(text, parse_constant=refuse)


def hover(n: int, dt: float = 0.004) -> FlightSamples:
    t = dt * np.arange(n)
    ref = np.column_stack([0.1 * t, np.zeros(n), np.ones(n)])
    return FlightSamples(t_s=t, position_m=ref.copy(), reference_m=ref, euler_rad=np.zeros((n, 3)),
                         euler_setpoint_rad=np.zeros((n, 3)), rotor_command_radps=np.full((n, 4), 500.0),
                         thrust_setpoint_n=np.full(n, 10.0))


# ------------------------------------------------------------------ a flight too short for a reference length

def test_a_flight_shorter_than_one_tick_reports_a_null_length_ratio(capsys):
    # 0.001 s rounds to 0 ticks of 4 ms: one sample at t = 0, no path, so no ratio (null), and
    # the flight still reports: status ok, lengths 0, errors of the one sample.
    code = main(["run", "--case", "figure8", "--duration", "0.001", "--json", "--config-dir", str(CONFIG_DIR)])
    out = strict_json(capsys.readouterr().out)
    assert code == 0 and out["status"] == "ok"
    assert out["length_ratio"] is None
    assert out["reference_length_m"] == 0.0 and out["flown_length_m"] == 0.0 and out["sim_duration_s"] == 0.0
    assert main(["run", "--case", "figure8", "--duration", "0.001", "--config-dir", str(CONFIG_DIR)]) == 0
    text = capsys.readouterr().out
    assert "length ratio (flown/ref)" in text and "— (the reference did not move)" in text
    assert "nan" not in text.lower() and "inf" not in text.lower()


# ------------------------------------------------------------------ non-finite samples fail the flight

def test_a_non_finite_sample_fails_the_flight_naming_the_metrics_and_the_sample():
    s = hover(500)
    ref = s.reference_m.copy()
    ref[300] = [math.inf, 0.0, 1.0]                       # t = 1.200 s
    bad = dataclasses.replace(s, reference_m=ref)
    out = judge_flight("ok", bad, TrackingEnvelope(), LIMITS)
    # (length_ratio = flown / inf = 0 is finite; the flight fails on the others.)
    assert out.status == ("metrics not computable: non-finite reference_length_m, rmse_m, rmse_xyz_m, "
                          "max_error_m (first non-finite sample: reference at t=1.200 s)")
    # a failed flight has no metrics at all: every key there, every value None
    assert out.metrics == dict.fromkeys(judge_flight("ok", s, TrackingEnvelope(), LIMITS).metrics)
    to_json(out.metrics)                                  # nothing non-finite left
    # A NaN in the rotor command: effort only.
    cmd = s.rotor_command_radps.copy()
    cmd[10, 2] = math.nan
    out = judge_flight("ok", dataclasses.replace(s, rotor_command_radps=cmd), TrackingEnvelope(), LIMITS)
    assert out.status == ("metrics not computable: non-finite control_effort_rms_radps "
                          "(first non-finite sample: rotor command at t=0.040 s)")
    # An already failed flight keeps its reason, and has no metrics although its samples are finite.
    assert judge_flight("crashed: hit the ground at 3.00 m/s at t=0.900 s", bad, TrackingEnvelope(),
                        LIMITS).status.startswith("crashed")
    crashed = judge_flight("crashed: hit the ground at 3.00 m/s at t=0.900 s", s, TrackingEnvelope(), LIMITS)
    assert crashed.metrics and all(value is None for value in crashed.metrics.values())
    assert judge_flight("ok", s, TrackingEnvelope(), LIMITS).metrics["rmse_m"] == 0.0
    # No samples at all: nothing to compute.
    assert judge_flight("ok", None, TrackingEnvelope(), LIMITS).status == "metrics not computable: no samples"


class InjectedRoute:
    """The route, but its reference at one instant is infinite (what a rogue publisher injected)."""

    def __init__(self, route, t_bad_s: float):
        self.route, self.t_bad_s = route, t_bad_s

    def sample(self, t_s):
        r = self.route.sample(t_s)
        if abs(t_s - self.t_bad_s) < 1e-9:
            return dataclasses.replace(r, position_m=np.array([math.inf, 0.0, 1.0]))
        return r

    def __getattr__(self, name):
        return getattr(self.route, name)


def test_an_injected_infinite_reference_fails_the_recorded_flight_instead_of_rmse_infinity(tmp_path):
    """The recording the graph leaves when a reference of +inf got in at t = 1 s (the launcher's
    monitor builds its samples with the same run_analysis.flight_samples): the plant flew on,
    "ok", and the metrics used to come out infinite under status ok."""
    result = run_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=2.0)
    assert result.status == "ok"
    injected = dataclasses.replace(result, setup=dataclasses.replace(result.setup,
                                                                     route=InjectedRoute(result.setup.route, 1.0)))
    path = write_recording(injected, tmp_path / "injected.mcap")
    flight = load_flight(path)
    assert flight.status == "ok"                          # what the plant said
    analysed = analyze(flight)
    assert analysed["status"].startswith("metrics not computable: non-finite reference_length_m, "
                                         "rmse_m, rmse_xyz_m, max_error_m")
    assert analysed["status"].endswith("(first non-finite sample: reference at t=1.000 s)")
    assert analysed["rmse_m"] is None and analysed["max_error_m"] is None
    strict_json(to_json(finite_or_none(analysed)))
    # A report of it counts it as failed, never averages it, and prints no NaN or infinity.
    (entry,) = aggregate([analysed])
    assert entry["runs_used"] == 0 and entry["failed_kinds"] == {"metrics not computable": 1}
    files = write_report([flight], tmp_path / "report", [analysed])
    text = files["report"].read_text()
    assert "0 ok / 1 failed (metrics not computable 1)" in text
    assert not re.search(r"\b(nan|inf|infinity)\b", text, re.IGNORECASE)
    strict_json(files["json"].read_text())


def test_launch_summaries_never_carry_a_non_finite_number():
    from rfpid_bringup.launcher import LaunchResult, VehicleResult
    from rfpid_experiments.flight_setup import load_run_setup

    setup = load_run_setup(CONFIG_DIR, "figure8", "pid", 0, 1.0)
    s = hover(10)
    vehicles = [VehicleResult("", "ok", s, {"rmse_m": 0.5, "length_ratio": 1.0, "rmse_xyz_m": [0.1, 0.2, 0.3]},
                              {"state": "ok", "real_time_factor": math.inf, "period_p50_ms": math.nan}),
                VehicleResult("/uav2", "lost track: tracking error above 5 m for 1 s from t=0.100 s", s,
                              {"rmse_m": math.inf}, {"state": "ok"})]
    summaries = LaunchResult(setup, vehicles, CONFIG_DIR, 0, 1.0).summaries()
    doc = strict_json(to_json(summaries))
    assert doc[0]["rmse_m"] == 0.5 and doc[0]["real_time_factor"] is None and doc[0]["period_p50_ms"] is None
    assert doc[1]["rmse_m"] is None and doc[1]["status"].startswith("lost track")


def test_one_list_of_usable_statuses():
    from rfpid_experiments import flight_outcome, statistics

    assert flight_outcome.USABLE_STATUSES == statistics.USABLE_STATUSES == ("ok", "unknown")
    assert flight_outcome.NOT_COMPUTABLE == statistics.NOT_COMPUTABLE


def test_to_json_refuses_nan_and_infinity():
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError):
            to_json({"rmse_m": bad})
    assert to_json({"rmse_m": None}) == '{"rmse_m": null}'


def test_print_summary_shows_null_metrics_as_dashes(capsys):
    summary = {"case": "figure8", "controller": "pid", "seed": 0, "sim_duration_s": 0.0, "status": "ok",
               "reference_length_m": 0.0, "flown_length_m": 0.0, "length_ratio": None, "rmse_m": 0.0,
               "rmse_xyz_m": [0.0, 0.0, 0.0], "max_error_m": 0.0, "attitude_error_range_rad": None,
               "control_effort_rms_radps": None, "saturation_time_s": 0.0, "min_obstacle_distance_m": None}
    print_summary(summary)
    text = capsys.readouterr().out
    assert "length ratio (flown/ref)" in text and "control effort (RMS rotor cmd - hover)  —" in text
    assert "nan" not in text.lower()


# ------------------------------------------------------------------ reports count failures per cell

def row(case, controller, seed, rmse, status="ok", scenario="nominal"):
    return {"case": case, "controller": controller, "scenario": scenario, "seed": seed, "init_seed": seed,
            "status": status, "rmse_m": rmse if status == "ok" else None,
            "max_error_m": 2 * rmse if status == "ok" else None,
            "control_effort_rms_radps": 10.0 if status == "ok" else None,
            "saturation_time_s": 0.0 if status == "ok" else None, "length_ratio": 1.0 if status == "ok" else None,
            "reference_length_m": 10.0 if status == "ok" else None, "flown_length_m": 10.0 if status == "ok" else None,
            "rmse_xyz_m": [rmse, 0.0, 0.0] if status == "ok" else None, "attitude_error_range_rad": None}


LOST = "lost track: tracking error above 5 m for 1 s from t=3.204 s (6.00 m at t=4.204 s)"
VOLUME = "left the flight volume: y=-20.03 m outside [-20, 100] at t=23.264 s"


def grid():
    """6 seeds of PID and FPID on the figure-8; FPID loses track on seeds 2 and 5 and leaves the
    volume on seed 4 (its RMSE there would be enormous: never averaged)."""
    rows = []
    for seed in range(1, 7):
        rows.append(row("figure8", "pid", seed, 0.30 + 0.01 * seed))
        status = {2: LOST, 5: LOST, 4: VOLUME}.get(seed, "ok")
        rows.append(row("figure8", "fpid", seed, 0.20 + 0.01 * seed, status))
    return rows


def test_failure_kinds_and_the_outcome_text():
    assert failure_kind("ok") is None and failure_kind("unknown") is None
    assert failure_kind(LOST) == "lost track" and failure_kind(VOLUME) == "left the flight volume"
    assert failure_kind("graph: node 'plant' died (-9)") == "graph"
    fpid = [r for r in grid() if r["controller"] == "fpid"]
    assert failure_counts(fpid) == Counter({"lost track": 2, "left the flight volume": 1})
    assert outcome_text(fpid) == "3 ok / 3 failed (lost track 2, left the flight volume 1)"
    assert outcome_text([r for r in grid() if r["controller"] == "pid"]) == "6 ok"
    # "ok" with a missing or non-finite metric is no usable flight either.
    odd = [row("saddle", "pid", 1, 0.3), dict(row("saddle", "pid", 2, 0.3), rmse_m=math.inf)]
    assert not usable(odd[1], "rmse_m") and outcome_text(odd) == "1 ok / 1 failed (metrics not computable 1)"


def test_the_comparison_counts_failed_flights_per_cell_and_averages_only_the_ok_ones():
    rows = grid()
    (pid, fpid) = sorted(aggregate(rows), key=lambda e: e["controller"] != "pid")
    assert (fpid["runs"], fpid["runs_used"]) == (6, 3)
    assert fpid["failed_kinds"] == {"lost track": 2, "left the flight volume": 1}
    # Mean over seeds 1, 3, 6 only: (0.21 + 0.23 + 0.26) / 3.
    assert fpid["rmse_m"][0] == pytest.approx((0.21 + 0.23 + 0.26) / 3, abs=1e-12)
    table = comparison_table(rows)
    assert "| 3 ok / 3 failed (lost track 2, left the flight volume 1): 1, 3, 6; failed: 2, 4, 5 |" in table
    assert "| 6 ok: 1, 2, 3, 4, 5, 6 |" in table
    report = markdown_report(rows)
    assert "Failed flights, 3 of 12 (lost track 2, left the flight volume 1), left out of the tables" in report
    assert f"- figure8 FPID seed 2: {LOST}" in report


def test_paired_tests_drop_a_pair_where_either_flight_failed_and_say_how_many():
    rows = grid()
    rows[0] = row("figure8", "pid", 1, 0.31, LOST)       # PID seed 1 lost track too
    (cell,) = paired_comparisons(rows)
    assert cell.sample.pairs == ((3, 3), (6, 6))
    assert cell.sample.dropped == 4 and (cell.sample.failed_a, cell.sample.failed_b) == (3, 1)
    assert cell.difference.n == 2
    # The differences of seeds 3 and 6 only: 0.23 − 0.33, 0.26 − 0.36.
    assert cell.difference.mean == pytest.approx(-0.10, abs=1e-12)
    report = markdown_report(rows)
    assert "4 pairs dropped (failed flights: FPID 3, PID 1)" in report
    assert "| figure8 | FPID vs PID | 2 | 4 |" in report


def test_paired_cells_as_json_have_no_nan():
    rows = [row("urban", "fpid", 1, 0.5), row("urban", "pid", 1, 0.4)]   # one pair: no interval (NaN)
    (cell,) = paired_comparisons(rows)
    assert math.isnan(cell.difference.half_width)
    doc = strict_json(json.dumps(cell.as_dict()))
    assert doc["difference"]["half_width"] is None and doc["difference"]["mean"] == pytest.approx(0.1)


def test_the_scenario_report_counts_failed_flights_by_kind():
    rows = [dict(r, scenario="windy") for r in grid()] + grid()
    table_rows = scenario_report.aggregate(rows)
    windy_fpid = next(r for r in table_rows if (r["scenario"], r["controller"]) == ("windy", "fpid"))
    assert (windy_fpid["n"], windy_fpid["ok"]) == (6, 3)
    assert windy_fpid["failed_kinds"] == {"lost track": 2, "left the flight volume": 1}
    assert windy_fpid["rmse_m"][0] == pytest.approx((0.21 + 0.23 + 0.26) / 3, abs=1e-12)
    table = scenario_report.metrics_table(table_rows)
    assert "| windy | figure8 | FPID | 3 ok / 3 failed (lost track 2, left the flight volume 1) |" in table
    assert "| nominal | figure8 | PID | 6 ok |" in table
