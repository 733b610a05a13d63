"""Ctrl-C during `rfpid compare` stops it within a second or two and keeps what was flown.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group (the command and its
worker processes), so the tests start the command in a session of its own and signal the group.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from proc_table import group_members, signal_state

import rfpid_bringup
from rfpid_experiments.flights import FlightSpec, GridInterrupted, fly_grid

PY = sys.executable


def _env() -> dict[str, str]:
    root = str(Path(rfpid_bringup.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONUNBUFFERED="1", RFPID_PROGRESS="1",
                PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))


def _interrupt_after(cmd: list[str], finished_flights: int, timeout_s: float = 120.0, sig: int = signal.SIGINT):
    """Run ``cmd`` in its own session; Ctrl-C (``sig`` to its process group) once its progress bar
    shows at least ``finished_flights`` flights done. Returns (exit code, stderr, seconds from Ctrl-C to exit)."""
    proc = subprocess.Popen(cmd, env=_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    err = b""
    try:
        os.set_blocking(proc.stderr.fileno(), False)
        deadline = time.monotonic() + timeout_s
        while max((int(n) for n in re.findall(rb"\| (\d+)/", err)), default=0) < finished_flights:
            assert proc.poll() is None, f"finished before the interrupt: {err.decode(errors='replace')}"
            assert time.monotonic() < deadline, err.decode(errors="replace")
            err += proc.stderr.read() or b""
            time.sleep(0.02)
        # How each process of the group handles SIGINT when it is sent (for the failure message).
        states = "; ".join(f"{pid}: {signal_state(pid)}" for pid in group_members(proc.pid))
        os.killpg(proc.pid, sig)
        t0 = time.monotonic()
        proc.wait(timeout=60)
        stopped_s = time.monotonic() - t0
        time.sleep(0.2)
        err += proc.stderr.read() or b""
        if proc.returncode not in (130 if sig == signal.SIGINT else 128 + sig, -signal.SIGKILL):
            err += f"\n[signal masks at the Ctrl-C] {states}; this test process: {signal_state(os.getpid())}".encode()
        assert not group_members(proc.pid), "worker processes outlived the command"
        return proc.returncode, err.decode(errors="replace"), stopped_s
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()


@pytest.mark.process
def test_headless_compare_stops_on_ctrl_c_and_writes_the_finished_flights(tmp_path):
    """Finding 9: headless compare ignored Ctrl-C until every flight had flown, then threw every
    result away."""
    out = tmp_path / "out"
    planned = 2 * 40
    code, err, stopped_s = _interrupt_after(
        [PY, "-m", "rfpid_bringup.cli", "compare", "--cases", "figure8", "--controllers", "pid", "fpid",
         "--seeds", "40", "--duration", "4", "--workers", "2", "--engine", "scalar", "--out", str(out)],
        finished_flights=3)
    assert code == 130, err
    assert stopped_s < 5.0, stopped_s          # promptly: not after the remaining flights
    document = json.loads((out / "comparison.json").read_text())
    finished = document["interrupted"]["finished"]
    assert document["interrupted"]["planned"] == planned
    assert 3 <= finished < planned
    assert len(document["results"]) == finished and all(r["status"] == "ok" for r in document["results"])
    assert f"{finished} of {planned} flights" in err
    assert f"interrupted (Ctrl-C) after {finished} of {planned} flights" in (out / "comparison.md").read_text()


@pytest.mark.process
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_headless_compare_stops_on_sigterm_or_sighup_as_on_ctrl_c_with_the_signals_exit_status(sig, tmp_path):
    """A job scheduler (SIGTERM to the group) or a closed terminal (SIGHUP): the flights that
    finished are written, the exit status is 128 + the signal's number, no traceback."""
    out = tmp_path / "out"
    planned = 40
    code, err, stopped_s = _interrupt_after(
        [PY, "-m", "rfpid_bringup.cli", "compare", "--cases", "figure8", "--controllers", "pid",
         "--seeds", "40", "--duration", "4", "--workers", "2", "--engine", "scalar", "--out", str(out)],
        finished_flights=3, sig=sig)
    assert code == 128 + sig, err
    assert stopped_s < 5.0, stopped_s
    assert "Traceback" not in err, err
    document = json.loads((out / "comparison.json").read_text())
    finished = document["interrupted"]["finished"]
    assert 3 <= finished < planned and len(document["results"]) == finished
    name = signal.Signals(sig).name
    assert f"rfpid compare: stopped by {name}: {finished} of {planned} flights finished" in err
    streamed = [json.loads(line) for line in (out / "flights.jsonl").read_text().splitlines()]
    assert sorted(map(json.dumps, streamed)) == sorted(map(json.dumps, document["results"]))
    assert f"stopped by {name} after {finished} of {planned} flights" in (out / "comparison.md").read_text()


@pytest.mark.process
def test_a_sigkilled_compare_keeps_every_flight_it_finished_in_flights_jsonl(tmp_path):
    """SIGKILL (a job scheduler's limit, the OOM killer) leaves no report, but each finished flight's
    summary was handed to the OS as it finished: every line a whole, ok flight, none twice."""
    out = tmp_path / "out"
    code, err, _ = _interrupt_after(
        [PY, "-m", "rfpid_bringup.cli", "compare", "--cases", "figure8", "--controllers", "pid", "fpid",
         "--seeds", "40", "--duration", "4", "--workers", "2", "--engine", "scalar", "--out", str(out)],
        finished_flights=4, sig=signal.SIGKILL)
    assert code == -signal.SIGKILL, err
    assert not (out / "comparison.json").exists()
    streamed = [json.loads(line) for line in (out / "flights.jsonl").read_text().splitlines()]
    assert len(streamed) >= 4 and all(f["status"] == "ok" and f["rmse_m"] > 0 for f in streamed)
    assert len({(f["controller"], f["seed"]) for f in streamed}) == len(streamed)


@pytest.mark.process
def test_batch_compare_stops_on_ctrl_c_and_keeps_the_finished_batches(tmp_path):
    """The batch engine (the default) finishes its flights a batch at a time: Ctrl-C during the
    batches stops every worker at once and writes the flights of the batches that had ended."""
    out = tmp_path / "out"
    planned = 2 * 200
    code, err, stopped_s = _interrupt_after(
        [PY, "-m", "rfpid_bringup.cli", "compare", "--cases", "figure8", "--controllers", "pid", "fpid",
         "--seeds", "200", "--duration", "20", "--workers", "2", "--out", str(out)], finished_flights=300)
    assert code == 130, err
    assert stopped_s < 5.0, stopped_s
    assert "vehicle-s" in err                  # the progress bar counts sim time over the vehicles
    document_path = out / "comparison.json"
    if document_path.exists():
        document = json.loads(document_path.read_text())
        assert document["interrupted"]["planned"] == planned
        assert document["interrupted"]["finished"] == len(document["results"]) < planned
    else:
        assert f"interrupted: 0 of {planned} flights finished; nothing written" in err


def test_fly_grid_interrupted_keeps_the_finished_flights_in_spec_order(monkeypatch):
    """In-process (one worker): the flights finished before Ctrl-C come back, in spec order."""
    import rfpid_experiments.flights as flights

    real = flights.fly_summary
    calls = []

    def fly_or_interrupt(spec):
        calls.append(spec.seed)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(spec)

    monkeypatch.setattr(flights, "fly_summary", fly_or_interrupt)
    specs = [FlightSpec("figure8", "pid", seed=s, duration_s=1.0) for s in range(5)]
    with pytest.raises(GridInterrupted) as info:
        fly_grid(specs, workers=1)
    kept = info.value.flights
    assert [f is not None for f in kept] == [True, True, False, False, False]
    assert [f.spec.seed for f in kept[:2]] == [0, 1]
    assert isinstance(info.value, KeyboardInterrupt) and "2 of 5 flights finished" in str(info.value)
    # the same flights as an uninterrupted grid, bit for bit
    assert [f.summary for f in kept[:2]] == [f.summary for f in fly_grid(specs[:2], workers=1)]


@pytest.mark.slow
@pytest.mark.graph
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "SIGTERM"])
def test_graph_compare_stops_on_ctrl_c_or_sigterm_and_writes_the_finished_flights(tmp_path, sig):
    out = tmp_path / "out"
    code, err, stopped_s = _interrupt_after(
        [PY, "-m", "rfpid_bringup.cli", "compare", "--graph", "--cases", "figure8", "--controllers", "pid",
         "--seeds", "5", "--duration", "20", "--out", str(out)], finished_flights=1, timeout_s=180.0, sig=sig)
    assert code == (130 if sig == signal.SIGINT else 128 + sig), err
    assert "Traceback" not in err, err
    assert stopped_s < 10.0, stopped_s         # the graph of the flight in progress torn down
    document = json.loads((out / "comparison.json").read_text())
    assert document["interrupted"] == {"finished": len(document["results"]), "planned": 5}
    assert 1 <= len(document["results"]) < 5
    recordings = sorted(p.name for p in (out / "runs").glob("*.mcap"))
    assert len(recordings) == len(document["results"])   # the interrupted flight's partial file is not kept
    assert f"{len(document['results'])} of 5 flights" in err
