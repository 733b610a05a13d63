"""The analysis report: per-case tables (ours beside the paper's Table 3), figures, JSON (no rclpy).

Reusable pieces (``rfpid compare`` builds its tables from headless runs with them):

* :func:`summarise` — mean and half-width of the 95 % confidence interval of a list of
  numbers (Student t with n − 1 degrees of freedom, from :mod:`rfpid_experiments.statistics`);
* :func:`aggregate` / :func:`comparison_table` — group per-run metric dicts (the keys of
  ``rfpid run --json``) by case and controller and summarise each metric;
* :func:`paper_table3` and :func:`paper_comparison_table` — the paper's flight distances and
  their ratio to the INPUT distance beside our flown / reference ratio. The paper's INPUT
  lengths cannot all be matched by one time scale of eqs. (28)–(29) (docs/architecture.md,
  "Departures from the paper", Time scale of eq. (28)–(29)), so ratios are compared, never raw
  metres.

Which runs count: a run whose ``status`` is ``"ok"`` or ``"unknown"`` (a recording without a
status) and whose RMSE is present and finite; failed runs (any other status: lost track, left
the flight volume, …) are counted per cell by kind ("5 ok / 1 failed (lost track 1)") and
listed, but left out of the means, never averaged with the partial data of a crash.
"""

from __future__ import annotations

import json
import math
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any, Iterable, Sequence

from rfpid_experiments import flight_plots
from rfpid_experiments.flight_metrics import EULER_NAMES
from rfpid_experiments.flight_plots import controller_order, display_name
from rfpid_experiments.run_analysis import RecordedFlight, analyze
from rfpid_experiments.statistics import failure_counts, outcome_text, t_interval, usable
from rfpid_trajectory.routes import CASES

CASE_ORDER = CASES
CASE_TITLES = {"figure8": "Case 1 — figure-8 (eq. 28)", "saddle": "Case 2 — saddle (eq. 29)",
               "urban": "Case 3 — urban route (after the paper's ref. [32])"}


# ------------------------------------------------------------------ statistics

def summarise(values: Iterable[float | None]) -> tuple[float, float]:
    """(mean, half-width of its 95 % confidence interval) over the values that are neither None
    nor NaN: half-width = t₀.₉₇₅(n − 1) · s / √n with s the sample standard deviation
    (:func:`rfpid_experiments.statistics.t_interval`, Student t from ``scipy.stats``); NaN for one
    value, (NaN, NaN) for none."""
    return t_interval([float(v) for v in values if v is not None and not math.isnan(v)])


# ------------------------------------------------------------------ the paper

PAPER_CASE_NUMBER = {"figure8": 1, "saddle": 2, "urban": 3}


def paper_table3() -> dict[str, dict[str, Any]]:
    """Table 3 of the paper (flight distance [m]) per case: ``input_m`` (the reference, "INPUT")
    and ``flown_m`` per controller, with ``ratio`` = flown / INPUT."""
    table = {
        "figure8": (6.5860, {"pid": 11.7091, "fpid": 13.2769, "rfpid": 9.8881}),
        "saddle": (15.7399, {"pid": 16.6184, "fpid": 17.8612, "rfpid": 16.0779}),
        "urban": (92.3035, {"pid": 104.2573, "fpid": 104.7670, "rfpid": 101.6529}),
    }
    return {case: {"case_number": PAPER_CASE_NUMBER[case], "input_m": ref, "flown_m": dict(flown),
                   "ratio": {c: v / ref for c, v in flown.items()}}
            for case, (ref, flown) in table.items()}


def paper_attitude_error_ranges() -> dict[str, dict[str, Any]]:
    """The RFPID Euler-angle tracking-error ranges the paper reads off Fig. 10 (figure-8) and
    Fig. 13 (saddle), as [min, max]; the paper states no unit. ``~0``: "close to 0"."""
    return {
        "figure8": {"start": "t = 0–1 s", "rest": "t = 2–18 s",
                    "start_ranges": {"roll": [-0.39, 0.75], "pitch": [-2.65, 1.4], "yaw": [0.0, 0.042]},
                    "rest_ranges": {"roll": [-0.2, 0.2], "pitch": [-0.2, 0.2], "yaw": "~0"}},
        "saddle": {"start": "t = 0–2 s", "rest": "t = 2–18 s",
                   "start_ranges": {"roll": [-1.36, 1.02], "pitch": [-0.98, 1.96], "yaw": [0.0, 0.066]},
                   "rest_ranges": {"roll": "~0", "pitch": [-0.2, 0.2], "yaw": "~0"}},
    }


# ------------------------------------------------------------------ aggregation

SCALAR_METRICS = ("reference_length_m", "flown_length_m", "length_ratio", "rmse_m", "max_error_m",
                  "control_effort_rms_radps", "saturation_time_s")


def _usable(row: dict) -> bool:
    """Usable status and a finite RMSE (:func:`rfpid_experiments.statistics.usable`)."""
    return usable(row, "rmse_m")


def case_sort_key(case: str) -> tuple:
    return (CASE_ORDER.index(case), "") if case in CASE_ORDER else (len(CASE_ORDER), case)


def group_rows(rows: Sequence[dict]) -> "OrderedDict[tuple[str, str], list[dict]]":
    """Rows grouped by (case, controller): cases in the paper's order, controllers PID, FPID, RFPID first."""
    groups: OrderedDict[tuple[str, str], list[dict]] = OrderedDict()
    for case in sorted({r["case"] for r in rows}, key=case_sort_key):
        in_case = [r for r in rows if r["case"] == case]
        for controller in controller_order({r["controller"] for r in in_case}):
            groups[(case, controller)] = sorted((r for r in in_case if r["controller"] == controller),
                                                key=lambda r: (r.get("seed") is None, r.get("seed")))
    return groups


def aggregate(rows: Sequence[dict]) -> list[dict]:
    """Per (case, controller): seeds, run counts, the failed runs (seed, status) and their count
    by kind (``failed_kinds``: {kind: n}, :func:`rfpid_experiments.statistics.failure_counts`;
    ``outcome``: "5 ok / 1 failed (lost track 1)"), and ``[mean, half-width]`` of every metric over
    the usable runs (``rmse_xyz_m``: one pair per axis); attitude error ranges as the envelope
    [lowest min, highest max] over those runs."""
    out = []
    for (case, controller), group in group_rows(rows).items():
        used = [r for r in group if _usable(r)]
        entry: dict[str, Any] = {
            "case": case, "controller": controller,
            "seeds": [r.get("seed") for r in group],
            "seeds_used": [r.get("seed") for r in used],
            "failed": [{"seed": r.get("seed"), "status": r.get("status")} for r in group if not _usable(r)],
            "runs": len(group), "runs_used": len(used),
            "failed_kinds": dict(failure_counts(group)), "outcome": outcome_text(group),
        }
        for key in SCALAR_METRICS:
            entry[key] = list(summarise(r.get(key) for r in used))
        entry["rmse_xyz_m"] = [list(summarise(r["rmse_xyz_m"][i] for r in used)) for i in range(3)]
        ranges = [r["attitude_error_range_rad"] for r in used if r.get("attitude_error_range_rad")]
        entry["attitude_error_range_rad"] = (
            {n: [min(a[n][0] for a in ranges), max(a[n][1] for a in ranges)] for n in EULER_NAMES}
            if ranges else None)
        out.append(entry)
    return out


def _fmt(pair, digits: int) -> str:
    mean, half = pair
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "—"
    if half is None or math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def _seeds_cell(entry: dict) -> str:
    """"5 ok / 1 failed (lost track 1): 1, 2, 3, 4, 5; failed: 6" — the failures counted by kind,
    their seeds named (the reasons are listed with the runs)."""
    seeds = ", ".join(str(s) for s in entry["seeds_used"]) or "none"
    cell = f"{entry['outcome']}: {seeds}"
    if entry["failed"]:
        cell += "; failed: " + ", ".join(str(f["seed"]) for f in entry["failed"])
    return cell


def _bound(value, digits: int, scale=lambda v: v) -> str:
    """One end of a range, "—" for None (a value the flight could not give)."""
    return "—" if value is None else f"{scale(value):+.{digits}f}"


def _range_cell(ranges: dict | None) -> str:
    if not ranges:
        return "—"
    return " / ".join(f"[{_bound(ranges[n][0], 3)}, {_bound(ranges[n][1], 3)}]" for n in EULER_NAMES)


COMPARISON_HEADER = ("case", "controller", "runs: seeds", "reference length [m]", "flown length [m]",
                     "length ratio", "RMSE 3-D [m]", "RMSE x / y / z [m]", "max error [m]",
                     "attitude error roll / pitch / yaw [rad]", "control effort RMS [rad/s]",
                     "time at saturation [s]")


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]], right_from: int = 0) -> str:
    align = ["---:" if i >= right_from else ":---" for i in range(len(header))]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def comparison_table(rows: Sequence[dict]) -> str:
    """Markdown table of per-run metric dicts (keys of ``rfpid run --json``) grouped by case and
    controller: mean ± 95 % CI half-width over the usable runs (the value alone for one run),
    attitude ranges as the envelope over runs. See :func:`aggregate`."""
    body = []
    for e in aggregate(rows):
        body.append([
            e["case"], display_name(e["controller"]), _seeds_cell(e),
            _fmt(e["reference_length_m"], 3), _fmt(e["flown_length_m"], 3), _fmt(e["length_ratio"], 4),
            _fmt(e["rmse_m"], 4), " / ".join(_fmt(p, 3) for p in e["rmse_xyz_m"]), _fmt(e["max_error_m"], 4),
            _range_cell(e["attitude_error_range_rad"]), _fmt(e["control_effort_rms_radps"], 2),
            _fmt(e["saturation_time_s"], 3),
        ])
    return markdown_table(COMPARISON_HEADER, body, right_from=3)


def paper_comparison_table(rows: Sequence[dict], case: str) -> str:
    """Markdown: the paper's Table 3 for ``case`` (flown, INPUT, their ratio) beside our flown /
    reference ratio (mean ± 95 % CI) for each controller either side has."""
    paper = paper_table3().get(case)
    ours = {e["controller"]: e for e in aggregate([r for r in rows if r["case"] == case])}
    controllers = controller_order(set(ours) | set(paper["flown_m"] if paper else ()))
    body = []
    for c in controllers:
        p_flown = paper["flown_m"].get(c) if paper else None
        e = ours.get(c)
        body.append([
            display_name(c),
            f"{p_flown:.4f}" if p_flown is not None else "—",
            f"{paper['input_m']:.4f}" if paper and p_flown is not None else "—",
            f"{paper['ratio'][c]:.4f}" if p_flown is not None else "—",
            _fmt(e["flown_length_m"], 3) if e else "—",
            _fmt(e["reference_length_m"], 3) if e else "—",
            _fmt(e["length_ratio"], 4) if e else "—",
        ])
    header = ("controller", "paper: flown [m]", "paper: INPUT [m]", "paper: flown / INPUT",
              "ours: flown [m]", "ours: reference [m]", "ours: flown / reference")
    return markdown_table(header, body, right_from=1)


# ------------------------------------------------------------------ the report

def jsonable(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def _triple(values, digits: int, none: str = "—") -> str:
    """x / y / z of ``values``; "—" for a failed flight's (None: it has no metrics)."""
    if values is None:
        return "—"
    return " / ".join(none if v is None else f"{v:.{digits}f}" for v in values)


def _deg_range_cell(ranges: dict | None) -> str:
    if not ranges:
        return "—"
    return " / ".join(f"[{_bound(ranges[n][0], 2, math.degrees)}, {_bound(ranges[n][1], 2, math.degrees)}]"
                      for n in EULER_NAMES)


def _attitude_section(case: str, analyses: list[dict]) -> list[str]:
    split = analyses[0].get("attitude_split_s", 2.0)
    body = []
    for (_, controller), group in group_rows(analyses).items():
        for a in group:
            body.append([display_name(controller), str(a["seed"]),
                         _deg_range_cell(a["attitude_error_range_start_rad"]),
                         _deg_range_cell(a["attitude_error_range_rest_rad"])])
    lines = [f"Roll / pitch / yaw tracking error (setpoint − actual), ranges [min, max] in **degrees** (as in "
             f"the figure; analysis.json holds radians) over t ≤ {split:g} s and "
             f"t > {split:g} s (start window, then tracking), the two phases the paper reads off Figs. 10 and 13.", "",
             markdown_table(("controller", "seed", f"roll / pitch / yaw, t ≤ {split:g} s [deg]",
                        f"roll / pitch / yaw, t > {split:g} s [deg]"), body, right_from=2)]
    paper = paper_attitude_error_ranges().get(case)
    if paper:
        def cell(ranges):
            return " / ".join(f"[{v[0]:+.3f}, {v[1]:+.3f}]" if isinstance(v, list) else v
                              for v in (ranges[n] for n in EULER_NAMES))
        lines += [f"The paper, RFPID only, roll / pitch / yaw (it states no unit; the magnitudes suggest degrees): "
                  f"{paper['start']}: {cell(paper['start_ranges'])}; {paper['rest']}: {cell(paper['rest_ranges'])}.",
                  ""]
    return lines


def _step_section(analyses: list[dict]) -> list[str]:
    body = []
    for (_, controller), group in group_rows(analyses).items():
        for a in group:
            settled = "—" if a["settling_time_s"] is None else _triple(a["settling_time_s"], 2, none="not settled")
            body.append([display_name(controller), str(a["seed"]), _triple(a["settling_band_m"], 3), settled,
                         _triple(a["overshoot_m"], 3), _triple(a["overshoot_percent"], 1)])
    return ["Settling time: from when the position error of an axis stays within the band (5 % of the "
            "route's extent on that axis, at least 5 cm) to the end; \"not settled\": outside it at the end. "
            "Overshoot: how far the flown position leaves the range of the reference (and the take-off "
            "point) on that axis — for a step from rest, the classical overshoot.", "",
            markdown_table(("controller", "seed", "band x / y / z [m]", "settling time x / y / z [s]",
                       "overshoot x / y / z [m]", "overshoot x / y / z [% of extent]"), body, right_from=2)]


def _number(value, fmt: str) -> str:
    """``value`` formatted, "—" when it is missing (None: not recorded, or not finite)."""
    return "—" if value is None else format(value, fmt)


def _adaptive_section(analyses: list[dict]) -> list[str]:
    if not any(v is not None for a in analyses for v in a["final_adaptive_state"].values()):
        return []
    body = []
    for (_, controller), group in group_rows(analyses).items():
        for a in group:
            state = a["final_adaptive_state"]
            gains = state.get("gains") or {}
            cells = []
            for axis in ("x", "y", "z"):
                g = gains.get(axis)
                cells.append("—" if not g else " / ".join(_number(g.get(k), ".3g") for k in ("kp", "ki", "kd")))
            rbf = state.get("rbf") or {}
            jac = " / ".join(_number(rbf.get(a_, {}).get("rbf_jacobian"), ".3g") for a_ in ("x", "y", "z"))
            resets = " / ".join(_number(rbf.get(a_, {}).get("resets"), ".0f") for a_ in ("x", "y", "z"))
            body.append([display_name(controller), str(a["seed"]), *cells, jac, resets])
    return ["Last published state of the position loop: gains in use kp / ki / kd per axis, RBF Jacobian "
            "estimate and identifier resets (— where the topic was not recorded).", "",
            markdown_table(("controller", "seed", "x kp / ki / kd", "y kp / ki / kd", "z kp / ki / kd",
                       "Jacobian x / y / z", "resets x / y / z"), body, right_from=2)]


FIGURES = (("routes", "reference vs flown route, 3-D and top view (Figs. 8, 11, 14)", flight_plots.plot_routes),
           ("axes", "x, y, z against time and tracking error (Figs. 9, 12, 15)", flight_plots.plot_axis_tracking),
           ("euler_error", "Euler-angle tracking error (Figs. 10, 13)", flight_plots.plot_euler_error),
           ("gains", "position-PID gains over time", flight_plots.plot_gains),
           ("rbf", "RBF gain compensation", flight_plots.plot_rbf_state),
           ("telemetry", "control-law telemetry (controller plug-ins)", flight_plots.plot_telemetry))


def write_report(flights: Sequence[RecordedFlight], out_dir: str | Path,
                 analyses: Sequence[dict] | None = None) -> dict[str, Any]:
    """Write ``report.md``, ``analysis.json`` and the PNG figures of every case into ``out_dir``.

    ``analyses``: :func:`~rfpid_experiments.run_analysis.analyze` of each flight, computed if None.
    Returns ``{"report": path, "json": path, "figures": [paths]}``; links in the report are relative."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    analyses = [analyze(f) for f in flights] if analyses is None else list(analyses)
    cases = sorted({f.case for f in flights}, key=case_sort_key)
    figures: dict[str, dict[str, str]] = {}
    generated = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    lines = ["# Flight analysis", "",
             f"Generated {generated} by `rfpid analyze` from {len(flights)} recording(s). Every number comes "
             "from the recordings alone, with the metric code of `rfpid run`.", "",
             "## Recordings", ""]
    rec_body = [[Path(a["file"]).name, a["case"], a.get("scenario", "nominal"), display_name(a["controller"]),
                 str(a["seed"]), a["status"], f"{a['sim_duration_s']:.2f}", str(a["samples"]), str(a["skipped_ticks"]),
                 a["namespace"] or "/"] for a in analyses]
    lines += [markdown_table(("file", "case", "scenario", "controller", "seed", "status", "duration [s]", "samples",
                         "skipped ticks", "namespace"), rec_body, right_from=6)]
    for case in cases:
        in_case = [(f, a) for f, a in zip(flights, analyses) if f.case == case]
        case_flights = [f for f, _ in in_case]
        case_rows = [a for _, a in in_case]
        lines += [f"## {CASE_TITLES.get(case, case)}", "", "### Metrics", "", comparison_table(case_rows),
                  "Mean ± half-width of the 95 % confidence interval over runs (Student t, n − 1 degrees of "
                  "freedom); one run: its value. Attitude error: envelope over runs. Lengths are polylines "
                  "through the per-tick samples; control effort is the RMS of rotor command − hover speed; "
                  "time at saturation counts the ticks with a rotor at 0 or its top speed or the thrust at a "
                  "bound (spin-up included).", ""]
        lines += ["### Flight distance against the paper's Table 3", "",
                  "The paper's INPUT lengths cannot all be met by one time scale of eqs. (28)–(29), so the "
                  "comparison is the ratio flown / reference, not metres.", "",
                  paper_comparison_table(case_rows, case)]
        lines += ["### Attitude tracking error", ""] + _attitude_section(case, case_rows)
        lines += ["### Settling and overshoot", ""] + _step_section(case_rows)
        adaptive = _adaptive_section(case_rows)
        if adaptive:
            lines += ["### Final adaptive state", ""] + adaptive
        lines += ["### Figures", ""]
        figures[case] = {}
        for kind, caption, plot in FIGURES:
            name = f"{case}_{kind}.png"
            written = plot(case_flights, out / name)
            if written is not None:
                figures[case][kind] = name
                lines += [f"**{caption}**", "", f"![{case}: {caption}]({name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    doc = {"generated": generated, "runs": analyses, "aggregates": aggregate(analyses),
           "paper_table3": paper_table3(), "paper_attitude_error_ranges": paper_attitude_error_ranges(),
           "figures": figures}
    json_path = out / "analysis.json"
    json_path.write_text(json.dumps(jsonable(doc), indent=2) + "\n")
    return {"report": report, "json": json_path,
            "figures": [out / n for case in figures.values() for n in case.values()]}


__all__ = ["aggregate", "comparison_table", "jsonable", "paper_attitude_error_ranges", "paper_comparison_table",
           "paper_table3", "summarise", "write_report"]
