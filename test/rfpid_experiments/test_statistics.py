"""Paired comparisons (rfpid_experiments.statistics) and their report (comparison.verdicts, markdown_report).

Every expectation is worked out by hand or read from a table, never by calling the function under
test: Student-t quantiles t_{0.975,4} = 2.776445 and t_{0.975,5} = 2.570582 (any t table); exact
Wilcoxon p-values by enumerating the 2ⁿ sign patterns of the ranks; Holm by its definition.
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_experiments.analysis_report import jsonable
from rfpid_experiments.comparison import markdown_report, paired_rmse_difference, verdicts
from rfpid_experiments.statistics import (
    BETTER,
    NO_DIFFERENCE,
    NOT_TESTED,
    WORSE,
    Comparison,
    cohen_dz,
    holm_adjust,
    pair_by_seed,
    paired_comparisons,
    paired_difference,
    pairs_needed,
    rank_biserial,
    smallest_wilcoxon_p,
    t_interval,
    verdict,
    wilcoxon_p,
)

T_975_DF4 = 2.776445
T_975_DF5 = 2.570582

# a − b = −10, −20, −30, −40, −50 mm; b's mean = 1.65 / 5 = 0.33 m
B5 = [0.31, 0.27, 0.43, 0.39, 0.25]
A5 = [0.30, 0.25, 0.40, 0.35, 0.20]


# ------------------------------------------------------------------ one sample

def test_paired_difference_of_five_pairs_by_hand():
    d = paired_difference(A5, B5)
    # d̄ = −0.030; Σ(dᵢ − d̄)² = (4 + 1 + 0 + 1 + 4)·10⁻⁴ = 10⁻³, s² = 10⁻³ / 4 = 2.5·10⁻⁴
    half = T_975_DF4 * math.sqrt(2.5e-4 / 5)  # t · s / √n = 0.0196324…
    assert d.n == 5
    assert d.mean == pytest.approx(-0.030, abs=1e-12)
    assert d.half_width == pytest.approx(half, rel=1e-6)
    assert d.interval == pytest.approx((-0.030 - half, -0.030 + half), rel=1e-6)
    assert d.relative == pytest.approx(-0.030 / 0.33, rel=1e-9)
    assert d.cohen_dz == pytest.approx(-0.030 / math.sqrt(2.5e-4), rel=1e-9)  # −1.897367
    assert d.wilcoxon_p == pytest.approx(2 / 32)  # all five negative: R⁺ = 0, two-sided 2·(1/2⁵)
    assert d.rank_biserial == -1.0 and d.wins == 5


def test_t_interval_of_six_by_hand():
    mean, half = t_interval([-1.0, -2.0, -3.0, -4.0, -5.0, -6.0])
    # d̄ = −3.5; Σ(dᵢ − d̄)² = 2·(2.5² + 1.5² + 0.5²) = 17.5, s² = 17.5 / 5 = 3.5
    assert mean == pytest.approx(-3.5)
    assert half == pytest.approx(T_975_DF5 * math.sqrt(3.5 / 6), rel=1e-6)


def test_t_interval_edge_cases():
    assert all(math.isnan(v) for v in t_interval([]))
    mean, half = t_interval([0.25])
    assert mean == 0.25 and math.isnan(half)
    assert t_interval([2.0, 2.0, 2.0]) == (2.0, 0.0)


def test_wilcoxon_exact_all_negative():
    assert wilcoxon_p([-1.0, -2.0, -3.0, -4.0, -5.0]) == pytest.approx(0.0625)          # 2/2⁵
    assert wilcoxon_p([-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]) == pytest.approx(0.03125)   # 2/2⁶
    assert wilcoxon_p([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) == pytest.approx(0.03125)         # symmetric


def test_wilcoxon_exact_mixed_signs_by_enumeration():
    # ranks 1..5, only rank 5 positive: R⁺ = 5. Subsets of {1..5} with rank sum ≤ 5: {}, {1}, {2}, {3},
    # {4}, {5}, {1,2}, {1,3}, {1,4}, {2,3} = 10 of 32, so P(R⁺ ≤ 5) = 10/32, two-sided 20/32.
    d = [-1.0, -2.0, -3.0, -4.0, 5.0]
    assert wilcoxon_p(d) == pytest.approx(20 / 32)
    assert rank_biserial(d) == pytest.approx((5 - 10) / 15)  # (R⁺ − R⁻)/(R⁺ + R⁻)


def test_wilcoxon_with_a_zero_and_with_ties():
    # the zero is dropped (Wilcoxon's rule): the five others, all negative, as above
    assert wilcoxon_p([0.0, -1.0, -2.0, -3.0, -4.0, -5.0]) == pytest.approx(0.0625)
    # tied |d|: only the all-negative pattern and its mirror are as extreme, 2 of 2⁵
    assert wilcoxon_p([-1.0, -1.0, -2.0, -3.0, -4.0]) == pytest.approx(0.0625)
    # average ranks 1.5, 1.5, 3, 4, 5 (the tie) with the second 1 positive: R⁺ = 1.5, R⁻ = 13.5
    assert rank_biserial([-1.0, 1.0, -2.0, -3.0, -4.0]) == pytest.approx((1.5 - 13.5) / 15)


def test_no_test_without_a_difference_or_a_pair():
    assert wilcoxon_p([0.0, 0.0, 0.0]) == 1.0
    assert wilcoxon_p([-0.3]) is None and wilcoxon_p([]) is None
    assert cohen_dz([0.0, 0.0]) == 0.0 and cohen_dz([-1.0, -1.0]) == -math.inf and math.isnan(cohen_dz([1.0]))
    assert math.isnan(rank_biserial([0.0, 0.0]))


def test_cohen_dz_by_hand():
    # d = 1, 2, 3, 6: d̄ = 3, Σ(dᵢ − d̄)² = 4 + 1 + 0 + 9 = 14, s = √(14/3)
    assert cohen_dz([1.0, 2.0, 3.0, 6.0]) == pytest.approx(3 / math.sqrt(14 / 3))


def test_smallest_p_and_pairs_needed():
    assert smallest_wilcoxon_p(5) == 0.0625 and smallest_wilcoxon_p(6) == 0.03125
    assert pairs_needed(1) == 6        # 2/2⁶ = 0.031 ≤ 0.05 < 2/2⁵
    assert pairs_needed(9) == 9        # 0.05/9 = 0.0056: 2/2⁹ = 0.0039 ≤ it < 2/2⁸ = 0.0078


# ------------------------------------------------------------------ Holm

def test_holm_by_hand():
    # sorted 0.01, 0.03, 0.04 → 3·0.01 = 0.03, 2·0.03 = 0.06, 1·0.04 = 0.04 raised to 0.06 (monotone)
    assert holm_adjust([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm_adjust([0.5, 0.6]) == pytest.approx([1.0, 1.0])  # 2·0.5 capped at 1, 0.6 raised to it
    assert holm_adjust([0.02]) == [0.02] and holm_adjust([]) == []
    with pytest.raises(ValueError):
        holm_adjust([0.1, 1.5])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30))
def test_holm_properties(p):
    adj = holm_adjust(p)
    assert all(r <= a <= 1.0 for r, a in zip(p, adj))
    assert all(adj[i] <= adj[j] for i in range(len(p)) for j in range(len(p)) if p[i] <= p[j])
    assert min(adj) == pytest.approx(min(1.0, len(p) * min(p)))  # the first step is Bonferroni


def test_verdict_rule():
    assert verdict(0.03, -1.0) == BETTER and verdict(0.03, 0.6) == WORSE
    assert verdict(0.05, -1.0) == BETTER  # p ≤ α rejects
    assert verdict(0.0625, -1.0) == NO_DIFFERENCE and verdict(None, math.nan) == NOT_TESTED


# ------------------------------------------------------------------ from flight results

def flight(case, controller, seed, rmse, status="ok"):
    return {"case": case, "controller": controller, "seed": seed, "status": status, "rmse_m": rmse,
            "reference_length_m": 20.0, "flown_length_m": 20.4, "length_ratio": 1.02, "max_error_m": 2 * rmse,
            "rmse_xyz_m": [rmse / 2] * 3, "attitude_error_range_rad": None, "control_effort_rms_radps": 8.0,
            "saturation_time_s": 0.0}


def grid(case="figure8", a="fpid", b="pid", offsets_mm=(-10, -20, -30, -40, -50, -60)):
    rows = []
    for seed, off in enumerate(offsets_mm, start=1):
        rows += [flight(case, b, seed, 0.300 + 0.01 * seed), flight(case, a, seed, 0.300 + 0.01 * seed + off / 1000)]
    return rows


def test_a_better_than_b():
    (cell,) = paired_comparisons(grid())
    assert cell.comparison.a == "fpid" and cell.comparison.b == "pid"
    assert cell.difference.n == 6 and cell.difference.mean == pytest.approx(-0.035)
    assert cell.difference.wilcoxon_p == pytest.approx(0.03125)
    assert cell.family_size == 1 and cell.holm_p == pytest.approx(0.03125)
    assert cell.verdict == BETTER and cell.verdict_text(str.upper) == "FPID better than PID"


def test_a_worse_than_b_with_arbitrary_names():
    rows = grid(a="my_variant", b="baseline", offsets_mm=(15, 5, 25, 35, 45, 55))
    (cell,) = paired_comparisons(rows, [Comparison("my_variant", "baseline", "is it worse?")])
    assert cell.verdict == WORSE and cell.difference.wins == 0 and cell.difference.rank_biserial == 1.0
    assert cell.verdict_text() == "my_variant worse than baseline"


def test_holm_family_spans_every_route_and_pair():
    rows = grid("figure8") + grid("saddle")
    cells = paired_comparisons(rows)
    assert [c.case for c in cells] == ["figure8", "saddle"]
    # two raw p = 0.03125 → both 2·0.03125 = 0.0625 > 0.05: significant alone, not in the family
    assert all(c.family_size == 2 and c.holm_p == pytest.approx(0.0625) for c in cells)
    assert all(c.verdict == NO_DIFFERENCE for c in cells)


def test_only_pairs_present_are_tested():
    rows = grid() + [flight("figure8", "rfpid", s, 0.25) for s in range(1, 7)]
    cells = paired_comparisons(rows)
    assert [(c.comparison.a, c.comparison.b) for c in cells] == [("fpid", "pid"), ("rfpid", "fpid"), ("rfpid", "pid")]
    assert all(c.family_size == 3 for c in cells)
    with pytest.raises(ValueError):
        paired_comparisons(rows, metric="length_ratio")  # not lower-is-better


def test_failed_flights_are_counted_and_excluded():
    rows = grid()
    rows[2 * 2 + 1] = flight("figure8", "fpid", 3, 99.0, status="crashed: below ground")  # partial RMSE, never used
    rows[2 * 4] = flight("figure8", "pid", 5, 0.35, status="diverged")
    del rows[2 * 5 + 1]  # fpid seed 6 never flew
    sample = pair_by_seed(rows, "figure8", "fpid", "pid")
    assert sample.pairs == ((1, 1), (2, 2), (4, 4)) and sample.dropped == 3
    assert (sample.failed_a, sample.failed_b) == (1, 1)
    d = paired_rmse_difference(rows, "figure8", "fpid", "pid")
    assert d.n == 3 and d.mean == pytest.approx((-0.010 - 0.020 - 0.040) / 3)
    (cell,) = paired_comparisons(rows)
    assert cell.sample.dropped == 3 and cell.verdict == NO_DIFFERENCE  # 3 pairs: p ≥ 2/2³ = 0.25
    text = verdicts(rows)[0]
    assert "3 pairs dropped (failed flights: FPID 1, PID 1)" in text and "lower on 3/3 seeds" in text


def test_pairs_share_seed_and_initialisation_seed():
    rows = []
    for init, off in zip((1, 2, 3), (-10, -20, 30)):  # one disturbance seed, three initialisations
        rows += [dict(flight("saddle", "pid", 7, 0.3), init_seed=init),
                 dict(flight("saddle", "fpid", 7, 0.3 + off / 1000), init_seed=init)]
    rows.append(dict(flight("saddle", "fpid", 7, 0.1), init_seed=4))  # no PID partner
    sample = pair_by_seed(rows, "saddle", "fpid", "pid")
    assert sample.pairs == ((7, 1), (7, 2), (7, 3)) and sample.dropped == 1
    assert sample.a_values == pytest.approx((0.29, 0.28, 0.33))
    assert "disturbance seeds 7, initialisation seeds 1–4 (4 flights per controller and route)" in markdown_report(rows)


def test_no_usable_pair_and_one_pair():
    rows = [flight("urban", "fpid", 1, 0.5, status="crashed"), flight("urban", "pid", 1, 0.4)]
    (cell,) = paired_comparisons(rows)
    assert cell.difference is None and cell.verdict == NOT_TESTED and cell.family_size == 0
    rows = [flight("urban", "fpid", 1, 0.5), flight("urban", "pid", 1, 0.4)]
    (cell,) = paired_comparisons(rows)
    assert cell.difference.n == 1 and cell.holm_p is None and cell.verdict == NOT_TESTED
    with pytest.raises(ValueError):
        pair_by_seed(rows + [flight("urban", "pid", 1, 0.4)], "urban", "fpid", "pid")


# ------------------------------------------------------------------ the sentences and the report

def test_verdict_sentence_carries_the_numbers():
    (text,) = verdicts(grid())
    # d = −10 … −60 mm: d̄ = −35 mm, s² = 17.5·10⁻⁴/5·10⁶ mm² = 350 mm², half = 2.570582·√(350/6) = 19.6 mm
    # b's mean = 0.300 + 0.035 = 0.335 m: −35/335 = −10.4 %, ±19.6/335 = ±5.9 %
    assert text.startswith("figure8: FPID vs PID: FPID better than PID on position RMSE")
    assert "-35.0 ± 19.6 mm (-10.4 ± 5.9 %)" in text and "95 % CI [-54.6, -15.4] mm" in text
    assert "Wilcoxon signed-rank p = 0.0312" in text and "Holm-adjusted p = 0.0312 ≤ α = 0.05" in text
    assert "d_z = -1.87" in text  # −35 / √350
    assert "rank-biserial r = -1.00" in text and "lower on 6/6 seeds" in text
    assert text.endswith("Question: does fuzzy scheduling beat fixed gains?")


def test_markdown_report_sections():
    rows = grid() + [flight("figure8", "rfpid", s, 0.25) for s in range(1, 6)]
    rows.append(flight("figure8", "rfpid", 6, 0.9, status="crashed"))
    report = markdown_report(rows)
    assert "## Table 3: flight distance" in report and "## Tracking metrics" in report
    assert "below 1" in report and "cutting corners" in report and "lagging" in report
    assert "above 1" in report and "oscillating" in report and "only together with a low RMSE" in report
    paired = report[report.index("## Paired comparisons"):]
    assert "| route | a vs b | n | pairs dropped | mean diff a − b [95 % CI] | Wilcoxon p | Holm p | d_z |" in paired
    rows_of_table = [line for line in paired.splitlines() if line.startswith("| figure8 |")]
    assert len(rows_of_table) == 3
    assert rows_of_table[0].startswith("| figure8 | FPID vs PID | 6 | 0 | -35.0 [-54.6, -15.4] mm (-10.4 %) |")
    assert "| RFPID vs FPID | 5 | 1 |" in rows_of_table[1]
    assert "m = 3 tests" in paired
    assert "figure8 RFPID seed 6: crashed" in report
    assert "6 ok: 1, 2, 3, 4, 5, 6" in report and "5 ok / 1 failed (crashed 1): 1, 2, 3, 4, 5; failed: 6" in report


def test_cells_are_plain_data():
    (cell,) = paired_comparisons(grid())
    doc = json.loads(json.dumps(jsonable(cell.as_dict())))
    assert doc["comparison"] == {"a": "fpid", "b": "pid", "question": "does fuzzy scheduling beat fixed gains?"}
    assert doc["difference"]["n"] == 6 and doc["verdict"] == BETTER and doc["sample"]["pairs"][0] == [1, 1]


# ------------------------------------------------------------------ reports that read right at any n

def test_a_difference_the_seeds_do_not_move_is_called_deterministic_not_given_an_effect_size():
    # a − b = −100 mm on every seed to 1e-7 m (the paper's drag moves nothing): s_d ≈ 4e-8 m, d_z ≈ −2.5e6.
    rows = grid(offsets_mm=(-100.0, -100.0001, -99.9999, -100.0, -100.0001, -99.9999))
    (cell,) = paired_comparisons(rows)
    d = cell.difference
    assert d.deterministic and d.spread == pytest.approx(math.sqrt(4 * 1e-14 / 5), rel=1e-3)
    assert abs(d.cohen_dz) > 1e6                                   # what the report must not print
    (text,) = verdicts(rows)
    assert "d_z" not in text and "a deterministic difference, the same on every seed to within 8.9e-05 mm" in text
    paired = markdown_report(rows)[markdown_report(rows).index("## Paired comparisons"):]
    (row,) = [line for line in paired.splitlines() if line.startswith("| figure8 |")]
    assert "| deterministic |" in row
    assert "(-100.0 mm, deterministic)" in paired
    # Spread above 1 % of the mean: an ordinary difference, with its d_z.
    assert not paired_comparisons(grid())[0].difference.deterministic   # s_d = 18.7 mm of 35 mm


def test_too_few_pairs_for_any_verdict_is_said_first_and_no_route_count_reads_as_a_finding():
    rows = grid(offsets_mm=(-10, -20, -30))   # 3 pairs: p ≥ 2/2³ = 0.25; a verdict needs 2/2ⁿ ≤ 0.05: n = 6
    paired = markdown_report(rows)[markdown_report(rows).index("## Paired comparisons"):]
    first = paired.splitlines()[2]
    assert first.startswith("**Too few pairs for any verdict**: with m = 1 tests a verdict needs at least 6 pairs")
    assert "these results have at most 3" in first
    assert "FPID vs PID (does fuzzy scheduling beat fixed gains?): FPID is not testable with 3 pairs on figure8 " \
           "(-20.0 mm)." in paired
    assert "**Too few pairs" not in markdown_report(grid())   # 6 pairs reach p = 0.031


def test_in_words_is_one_summary_per_question_over_its_routes():
    # 3 routes: m = 3, a verdict needs 2/2ⁿ ≤ 0.05/3, n = 7; 8 pairs each.
    worse, mixed = (10, 20, 30, 40, 50, 60, 70, 80), (-10, 20, -30, 40, -50, 60, -70, 80)
    rows = (grid("figure8", offsets_mm=tuple(-x for x in worse)) + grid("saddle", offsets_mm=worse)
            + grid("urban", offsets_mm=mixed))
    paired = markdown_report(rows)[markdown_report(rows).index("In words:"):]
    bullets = [line for line in paired.splitlines() if line.startswith("- ")]
    assert bullets == ["- FPID vs PID (does fuzzy scheduling beat fixed gains?): FPID is better than PID on figure8 "
                       "(-45.0 mm); worse than PID on saddle (+45.0 mm); not distinguishable from PID on urban "
                       "(+5.0 mm)."]
