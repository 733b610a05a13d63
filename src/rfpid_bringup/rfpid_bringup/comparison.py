"""The paper's experiment: controllers × cases × seeds, flown on paired disturbances.

Every controller flies every case with the same seeds, and a seed fixes the
air-drag sequence, so each comparison is paired: controller A and B meet the
same disturbance. Flights run in parallel worker processes (one per core).

The verdict for each route compares RFPID with PID and with FPID on the 3-D
position RMSE by the paired difference over seeds (mean ± 95 % interval,
Student t): "beat" only when the whole interval is below zero.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

# Two-sided 95 % Student t quantiles t_{0.975, df}, df = 1..30; beyond, the normal 1.96.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
         2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
         2.045, 2.042)

# The paper's Table 3: flight distances [m] of the reference (INPUT) and each controller.
PAPER_TABLE3 = {
    "figure8": {"INPUT": 6.5860, "pid": 11.7091, "fpid": 13.2769, "rfpid": 9.8881},
    "saddle": {"INPUT": 15.7399, "pid": 16.6184, "fpid": 17.8612, "rfpid": 16.0779},
    "urban": {"INPUT": 92.3035, "pid": 104.2573, "fpid": 104.7670, "rfpid": 101.6529},
}


def mean_ci95(values: Iterable[float]) -> tuple[float, float]:
    """Mean and half-width of its 95 % confidence interval (Student t; 0 for one value)."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), 0.0
    df = x.size - 1
    t = _T975[df - 1] if df <= len(_T975) else 1.96
    return float(x.mean()), float(t * x.std(ddof=1) / math.sqrt(x.size))


@dataclass(frozen=True)
class FlightJob:
    config_dir: str
    case: str
    controller: str
    seed: int
    duration_s: float | None = None


def fly(job: FlightJob) -> dict:
    """One headless flight → its ``rfpid run --json`` summary (runs in a worker process)."""
    from rfpid_bringup.headless_run import run_flight

    return run_flight(Path(job.config_dir), job.case, job.controller, job.seed, job.duration_s).summary()


def run_grid(jobs: list[FlightJob], workers: int | None = None,
             on_done: Callable[[dict], None] | None = None,
             fly_one: Callable[[FlightJob], dict] = fly) -> list[dict]:
    """Fly ``jobs`` on ``workers`` processes (default: every core); results in job order."""
    workers = workers or os.cpu_count() or 1
    results: list[dict | None] = [None] * len(jobs)
    if workers == 1:
        for i, job in enumerate(jobs):
            results[i] = fly_one(job)
            if on_done:
                on_done(results[i])
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(fly_one, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            if on_done:
                on_done(results[futures[fut]])
    return results  # type: ignore[return-value]


# ---------------------------------------------------------------- tables
def _fmt(mean: float, half: float, digits: int) -> str:
    if math.isnan(mean):
        return "–"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def metric_columns() -> list[tuple[str, str, Callable[[dict], float], int]]:
    """(column title, key, extractor, digits) of the comparison table."""
    return [
        ("reference length [m]", "reference_length_m", lambda r: r["reference_length_m"], 3),
        ("flown length [m]", "flown_length_m", lambda r: r["flown_length_m"], 3),
        ("length ratio", "length_ratio", lambda r: r["length_ratio"], 4),
        ("RMSE 3-D [m]", "rmse_m", lambda r: r["rmse_m"], 4),
        ("RMSE x [m]", "rmse_x_m", lambda r: r["rmse_xyz_m"][0], 4),
        ("RMSE y [m]", "rmse_y_m", lambda r: r["rmse_xyz_m"][1], 4),
        ("RMSE z [m]", "rmse_z_m", lambda r: r["rmse_xyz_m"][2], 4),
        ("max error [m]", "max_error_m", lambda r: r["max_error_m"], 4),
        ("control effort [rad/s]", "control_effort_rms_radps", lambda r: r["control_effort_rms_radps"], 2),
        ("saturation [s]", "saturation_time_s", lambda r: r["saturation_time_s"], 3),
    ]


def aggregate(results: list[dict]) -> dict:
    """{case: {controller: {n, failed, statuses, <key>: (mean, half_width)}}} over seeds."""
    out: dict = {}
    for r in results:
        out.setdefault(r["case"], {}).setdefault(r["controller"], []).append(r)
    table: dict = {}
    for case, by_ctrl in out.items():
        for ctrl, runs in by_ctrl.items():
            ok = [r for r in runs if r["status"] == "ok"]
            row = {"n": len(runs), "failed": len(runs) - len(ok),
                   "failures": sorted({r["status"] for r in runs if r["status"] != "ok"})}
            for _, key, get, _ in metric_columns():
                row[key] = mean_ci95(get(r) for r in ok) if ok else (math.nan, math.nan)
            table.setdefault(case, {})[ctrl] = row
    return table


def paired_rmse_difference(results: list[dict], case: str, a: str, b: str) -> dict | None:
    """RMSE(a) − RMSE(b) paired by seed on ``case``: mean ± 95 % interval, wins of a."""
    by = {(r["controller"], r["seed"]): r for r in results if r["case"] == case and r["status"] == "ok"}
    seeds = sorted(s for (c, s) in by if c == a and (b, s) in by)
    if not seeds:
        return None
    diffs = [by[(a, s)]["rmse_m"] - by[(b, s)]["rmse_m"] for s in seeds]
    mean, half = mean_ci95(diffs)
    return {"n": len(seeds), "mean_m": mean, "half_width_m": half, "wins": sum(d < 0 for d in diffs),
            "relative": mean / np.mean([by[(b, s)]["rmse_m"] for s in seeds])}


def verdicts(results: list[dict]) -> list[str]:
    """Plain sentences: did RFPID beat PID and FPID on each route (RMSE, paired by seed)?"""
    lines = []
    cases = list(dict.fromkeys(r["case"] for r in results))
    controllers = {r["controller"] for r in results}
    for case in cases:
        for other in ("pid", "fpid"):
            if "rfpid" not in controllers or other not in controllers:
                continue
            d = paired_rmse_difference(results, case, "rfpid", other)
            if d is None:
                lines.append(f"{case}: RFPID vs {other.upper()}: no pair of successful flights to compare.")
                continue
            interval = f"{d['mean_m'] * 1000:+.1f} ± {d['half_width_m'] * 1000:.1f} mm ({d['relative'] * 100:+.1f} %)"
            if d["mean_m"] + d["half_width_m"] < 0:
                verdict = "RFPID beat"
            elif d["mean_m"] - d["half_width_m"] > 0:
                verdict = "RFPID did NOT beat (it was worse than)"
            else:
                verdict = "RFPID did not clearly beat (no significant difference from)"
            lines.append(f"{case}: {verdict} {other.upper()} on position RMSE: paired difference {interval}, "
                         f"lower on {d['wins']}/{d['n']} seeds.")
    return lines


def markdown_report(results: list[dict], title: str = "Comparison of PID, FPID and RFPID") -> str:
    """Table 3 beside ours, the metric table (mean ± 95 % interval over seeds), the verdicts."""
    table = aggregate(results)
    seeds = sorted({r["seed"] for r in results})
    lines = [f"# {title}", "",
             f"Headless flights, seeds {seeds[0]}–{seeds[-1]} ({len(seeds)} per controller and route); the same seed "
             "gives every controller the same air-drag sequence. Values are mean ± 95 % interval over seeds "
             "(Student t).", ""]
    lines += ["## Table 3: flight distance", "",
              "The paper's lengths come from an unstated time scale of eq. (28)-(29) (see README), so compare the "
              "ratio flown / reference, not the metres.", "",
              "| route | controller | paper: flown [m] | paper: ratio | ours: reference [m] | ours: flown [m] | ours: ratio |",
              "|---|---|---|---|---|---|---|"]
    for case, by_ctrl in table.items():
        paper = PAPER_TABLE3.get(case, {})
        for ctrl in ("pid", "fpid", "rfpid"):
            if ctrl not in by_ctrl:
                continue
            row = by_ctrl[ctrl]
            p_flown = paper.get(ctrl)
            p_ratio = f"{p_flown / paper['INPUT']:.4f}" if p_flown else "–"
            lines.append(f"| {case} | {ctrl.upper()} | {p_flown if p_flown else '–'} | {p_ratio} | "
                         f"{_fmt(*row['reference_length_m'], 3)} | {_fmt(*row['flown_length_m'], 3)} | "
                         f"{_fmt(*row['length_ratio'], 4)} |")
        if paper:
            lines.append(f"| {case} | INPUT | {paper['INPUT']} | 1.0000 | | | |")
    cols = metric_columns()
    lines += ["", "## Tracking metrics", "",
              "| route | controller | ok/flown | " + " | ".join(c[0] for c in cols[2:]) + " |",
              "|---|---|---|" + "---|" * len(cols[2:])]
    for case, by_ctrl in table.items():
        for ctrl in ("pid", "fpid", "rfpid"):
            if ctrl not in by_ctrl:
                continue
            row = by_ctrl[ctrl]
            cells = " | ".join(_fmt(*row[key], digits) for _, key, _, digits in cols[2:])
            lines.append(f"| {case} | {ctrl.upper()} | {row['n'] - row['failed']}/{row['n']} | {cells} |")
    failures = [(case, ctrl, row["failures"]) for case, by in table.items() for ctrl, row in by.items() if row["failed"]]
    if failures:
        lines += ["", "Failed flights:"] + [f"- {case} {ctrl.upper()}: {'; '.join(f)}" for case, ctrl, f in failures]
    lines += ["", "## Did RFPID beat PID and FPID?", ""] + [f"- {v}" for v in verdicts(results)]
    return "\n".join(lines) + "\n"
