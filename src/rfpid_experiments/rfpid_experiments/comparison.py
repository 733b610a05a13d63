"""The paper's experiment: controllers × cases × seeds, flown on paired disturbances.

Every controller flies every case with the same seeds (a disturbance seed and a
controller-initialisation seed), so each comparison is paired: controllers A and B meet the
same disturbance. The flights themselves are :func:`rfpid_experiments.flights.fly_grid`'s.

Which controllers are compared is data (``rfpid_experiments.statistics.DEFAULT_COMPARISONS``:
(a, b, question) pairs); every pair whose controllers both flew a route is one cell, and the
statistics of a cell (paired difference with its t interval, Wilcoxon signed-rank p, Holm
correction over the whole report, effect sizes, verdict) come from
:mod:`rfpid_experiments.statistics`. This module turns them into sentences and tables.
"""

from __future__ import annotations

import math
from typing import Sequence

from rfpid_experiments.analysis_report import case_sort_key, comparison_table, markdown_table, paper_comparison_table
from rfpid_experiments.flight_plots import controller_order, display_name
from rfpid_experiments.statistics import (
    ALPHA,
    BETTER,
    DEFAULT_COMPARISONS,
    WORSE,
    Comparison,
    PairedCell,
    PairedDifference,
    failure_counts,
    pair_by_seed,
    paired_comparisons,
    paired_difference,
    pairing_unit,
    pairs_needed,
    smallest_wilcoxon_p,
    usable,
)

# ------------------------------------------------------------------ paired comparisons

# How a lower-is-better metric is named and shown in sentences and tables: label, scale, unit.
METRIC_UNITS = {"rmse_m": ("position RMSE", 1000.0, "mm"),
                "rmse_after_takeoff_m": ("RMSE after take-off", 1000.0, "mm"),
                "max_error_m": ("maximum error", 1000.0, "mm"),
                "control_effort_rms_radps": ("control effort RMS", 1.0, "rad/s"),
                "saturation_time_s": ("time at saturation", 1.0, "s")}


def paired_rmse_difference(results: list[dict], case: str, a: str, b: str) -> PairedDifference | None:
    """RMSE(a) − RMSE(b) paired by seed on ``case`` (seeds where both flights succeeded), before
    any family correction; None when no seed has both. See :mod:`rfpid_experiments.statistics`."""
    sample = pair_by_seed(results, case, a, b, "rmse_m")
    return paired_difference(sample.a_values, sample.b_values) if sample.pairs else None


def _p(p: float | None) -> str:
    return "—" if p is None else f"{p:.3g}"


def _num(x: float, digits: int = 2) -> str:
    return "—" if x is None or math.isnan(x) else f"{x:+.{digits}f}"


def _difference(cell: PairedCell, brackets: bool) -> str:
    """The mean difference and its 95 % interval in the metric's display unit, and in % of b."""
    _, scale, unit = METRIC_UNITS[cell.metric]
    d = cell.difference
    mean, rel = d.mean * scale, d.relative * 100
    if math.isnan(d.half_width):
        return f"{mean:+.1f} {unit} ({rel:+.1f} %; one pair, no interval)"
    lo, hi = (v * scale for v in d.interval)
    if brackets:
        return f"{mean:+.1f} [{lo:+.1f}, {hi:+.1f}] {unit} ({rel:+.1f} %)"
    return (f"{mean:+.1f} ± {d.half_width * scale:.1f} {unit} ({rel:+.1f} ± {d.relative_half_width * 100:.1f} %), "
            f"95 % CI [{lo:+.1f}, {hi:+.1f}] {unit}")


def _effect(cell: PairedCell) -> str:
    """The effect sizes, or why there is none: a deterministic difference (the seeds do not move it)."""
    d = cell.difference
    if d.deterministic:
        _, scale, unit = METRIC_UNITS[cell.metric]
        return (f"a deterministic difference, the same on every seed to within {d.spread * scale:.2g} {unit} "
                f"(the seeds do not move it), so no effect size applies")
    return f"Cohen's d_z = {_num(d.cohen_dz)}, rank-biserial r = {_num(d.rank_biserial)}"


def _drops(cell: PairedCell) -> str:
    s, (a, b) = cell.sample, (display_name(cell.comparison.a), display_name(cell.comparison.b))
    return (f"{s.dropped} pair{'' if s.dropped == 1 else 's'} dropped "
            f"(failed flights: {a} {s.failed_a}, {b} {s.failed_b})")


def _sentence(cell: PairedCell, alpha: float) -> str:
    """One plain sentence for one (route, pair): the verdict, then every number behind it."""
    a, b = display_name(cell.comparison.a), display_name(cell.comparison.b)
    head, question = f"{cell.case}: {a} vs {b}", f"Question: {cell.comparison.question}"
    label = METRIC_UNITS[cell.metric][0]
    d = cell.difference
    if d is None:
        return f"{head}: not tested, no seed on which both flew successfully; {_drops(cell)}. {question}"
    numbers = f"paired difference {a} − {b} {_difference(cell, brackets=False)}"
    if cell.holm_p is None:
        return f"{head}: not tested on {label} (one pair, needs 2); {numbers}; {_drops(cell)}. {question}"
    return (f"{head}: {cell.verdict_text(display_name)} on {label} "
            f"(Holm-adjusted p = {_p(cell.holm_p)} {'≤' if cell.holm_p <= alpha else '>'} α = {alpha:g}, "
            f"{cell.family_size} tests); {numbers}; Wilcoxon signed-rank p = {_p(d.wilcoxon_p)}; "
            f"{_effect(cell)}; {a} lower on {d.wins}/{d.n} seeds; {_drops(cell)}. {question}")


def verdicts(results: list[dict], comparisons: Sequence[Comparison] = DEFAULT_COMPARISONS,
             metric: str = "rmse_m", alpha: float = ALPHA) -> list[str]:
    """One plain sentence per (route, pair) of ``comparisons`` whose controllers both flew the
    route: verdict from the Holm-adjusted Wilcoxon p over the whole family, the paired mean
    difference ± 95 % interval, both p-values, the effect sizes, wins / n and dropped pairs."""
    return [_sentence(c, alpha) for c in paired_comparisons(results, comparisons, metric, alpha, _cases(results))]


def _cases(results: list[dict]) -> list[str]:
    return sorted({r["case"] for r in results}, key=case_sort_key)


PAIRED_HEADER = ("route", "a vs b", "n", "pairs dropped", "mean diff a − b [95 % CI]", "Wilcoxon p", "Holm p",
                 "d_z", "rank-biserial r", "a lower on", "verdict")


def paired_table(cells: Sequence[PairedCell]) -> str:
    """Markdown table of paired comparison cells (see :func:`paired_section`)."""
    body = []
    for c in cells:
        d = c.difference
        body.append([c.case, f"{display_name(c.comparison.a)} vs {display_name(c.comparison.b)}",
                     str(d.n if d else 0), str(c.sample.dropped), _difference(c, brackets=True) if d else "—",
                     _p(d.wilcoxon_p if d else None), _p(c.holm_p),
                     ("deterministic" if d.deterministic else _num(d.cohen_dz)) if d else "—",
                     _num(d.rank_biserial) if d else "—", f"{d.wins}/{d.n}" if d else "—",
                     c.verdict_text(display_name)])
    return markdown_table(PAIRED_HEADER, body, right_from=2)


def paired_section(results: list[dict], comparisons: Sequence[Comparison] = DEFAULT_COMPARISONS,
                   metric: str = "rmse_m", alpha: float = ALPHA) -> list[str]:
    """The report's "Paired comparisons" section: method, questions, table, sentences."""
    cells = paired_comparisons(results, comparisons, metric, alpha, _cases(results))
    lines = ["## Paired comparisons", ""]
    if not cells:
        return lines + ["No pair of the comparison list has both controllers in these results.", ""]
    label, _, unit = METRIC_UNITS[metric]
    m = cells[0].family_size
    n_max = max((c.difference.n for c in cells if c.difference), default=0)
    lines += [
        (f"Each row pairs the flights of controllers a and b on one route by seed (the same air-drag sequence) "
         f"and takes the per-seed difference a − b of the {label} [{unit}]: negative means a tracked better. "
         "A seed counts only when both flights succeeded; the others are dropped (and counted), never averaged. "
         "Mean difference with its 95 % Student-t interval over the pairs (and in % of b's mean); "
         "Wilcoxon signed-rank test, two-sided (`scipy.stats.wilcoxon`: exact null distribution up to 50 pairs, "
         "exact sign-flip enumeration up to 13 pairs when |differences| tie, normal approximation beyond); "
         f"Holm p: Holm–Bonferroni adjusted over all m = {m} tests of this table (family-wise error rate "
         f"{alpha:g}); d_z: Cohen's d for paired samples, mean / standard deviation of the differences; "
         "rank-biserial r: matched-pairs rank-biserial correlation (R⁺ − R⁻)/(R⁺ + R⁻), −1 when a is lower on "
         f"every seed. Verdict: a better / worse than b when the Holm p ≤ {alpha:g} (direction of the signed "
         "ranks), else no significant difference."), "",
        (f"With n pairs the two-sided exact Wilcoxon p is at least 2/2ⁿ (n = {n_max}: "
         f"{_p(smallest_wilcoxon_p(n_max))}); with m = {m} tests a verdict other than \"no significant "
         f"difference\" needs at least {pairs_needed(m, alpha)} pairs on some row." if m else
         "No row has the 2 pairs a test needs."), "",
        "Questions:", ""]
    if not any(c.reachable(alpha) for c in cells):   # said first: no row can give a verdict
        lines[2:2] = [f"**Too few pairs for any verdict**: with m = {m} tests a verdict needs at least "
                      f"{pairs_needed(m, alpha)} pairs on a row, and these results have at most {n_max}. The "
                      "differences below are measured, not tested.", ""]
    asked = dict.fromkeys(c.comparison for c in cells)
    lines += [f"- {display_name(q.a)} vs {display_name(q.b)}: {q.question}" for q in asked] + [""]
    lines += [paired_table(cells), "In words:", ""]
    lines += [f"- {question_summary(q, [c for c in cells if c.comparison == q], alpha)}" for q in asked] + [""]
    return lines


def question_summary(question: Comparison, cells: Sequence[PairedCell], alpha: float = ALPHA) -> str:
    """A few words per question: the routes on which a is better, worse, not distinguishable or not
    testable, each with its mean difference (the table and comparison.json have the rest)."""
    a, b = display_name(question.a), display_name(question.b)
    _, scale, unit = METRIC_UNITS[cells[0].metric]
    groups: dict[str, list[str]] = {}
    for c in cells:
        d = c.difference
        if d is None or c.holm_p is None:
            groups.setdefault("not tested (too few paired flights) on", []).append(c.case)
            continue
        where = f"{c.case} ({d.mean * scale:+.1f} {unit}{', deterministic' if d.deterministic else ''})"
        if c.verdict in (BETTER, WORSE):
            groups.setdefault(f"{'better' if c.verdict == BETTER else 'worse'} than {b} on", []).append(where)
        elif not c.reachable(alpha):
            groups.setdefault(f"not testable with {d.n} pairs on", []).append(where)
        else:
            groups.setdefault(f"not distinguishable from {b} on", []).append(where)
    said = "; ".join(f"{what} {', '.join(routes)}" for what, routes in groups.items())
    dropped = [f"{c.case} {_drops(c)}" for c in cells if c.sample.dropped]
    return f"{a} vs {b} ({question.question}): {a} is {said}" + (f"; {'; '.join(dropped)}." if dropped else ".")


LENGTH_RATIO_NOTE = (
    "Flown / reference length ratio: below 1 the vehicle flew a shorter path than the reference, cutting corners "
    "or lagging behind it; above 1 it flew further, wandering about the path or oscillating. A ratio nearer 1 is "
    "better only together with a low RMSE: a path can match the reference's length and still be far from it.")


def _seeds_text(results: list[dict]) -> str:
    """"seeds 1–6 (6 flights per controller and route)", naming initialisation seeds when they differ."""
    units = sorted({pairing_unit(r) for r in results})
    seeds, inits = sorted({u[0] for u in units}), sorted({u[1] for u in units})

    def span(v):
        return f"{v[0]}–{v[-1]}" if len(v) > 1 else f"{v[0]}"

    text = (f"seeds {span(seeds)}" if all(u[0] == u[1] for u in units)
            else f"disturbance seeds {span(seeds)}, initialisation seeds {span(inits)}")
    return f"{text} ({len(units)} flights per controller and route)"


def markdown_report(results: list[dict], title: str | None = None, how: str = "Headless flights",
                    comparisons: Sequence[Comparison] = DEFAULT_COMPARISONS, metric: str = "rmse_m",
                    preamble: str = "") -> str:
    """Table 3 beside ours per route, the metric table (mean ± 95 % interval over seeds), the
    failed flights, and the paired comparisons (:func:`paired_section`); ``preamble``: markdown
    placed after the introduction (e.g. which tuned parameters each controller flew)."""
    controllers = controller_order({r["controller"] for r in results})
    title = title or "Comparison of " + ", ".join(display_name(c) for c in controllers)
    lines = [f"# {title}", "",
             f"{how}, {_seeds_text(results)}; the same seed gives every controller the same air-drag "
             "sequence. Values are mean ± 95 % interval over seeds (Student t); failed flights are counted in each "
             "cell and left out of its means.", ""]
    if preamble:
        lines += [preamble.rstrip("\n"), ""]
    lines += ["## Table 3: flight distance", "",
              "The paper's lengths come from an unstated time scale of eq. (28)-(29) (docs/architecture.md), so "
              "compare the ratio flown / reference, not the metres.", "", LENGTH_RATIO_NOTE, ""]
    for case in _cases(results):
        lines += [f"### {case}", "", paper_comparison_table(results, case), ""]
    lines += ["## Tracking metrics", "", comparison_table(results), ""]
    failed = [r for r in results if not usable(r, metric)]
    if failed:
        kinds = ", ".join(f"{kind} {n}" for kind, n in failure_counts(results, metric).most_common())
        lines += [f"Failed flights, {len(failed)} of {len(results)} ({kinds}), left out of the tables and of the "
                  f"pairs:", ""]
        lines += [f"- {r['case']} {display_name(r['controller'])} seed {r['seed']}: {r['status']}" for r in failed]
        lines.append("")
    lines += paired_section(results, comparisons, metric)
    return "\n".join(lines) + "\n"
