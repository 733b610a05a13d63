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
from typing import Callable

import numpy as np

from rfpid_experiments.analysis_report import comparison_table, paper_comparison_table, summarise

@dataclass(frozen=True)
class FlightJob:
    config_dir: str
    case: str
    controller: str
    seed: int
    duration_s: float | None = None


def fly(job: FlightJob) -> dict:
    """One headless flight → its ``rfpid run --json`` summary (runs in a worker process)."""
    from rfpid_experiments.headless_run import run_flight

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


def paired_rmse_difference(results: list[dict], case: str, a: str, b: str) -> dict | None:
    """RMSE(a) − RMSE(b) paired by seed on ``case``: mean ± 95 % interval, wins of a."""
    by = {(r["controller"], r["seed"]): r for r in results if r["case"] == case and r["status"] == "ok"}
    seeds = sorted(s for (c, s) in by if c == a and (b, s) in by)
    if not seeds:
        return None
    diffs = [by[(a, s)]["rmse_m"] - by[(b, s)]["rmse_m"] for s in seeds]
    mean, half = summarise(diffs)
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
            if not math.isfinite(d["half_width_m"]):
                interval = f"{d['mean_m'] * 1000:+.1f} mm ({d['relative'] * 100:+.1f} %; one seed, no interval)"
            half = d["half_width_m"] if math.isfinite(d["half_width_m"]) else math.inf  # one seed: no interval
            if d["mean_m"] + half < 0:
                verdict = "RFPID beat"
            elif d["mean_m"] - half > 0:
                verdict = "RFPID did NOT beat (it was worse than)"
            else:
                verdict = "RFPID did not clearly beat (no significant difference from)"
            lines.append(f"{case}: {verdict} {other.upper()} on position RMSE: paired difference {interval}, "
                         f"lower on {d['wins']}/{d['n']} seeds.")
    return lines


def markdown_report(results: list[dict], title: str = "Comparison of PID, FPID and RFPID",
                    how: str = "Headless flights") -> str:
    """Table 3 beside ours per route, the metric table (mean ± 95 % interval over seeds), the verdicts."""
    seeds = sorted({r["seed"] for r in results})
    cases = list(dict.fromkeys(r["case"] for r in results))
    lines = [f"# {title}", "",
             f"{how}, seeds {seeds[0]}–{seeds[-1]} ({len(seeds)} per controller and route); the same seed gives "
             "every controller the same air-drag sequence. Values are mean ± 95 % interval over seeds (Student t).",
             "", "## Table 3: flight distance", "",
             "The paper's lengths come from an unstated time scale of eq. (28)-(29) (see README), so compare the "
             "ratio flown / reference, not the metres.", ""]
    for case in cases:
        lines += [f"### {case}", "", paper_comparison_table(results, case), ""]
    lines += ["## Tracking metrics", "", comparison_table(results), ""]
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        lines += ["Failed flights (left out of the tables):", ""]
        lines += [f"- {r['case']} {r['controller'].upper()} seed {r['seed']}: {r['status']}" for r in failed]
        lines.append("")
    lines += ["## Did RFPID beat PID and FPID?", ""] + [f"- {v}" for v in verdicts(results)]
    return "\n".join(lines) + "\n"
