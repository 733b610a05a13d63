"""`rfpid compare` and `rfpid tune` on the batch engine give what they give on the scalar engine
(issue #14), through the command line: the same report, the same tuned parameters."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from rfpid_bringup.cli import main


def _numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield value


def _compare(tmp_path, engine: str, *extra: str) -> dict:
    out = tmp_path / engine
    argv = ["compare", "--cases", "figure8", "saddle", "--controllers", "pid", "rfpid", "se3", "--scenarios",
            "nominal,gusty", "--seeds", "2", "--duration", "4", "--workers", "2", "--out", str(out), "--json", *extra]
    assert main(argv + (["--engine", engine] if engine != "default" else [])) == 0
    return json.loads((out / "comparison.json").read_text())


@pytest.mark.slow
@pytest.mark.process
def test_compare_on_the_batch_engine_equals_the_scalar_engine(tmp_path, capsys):
    batch, scalar = _compare(tmp_path, "default"), _compare(tmp_path, "scalar")
    assert (batch["engine"], scalar["engine"]) == ("batch", "scalar")
    assert len(batch["results"]) == len(scalar["results"]) == 2 * 3 * 2 * 2
    for b, s in zip(batch["results"], scalar["results"]):
        assert (b["case"], b["controller"], b["scenario"], b["seed"], b["status"]) == \
               (s["case"], s["controller"], s["scenario"], s["seed"], s["status"])
        for x, y in zip(_numbers(b), _numbers(s)):
            assert math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12), (b["controller"], x, y)
    assert batch["verdicts"] == scalar["verdicts"]


@pytest.mark.slow
@pytest.mark.process
def test_tune_on_the_batch_engine_equals_the_scalar_engine(tmp_path, capsys):
    tuned = {}
    for engine in ("batch", "scalar"):
        out = tmp_path / f"{engine}.yaml"
        assert main(["tune", "--controller", "pid", "--budget", "2", "--seeds", "1000", "--engine", engine,
                     "--out", str(out)]) == 0
        tuned[engine] = yaml.safe_load(out.read_text())
    b, s = tuned["batch"], tuned["scalar"]
    assert b["provenance"]["best_objective"] == pytest.approx(s["provenance"]["best_objective"], rel=1e-9)
    assert b["provenance"]["start_objective"] == pytest.approx(s["provenance"]["start_objective"], rel=1e-9)
    assert b["parameters"] == s["parameters"]


@pytest.mark.parametrize("argv, culprit", [
    (["compare", "--graph", "--engine", "batch"], "engine: --graph"),
    (["compare", "--graph", "--dask", "tcp://127.0.0.1:1"], "engine: --graph"),
    (["compare", "--dask", "tcp://127.0.0.1:1", "--engine", "scalar"], "dask: the cluster flies the batch engine"),
    (["tune", "--controller", "pid", "--dask", "tcp://127.0.0.1:1", "--engine", "scalar"], "dask: the cluster"),
])
def test_an_engine_that_cannot_fly_the_request_is_refused_in_one_line(argv, culprit, capsys, tmp_path):
    assert main(argv + (["--out", str(tmp_path / "x")] if argv[0] == "compare" else [])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and culprit in err[0], err
