"""The scenario × controller report of ``rfpid compare --scenarios …``: where does adaptation pay?

For every scenario (``config/scenarios/``), route and controller: RMSE, maximum error, control
effort and time at saturation as mean ± 95 % Student-t interval over the paired seeds, the
failed flights counted; a figure of RMSE bars with their intervals per scenario (one panel per
route); and per scenario one sentence on whether FPID / RFPID beat the fixed-gain PID and the
PID with feed-forward there, from paired tests (per-seed differences, Wilcoxon signed-rank,
Holm-corrected over every test of the report: :mod:`rfpid_experiments.statistics`).

A flight is paired with another when it has the same scenario, route, seed and initialisation
seed: the same disturbance, the same noise, the same initial network.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

from rfpid_experiments.analysis_report import case_sort_key, markdown_table
from rfpid_experiments.comparison import METRIC_UNITS, paired_table
from rfpid_experiments.flight_plots import DPI, controller_colours, controller_order, display_name
from rfpid_experiments.scenarios import REPORT_ORDER, Scenario
from rfpid_experiments.statistics import (
    ALPHA,
    BETTER,
    NO_DIFFERENCE,
    WORSE,
    Comparison,
    PairedCell,
    failure_counts,
    outcome_text,
    paired_comparisons,
    pairs_needed,
    smallest_wilcoxon_p,
    t_interval,
    usable,
)

SCENARIO_COMPARISONS: tuple[Comparison, ...] = (
    Comparison("fpid", "pid", "does fuzzy scheduling beat fixed gains here?"),
    Comparison("rfpid", "pid", "does RFPID beat fixed gains here?"),
    Comparison("rfpid", "fpid", "does RBF compensation add to fuzzy scheduling here?"),
    Comparison("fpid", "pid_ff", "does fuzzy scheduling beat the feed-forward cascade here?"),
    Comparison("rfpid", "pid_ff", "does RFPID beat the feed-forward cascade here?"),
    Comparison("pid_ff", "pid", "does feed-forward help the fixed-gain cascade here?"),
    Comparison("rfpid_ff", "pid_ff", "does RFPID beat the feed-forward cascade once it has feed-forward too?"),
    Comparison("se3", "pid_ff", "does SE(3) control beat the feed-forward cascade here?"),
    # the adaptive laws the field flies against the best non-adaptive baselines
    Comparison("indi", "pid_ff", "does INDI beat the feed-forward cascade here?"),
    Comparison("indi", "se3", "does INDI beat SE(3) control here?"),
    Comparison("pid_ff_l1", "pid_ff", "does L1 augmentation improve the feed-forward cascade here?"),
    Comparison("pid_ff_l1", "se3", "does the L1-augmented cascade beat SE(3) control here?"),
    Comparison("se3_l1", "se3", "does L1 augmentation improve SE(3) control here?"),
    Comparison("se3_l1", "pid_ff", "does L1-augmented SE(3) beat the feed-forward cascade here?"),
    Comparison("rfpid_ff", "se3", "does RFPID with feed-forward beat SE(3) control here?"),
    # leakage against the paper's update laws
    Comparison("rfpid_sigma", "rfpid", "does sigma-modification improve RFPID here?"),
    Comparison("rfpid_emod", "rfpid", "does e-modification improve RFPID here?"),
    Comparison("rfpid_sigma_ff", "rfpid_ff", "does sigma-modification improve RFPID with feed-forward here?"),
    Comparison("rfpid_emod_ff", "rfpid_ff", "does e-modification improve RFPID with feed-forward here?"),
)
# The questions of the per-scenario sentence: the paper's adaptive controllers against the baselines
# (and RFPID against FPID: does the RBF network add anything to the fuzzy schedule?).
VERDICT_PAIRS = (("fpid", "pid"), ("rfpid", "pid"), ("rfpid", "fpid"), ("fpid", "pid_ff"), ("rfpid", "pid_ff"),
                 ("rfpid_ff", "pid_ff"), ("rfpid_ff", "se3"), ("indi", "pid_ff"), ("indi", "se3"),
                 ("pid_ff_l1", "pid_ff"), ("pid_ff_l1", "se3"), ("se3_l1", "se3"), ("se3_l1", "pid_ff"),
                 ("rfpid_sigma", "rfpid"), ("rfpid_emod", "rfpid"), ("rfpid_sigma_ff", "rfpid_ff"),
                 ("rfpid_emod_ff", "rfpid_ff"))
TABLE_METRICS = ("rmse_m", "rmse_after_takeoff_m", "max_error_m", "control_effort_rms_radps", "saturation_time_s")
#: The two windows every verdict is given on: the whole flight, and the tracking phase after the take-off.
VERDICT_METRICS = ("rmse_m", "rmse_after_takeoff_m")
SEPARATOR = " · "


def cell_key(scenario: str, case: str) -> str:
    """The pairing cell of a flight: scenario and route (what ``paired_comparisons`` calls a case)."""
    return f"{scenario}{SEPARATOR}{case}"


def scenario_sort_key(name: str) -> tuple:
    return (REPORT_ORDER.index(name) if name in REPORT_ORDER else len(REPORT_ORDER), name)


def _scenarios(results: Sequence[dict]) -> list[str]:
    return sorted({r.get("scenario", "nominal") for r in results}, key=scenario_sort_key)


def _cases(results: Sequence[dict]) -> list[str]:
    return sorted({r["case"] for r in results}, key=case_sort_key)


def paired_cells(results: Sequence[dict], comparisons: Sequence[Comparison] = SCENARIO_COMPARISONS,
                 metric: str = "rmse_m", alpha: float = ALPHA) -> list[PairedCell]:
    """Every (scenario, route, pair) whose controllers both flew: one Holm family over all of them."""
    keyed = [{**r, "case": cell_key(r.get("scenario", "nominal"), r["case"])} for r in results]
    order = [cell_key(s, c) for s in _scenarios(results) for c in _cases(results)]
    present = {r["case"] for r in keyed}
    return paired_comparisons(keyed, comparisons, metric, alpha, [k for k in order if k in present])


def aggregate(results: Sequence[dict]) -> list[dict]:
    """Per (scenario, route, controller): flights ``n``, usable flights ``ok`` (a usable status and a
    finite RMSE), the failed ones by kind (``failed_kinds``: {kind: n}; ``outcome``: "15 ok / 1 failed
    (lost track 1)") and (mean, half-width) per metric over the flights where it counts."""
    rows = []
    controllers = controller_order({r["controller"] for r in results})
    for scenario in _scenarios(results):
        for case in _cases(results):
            for ctrl in controllers:
                runs = [r for r in results if r.get("scenario", "nominal") == scenario and r["case"] == case
                        and r["controller"] == ctrl]
                if not runs:
                    continue
                row = {"scenario": scenario, "case": case, "controller": ctrl, "n": len(runs),
                       "ok": sum(usable(r, "rmse_m") for r in runs), "failed_kinds": dict(failure_counts(runs)),
                       "outcome": outcome_text(runs)}
                for m in TABLE_METRICS:
                    row[m] = t_interval([float(r[m]) for r in runs if usable(r, m)])
                rows.append(row)
    return rows


def _cell(value: tuple[float, float], metric: str) -> str:
    _, scale, _ = METRIC_UNITS[metric]
    mean, half = value
    if math.isnan(mean):
        return "—"
    digits = 0 if scale == 1000.0 else 2 if metric != "saturation_time_s" else 3
    if math.isnan(half):
        return f"{mean * scale:.{digits}f}"
    return f"{mean * scale:.{digits}f} ± {half * scale:.{digits}f}"


def metrics_table(rows: Sequence[dict]) -> str:
    header = ("scenario", "route", "controller", "flights") + tuple(
        f"{METRIC_UNITS[m][0]} [{METRIC_UNITS[m][2]}]" for m in TABLE_METRICS)
    body = [[r["scenario"], r["case"], display_name(r["controller"]), r["outcome"]]
            + [_cell(r[m], m) for m in TABLE_METRICS] for r in rows]
    return markdown_table(header, body, right_from=3)


def _mm(x: float) -> str:
    return f"{x * 1000.0:+.0f} mm"


def scenario_sentence(scenario: str, cells: Sequence[PairedCell]) -> str:
    """What the data support in one scenario: for each adaptive controller vs each baseline, the
    routes where it is better, worse, or not distinguishable (with the mean paired difference)."""
    mine = [c for c in cells if c.case.startswith(scenario + SEPARATOR)]
    parts = []
    for a, b in VERDICT_PAIRS:
        pair = [c for c in mine if (c.comparison.a, c.comparison.b) == (a, b)]
        if not pair:
            continue
        groups: dict[str, list[str]] = {BETTER: [], WORSE: [], NO_DIFFERENCE: [], "untested": []}
        for c in pair:
            route = c.case.split(SEPARATOR, 1)[1]
            if c.difference is None or c.holm_p is None:
                groups["untested"].append(route)
            else:
                groups[c.verdict if c.verdict in groups else NO_DIFFERENCE].append(
                    f"{route} ({_mm(c.difference.mean)}, Holm p = {c.holm_p:.2g})")
        said = []
        if groups[BETTER]:
            said.append("beats it on " + ", ".join(groups[BETTER]))
        if groups[WORSE]:
            said.append("is worse on " + ", ".join(groups[WORSE]))
        if groups[NO_DIFFERENCE]:
            said.append("is not distinguishable on " + ", ".join(groups[NO_DIFFERENCE]))
        if groups["untested"]:
            said.append("is untested (too few paired flights) on " + ", ".join(groups["untested"]))
        parts.append(f"{display_name(a)} vs {display_name(b)}: " + "; ".join(said))
    if not parts:
        return f"**{scenario}**: no adaptive controller was flown beside PID or PID+FF here."
    lead = []
    for a, b in VERDICT_PAIRS:
        pair = [c for c in mine if (c.comparison.a, c.comparison.b) == (a, b)]
        if pair and not any(c.reachable() for c in pair):   # 0 of n would read as a finding
            lead.append(f"{display_name(a)} vs {display_name(b)}: too few pairs for a verdict")
        elif pair:
            won = sum(c.verdict == BETTER for c in pair)
            lead.append(f"{display_name(a)} beats {display_name(b)} on {won}/{len(pair)} routes")
    return f"**{scenario}**: " + ", ".join(lead) + ". " + ". ".join(parts) + "."


def plot_scenarios(rows: Sequence[dict], path: Path, metric: str = "rmse_m") -> Path:
    """:func:`scenario_figure` saved to ``path``."""
    fig = scenario_figure(rows, metric)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def scenario_figure(rows: Sequence[dict], metric: str = "rmse_m"):
    """RMSE bars (mean, 95 % interval) per scenario, one bar per controller, one panel per route, on a
    linear axis from zero; the title wrapped to the figure's width."""
    from matplotlib.figure import Figure

    label, scale, unit = METRIC_UNITS[metric]
    cases = sorted({r["case"] for r in rows}, key=case_sort_key)
    scenarios = sorted({r["scenario"] for r in rows}, key=scenario_sort_key)
    controllers = controller_order({r["controller"] for r in rows})
    colours = controller_colours(controllers)
    fig = Figure(figsize=(max(7.0, 1.3 * len(scenarios) * max(1, len(controllers)) / 3.0), 3.2 * len(cases)))
    width = 0.8 / max(1, len(controllers))
    for i, case in enumerate(cases):
        ax = fig.add_subplot(len(cases), 1, i + 1)
        for j, ctrl in enumerate(controllers):
            xs, means, halves = [], [], []
            for k, scenario in enumerate(scenarios):
                row = next((r for r in rows if (r["case"], r["scenario"], r["controller"]) == (case, scenario, ctrl)),
                           None)
                if row is None or math.isnan(row[metric][0]):
                    continue
                mean, half = row[metric]
                xs.append(k - 0.4 + width * (j + 0.5))
                means.append(mean * scale)
                halves.append(0.0 if math.isnan(half) else half * scale)
            ax.bar(xs, means, width * 0.92, yerr=halves, capsize=2, color=colours[ctrl], label=display_name(ctrl))
        ax.set_xticks(np.arange(len(scenarios)), scenarios)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.set_ylim(bottom=0.0)   # a linear axis from zero: bar heights compare as the numbers do
        ax.set_title(case, fontsize=10)
        ax.grid(axis="y", which="both", alpha=0.3)
        if i == 0:
            ax.legend(ncol=min(len(controllers), 6), fontsize=8, loc="upper left", frameon=False)
    title = f"{label} per scenario: mean and 95 % interval over paired seeds"
    fig.suptitle("\n".join(textwrap.wrap(title, max(30, int(fig.get_figwidth() * 11)))), fontsize=10)
    fig.tight_layout()
    return fig


def markdown_report(results: Sequence[dict], scenarios: Sequence[Scenario], out: Path | None = None,
                    how: str = "Headless flights", preamble: str = "", alpha: float = ALPHA,
                    cells: Sequence[PairedCell] | None = None,
                    cells_after_takeoff: Sequence[PairedCell] | None = None) -> str:
    """The report (see the module docstring); with ``out``, the figure is written there too.
    ``cells`` / ``cells_after_takeoff``: the :func:`paired_cells` of ``results`` on the whole-flight
    RMSE and on the RMSE after take-off, when the caller has them already."""
    rows = aggregate(results)
    cells = paired_cells(results, alpha=alpha) if cells is None else cells
    if cells_after_takeoff is None:
        cells_after_takeoff = paired_cells(results, metric="rmse_after_takeoff_m", alpha=alpha)
    units = {(r.get("seed"), r.get("init_seed", r.get("seed"))) for r in results}
    lines = ["# Scenario × controller comparison", "",
             f"{how}, {len(units)} paired seeds per scenario, route and controller: the same seed gives every "
             "controller the same drag sequence, turbulence and sensor noise. Controllers fly the parameters "
             "they were tuned with on the training routes; nothing is tuned on these scenarios.", ""]
    if preamble:
        lines += [preamble.rstrip("\n"), ""]
    lines += ["## Scenarios", "", markdown_table(("scenario", "what the plant does"),
                                                 [[s.name, s.description]
                                                  for s in sorted(scenarios, key=lambda s: scenario_sort_key(s.name))],
                                                 right_from=2), ""]
    for title, window, family in (("Verdicts: the whole flight", "RMSE over the whole flight", cells),
                                  ("Verdicts: after the take-off", "RMSE from the end of the take-off climb plus "
                                   "2 s (the tracking phase)", cells_after_takeoff)):
        m = family[0].family_size if family else 0
        n_max = max((c.difference.n for c in family if c.difference), default=0)
        lines += [f"## {title}", "",
                  f"{window}. A verdict needs a Holm-adjusted Wilcoxon p ≤ {alpha:g} over all {m} paired tests of "
                  "this window; differences are paired means (a − b, negative: a tracks better). With n pairs the "
                  f"two-sided exact Wilcoxon p is at least 2/2ⁿ (n = {n_max}: {smallest_wilcoxon_p(n_max):.3g}), so "
                  f"with m = {m} tests a verdict other than \"not distinguishable\" needs at least "
                  f"{pairs_needed(m, alpha)} pairs.", ""]
        lines += [f"- {scenario_sentence(s, family)}" for s in _scenarios(results)] + [""]
    if out is not None:
        figure = plot_scenarios(rows, Path(out) / "scenario_rmse.png")
        lines += ["## Figure", "", f"![RMSE per scenario]({figure.name})", ""]
    lines += ["## Metrics", "", "Mean ± 95 % Student-t interval over the usable flights of each cell "
              "(failed flights counted by kind in the flights column and left out).", "", metrics_table(rows), ""]
    failed = [r for r in results if not usable(r, "rmse_m")]
    if failed:
        lines += ["Failed flights:", ""] + [f"- {r.get('scenario', 'nominal')} {r['case']} "
                                            f"{display_name(r['controller'])} "
                                            f"seed {r['seed']}: {r['status']}" for r in failed] + [""]
    lines += ["## Paired comparisons", "", "Route column: scenario · route. The whole flight:", "", paired_table(cells),
              "", "After the take-off:", "", paired_table(cells_after_takeoff), ""]
    return "\n".join(lines) + "\n"
