"""The scenario × controller report: cells, intervals, pairing across scenarios, verdicts, figure, CLI."""

import json
import math

import pytest
from scipy import stats

from rfpid_bringup.cli import main
from rfpid_experiments import scenario_report
from rfpid_experiments.scenarios import load


def _row(scenario, case, controller, seed, rmse, status="ok"):
    return {"scenario": scenario, "case": case, "controller": controller, "seed": seed, "init_seed": seed,
            "status": status, "rmse_m": rmse, "max_error_m": None if rmse is None else 2 * rmse,
            "control_effort_rms_radps": 10.0,
            "saturation_time_s": 0.0}


def _results():
    """16 seeds; in windy FPID is 10 mm better than PID on every seed, in nominal 1 mm worse."""
    rows = []
    for seed in range(16):
        jitter = 0.001 * (seed % 4)
        rows += [_row("nominal", "figure8", "pid", seed, 0.100 + jitter),
                 _row("nominal", "figure8", "fpid", seed, 0.101 + jitter),
                 _row("windy", "figure8", "pid", seed, 0.200 + jitter),
                 _row("windy", "figure8", "fpid", seed, 0.190 + jitter + 0.0001 * seed)]
    return rows


def test_cells_pair_within_a_scenario_and_the_means_and_intervals_are_the_t_intervals():
    rows = scenario_report.aggregate(_results())
    windy_pid = next(r for r in rows if (r["scenario"], r["controller"]) == ("windy", "pid"))
    values = [0.200 + 0.001 * (s % 4) for s in range(16)]
    mean = sum(values) / 16
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 15)
    half = stats.t.ppf(0.975, 15) * sd / 4.0
    assert windy_pid["rmse_m"] == pytest.approx((mean, half), rel=1e-12)
    assert (windy_pid["n"], windy_pid["ok"]) == (16, 16)


def test_verdicts_per_scenario_and_one_holm_family():
    cells = scenario_report.paired_cells(_results())
    by_key = {(c.case, c.comparison.a, c.comparison.b): c for c in cells}
    assert set(by_key) == {("nominal · figure8", "fpid", "pid"), ("windy · figure8", "fpid", "pid")}
    windy, nominal = by_key["windy · figure8", "fpid", "pid"], by_key["nominal · figure8", "fpid", "pid"]
    # Every seed the same sign: exact two-sided Wilcoxon p = 2 / 2^16, then Holm over the 2 tests.
    assert windy.difference.wilcoxon_p == pytest.approx(2 / 2 ** 16)
    assert windy.holm_p == pytest.approx(2 * 2 / 2 ** 16) and windy.family_size == 2
    assert windy.verdict == "better than" and nominal.verdict == "worse than"
    windy_text = scenario_report.scenario_sentence("windy", cells)
    assert windy_text.startswith("**windy**: FPID beats PID on 1/1 routes")
    # mean paired difference: −10 mm + 0.1 mm × mean(seed) = −9.25 mm, shown rounded
    assert "figure8 (-9 mm, Holm p = 6.1e-05)" in windy_text
    assert "FPID beats PID on 0/1 routes" in scenario_report.scenario_sentence("nominal", cells)


def test_failed_flights_are_counted_and_left_out():
    rows = _results()
    rows[2] = _row("windy", "figure8", "pid", 0, None, status="tilt beyond 90 deg")
    cell = next(r for r in scenario_report.aggregate(rows) if (r["scenario"], r["controller"]) == ("windy", "pid"))
    assert (cell["n"], cell["ok"]) == (16, 15)
    pair = next(c for c in scenario_report.paired_cells(rows) if c.case == "windy · figure8")
    assert pair.difference.n == 15 and pair.sample.failed_b == 1


def test_markdown_report_writes_the_figure_and_names_each_scenario(tmp_path, config_dir):
    text = scenario_report.markdown_report(_results(), [load(config_dir, "nominal"), load(config_dir, "windy")],
                                           tmp_path)
    assert (tmp_path / "scenario_rmse.png").stat().st_size > 10_000
    assert "![RMSE per scenario](scenario_rmse.png)" in text
    assert load(config_dir, "windy").description in text
    assert "needs at least" in text        # how many pairs a verdict needs


def test_compare_over_scenarios_writes_the_scenario_report(tmp_path, config_dir, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "--config-dir", str(config_dir), "--scenarios", "nominal,heavy", "--controllers", "pid",
                 "fpid", "--cases", "figure8", "--seeds", "2", "--duration", "3", "--workers", "1", "--out", str(out)])
    assert code == 0
    doc = json.loads((out / "comparison.json").read_text())
    assert set(doc["scenarios"]) == {"nominal", "heavy"}
    assert doc["scenarios"]["heavy"]["plant"] == {"mismatch.mass_factor": 1.3}
    assert sorted({(r["scenario"], r["controller"]) for r in doc["results"]}) == [
        ("heavy", "fpid"), ("heavy", "pid"), ("nominal", "fpid"), ("nominal", "pid")]
    assert len(doc["verdicts"]) == 2 and doc["verdicts"][0].startswith("**nominal**")
    assert len(doc["verdicts_after_takeoff"]) == 2 and doc["verdicts_after_takeoff"][1].startswith("**heavy**")
    assert {c["metric"] for c in doc["paired_comparisons"]} == {"rmse_m", "rmse_after_takeoff_m"}
    assert (out / "scenario_rmse.png").exists()
    assert "# Scenario × controller comparison" in (out / "comparison.md").read_text()


def test_compare_refuses_an_unknown_scenario_in_one_line(config_dir, capsys):
    assert main(["compare", "--config-dir", str(config_dir), "--scenarios", "nominal,typhoon", "--seeds", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "typhoon" in err and "windy" in err


def test_with_too_few_seeds_the_scenario_sentence_says_so_instead_of_counting_routes_won():
    rows = [r for r in _results() if r["seed"] < 3]          # 3 seeds: no Wilcoxon p can pass Holm's α/m
    cells = scenario_report.paired_cells(rows)
    text = scenario_report.scenario_sentence("windy", cells)
    assert text.startswith("**windy**: FPID vs PID: too few pairs for a verdict.")
    assert "0/1 routes" not in text and "beats PID on" not in text


@pytest.mark.parametrize("n_scenarios", [1, 2, 6])
def test_the_scenario_figure_keeps_its_title_inside_and_its_bars_on_a_linear_axis_from_zero(n_scenarios):
    """Two scenarios once cut the title off at both edges; a log axis with an arbitrary bottom made
    small differences look large."""
    names = ["nominal", "windy", "gusty", "heavy", "motor_fault", "noisy"][:n_scenarios]
    rows = [{"case": case, "scenario": sc, "controller": ctrl, "rmse_m": (0.01 * (i + 1), 0.002)}
            for case in ("figure8", "urban") for sc in names for i, ctrl in enumerate(("pid", "fpid", "rfpid"))]
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = scenario_report.scenario_figure(rows)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box, title = fig.bbox, fig._suptitle.get_window_extent(renderer)
    assert box.x0 <= title.x0 and title.x1 <= box.x1 and title.y1 <= box.y1
    for ax in fig.axes:
        assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
