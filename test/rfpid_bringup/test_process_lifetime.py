"""Node processes never outlive the process that started them, and a launch is bounded.

- a launcher killed with SIGKILL (it can clean nothing up) takes every node with it, and a
  SIGKILLed ``rfpid compare`` its flight workers;
- a ProcessGroup child dies with its parent even when it ignores SIGTERM, and a child started
  from a short-lived thread is not killed when that thread ends;
- ``--vehicles`` above what this machine can run is refused in one line (exit 2) before any
  process starts;
- the start-up timeout fires, and Ctrl-C during start-up stops every node promptly.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from proc_table import alive, children

import rfpid_bringup
from rfpid_bringup.process_supervisor import ProcessGroup

PY = sys.executable
STARTUP_S = 60.0  # generous bound for rclpy start-up + discovery on a loaded 2-core machine
GONE_S = 10.0     # "dies with its launcher": generous, the point is that it happens at all


def wait_until(done, timeout_s: float, what: str, poll_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    while True:
        value = done()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


def _env() -> dict[str, str]:
    pkg_roots = sorted({str(Path(m.__file__).resolve().parents[1]) for m in (rfpid_bringup,)})
    return dict(os.environ, PYTHONUNBUFFERED="1",
                PYTHONPATH=os.pathsep.join([*pkg_roots, os.environ.get("PYTHONPATH", "")]))


def _kill_tree(pids) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


# --------------------------------------------------------------------------- rfpid launch, SIGKILLed


def _sigkill_once_flying(argv: list[str], flying, what: str) -> dict[int, str]:
    """Start ``rfpid argv`` in a session of its own; once ``flying(proc)`` returns the children it
    waits for (pid -> command line), SIGKILL the command and wait until every one of them is gone.
    Returns those children."""
    proc = subprocess.Popen([PY, "-m", "rfpid_bringup.cli", *argv], env=_env(), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    kids: dict[int, str] = {}
    try:
        def ready():
            if proc.poll() is not None:
                raise AssertionError(f"rfpid {argv[0]} exited: {proc.stderr.read().decode(errors='replace')}")
            return flying(proc)
        kids = wait_until(ready, STARTUP_S, what)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        wait_until(lambda: not any(alive(pid) for pid in kids), GONE_S,
                   f"the children of the SIGKILLed rfpid {argv[0]} to die (alive: {[p for p in kids if alive(p)]})")
        return kids
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill_tree(p for p in kids if alive(p))
        proc.stderr.close()


@pytest.mark.graph
def test_nodes_die_with_a_sigkilled_launcher(tmp_path):
    """Finding 4: `rfpid launch` killed with SIGKILL left all five nodes flying 20 s later."""
    record = tmp_path / "run.mcap"
    sizes: set[int] = set()

    def flying(launcher):  # five nodes, and the recorder has flushed chunks of the flight (once a second)
        sizes.add(_size(record))
        nodes = children(launcher.pid)
        return nodes if len(nodes) == 5 and len(sizes - {0}) >= 3 else None
    nodes = _sigkill_once_flying(["launch", "--processes", "--case", "figure8", "--controller", "pid", "--real-time",
                                  "--duration", "120", "--record", str(record), "--log-dir", str(tmp_path / "logs")],
                                 flying, "the five nodes of the launch to fly")
    assert sorted(n.split(" -m ")[1].split()[0] for n in nodes.values()) == sorted(
        ["rfpid_sim.plant_node", "rfpid_trajectory.trajectory_node", "rfpid_control.position_loop_node",
         "rfpid_control.attitude_loop_node", "rfpid_recording.recorder_node"]), nodes


@pytest.mark.process
@pytest.mark.parametrize("engine", ["batch", "scalar"])
def test_flight_workers_die_with_a_sigkilled_compare(engine, tmp_path):
    """A job scheduler's time limit (SIGKILL) on `rfpid compare` left its two workers running,
    re-parented to init, 17 minutes later: they now die with it."""
    def flying(compare):
        found = {pid: cmd for pid, cmd in children(compare.pid).items() if "rfpid_bringup.cli compare" in cmd}
        return found if len(found) >= 2 else None
    _sigkill_once_flying(["compare", "--cases", "figure8", "--controllers", "pid", "--seeds", "400",
                          "--engine", engine, "--workers", "2", "--out", str(tmp_path / "out")],
                         flying, "the two flight workers of the compare")


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


# --------------------------------------------------------------------------- ProcessGroup, generic children

PARENT = r"""
import signal, sys, threading, time
from rfpid_bringup.process_supervisor import ProcessGroup
stubborn = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('ready', flush=True); time.sleep(600)")
with ProcessGroup(sys.argv[1]) as group:
    main = group.start("from_main", [sys.executable, "-c", stubborn])
    started = {}
    t = threading.Thread(target=lambda: started.update(node=group.start("from_thread",
                                                                        [sys.executable, "-c", stubborn])))
    t.start(); t.join()          # the thread that asked for the child is gone now
    for node in (main, started["node"]):
        assert node.wait_for_output("ready", 60.0), node.tail()
    time.sleep(1.0)
    print("children", main.pid, started["node"].pid, int(main.running), int(started["node"].running), flush=True)
    time.sleep(600)
"""


@pytest.mark.process
def test_group_children_die_with_a_sigkilled_parent_and_outlive_the_thread_that_started_them(tmp_path):
    parent = subprocess.Popen([PY, "-c", PARENT, str(tmp_path)], env=_env(), stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    pids: list[int] = []
    try:
        line = parent.stdout.readline()
        assert line.startswith("children "), line
        words = line.split()
        pids = [int(words[1]), int(words[2])]
        # a child started from a thread that has ended is still running
        assert words[3:] == ["1", "1"] and all(alive(p) for p in pids)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        wait_until(lambda: not any(alive(p) for p in pids), GONE_S, "the children to die with their parent")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        _kill_tree(p for p in pids if alive(p))
        parent.stdout.close()


@pytest.mark.process
def test_parent_death_signal_is_set_and_can_be_turned_off(tmp_path):
    ask = ("import ctypes, signal; c = ctypes.c_int(); ctypes.CDLL(None).prctl(2, ctypes.byref(c), 0, 0, 0); "
           "print('pdeathsig', c.value, flush=True)")
    with ProcessGroup(tmp_path) as group:
        default = group.start("default", [PY, "-c", ask])
        assert default.wait_for_output("pdeathsig", STARTUP_S)
    with ProcessGroup(tmp_path, parent_death_signal=None) as group:
        off = group.start("off", [PY, "-c", ask])
        assert off.wait_for_output("pdeathsig", STARTUP_S)
    assert default.tail()[0] == f"pdeathsig {int(signal.SIGKILL)}"
    assert off.tail()[0] == "pdeathsig 0"


# --------------------------------------------------------------------------- Ctrl-C while a child starts

SLEEPER = [PY, "-c", "import time; print('ready', flush=True); time.sleep(600)"]


def _interrupting_popen(monkeypatch, after: int = 1):
    """Make the ``after``-th Popen of the supervisor receive SIGINT just before it returns (the
    child exists; the caller does not know it yet), as a Ctrl-C during a slow start does."""
    import subprocess as real

    from rfpid_bringup import process_supervisor

    calls, original = [], real.Popen

    def popen(*args, **kwargs):
        child = original(*args, **kwargs)
        calls.append(child.pid)
        if len(calls) == after:
            signal.raise_signal(signal.SIGINT)
        return child

    monkeypatch.setattr(process_supervisor.subprocess, "Popen", popen)
    return calls


@pytest.mark.process
def test_ctrl_c_while_a_child_starts_leaves_no_child_behind(tmp_path, monkeypatch):
    """A KeyboardInterrupt raised inside Popen left a child that no teardown knew of."""
    pids = _interrupting_popen(monkeypatch, after=2)
    with pytest.raises(KeyboardInterrupt):
        with ProcessGroup(tmp_path, sigint_timeout_s=1.0) as group:
            group.start("first", SLEEPER)
            group.start("second", SLEEPER)
            group.start("third", SLEEPER)
    assert len(pids) == 2 and sorted(group.nodes) == ["first", "second"]
    assert not [p for p in pids if alive(p)]


# --------------------------------------------------------------------------- how many vehicles


def test_vehicle_limit_follows_cpus_memory_and_participants():
    from rfpid_bringup.vehicle_capacity import VEHICLES, vehicle_limit

    gb = 1_000_000_000
    assert vehicle_limit(False, 2, 24 * gb)[0] == 8            # lockstep: 4 a CPU
    assert vehicle_limit(True, 2, 24 * gb)[0] == 2             # real time: 0.6 CPU a vehicle within 75 %
    assert vehicle_limit(False, 16, 4 * gb) == (4, vehicle_limit(False, 16, 4 * gb)[1])  # half of 4 GB
    assert "memory" in vehicle_limit(False, 16, 4 * gb)[1]
    assert vehicle_limit(False, 64, 512 * gb)[0] == VEHICLES.hi == 29   # 120 participants a host
    assert "participants" in vehicle_limit(False, 64, 512 * gb)[1]
    assert vehicle_limit(True, 1, gb // 10)[0] == 1             # one vehicle is always tried


def test_too_many_vehicles_are_refused_in_one_line_before_anything_starts(tmp_path, monkeypatch, capsys):
    """Finding 8: `--vehicles 50` started 150+ processes that the machine could not run."""
    from rfpid_bringup import vehicle_capacity
    from rfpid_bringup.cli import main

    monkeypatch.setattr(vehicle_capacity, "machine_resources", lambda: (2.0, 24_000_000_000))
    monkeypatch.setattr(ProcessGroup, "start", lambda *a, **k: pytest.fail("a process was started"))
    log_dir = tmp_path / "logs"
    common = ["launch", "--case", "figure8", "--no-record", "--log-dir", str(log_dir)]
    assert main([*common, "--vehicles", "9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicles: 9 is more than this machine" in err and "at most 8" in err, err
    assert main([*common, "--vehicles", "3", "--real-time"]) == 2
    assert "at most 2 (real time" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main([*common, "--vehicles", "50"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicles" in err and "120 DDS participants" in err, err
    assert not log_dir.exists()


# --------------------------------------------------------------------------- start-up: timeout, Ctrl-C


def _children_of_this_process() -> set[int]:
    return set(children(os.getpid()))


@pytest.mark.graph
def test_startup_timeout_counts_the_time_spent_starting_processes(tmp_path, monkeypatch, config_dir):
    """Starting processes was outside the timed start-up: on a machine short of CPU, 150 starts
    took minutes and the 30 s start-up timeout never fired."""
    from rfpid_bringup.launcher import LaunchError, launch_flight

    started = []
    original = ProcessGroup.start

    def slow_start(self, name, argv, **kwargs):
        time.sleep(2.0)                 # a start on an overloaded machine
        started.append(name)
        return original(self, name, argv, **kwargs)

    monkeypatch.setattr(ProcessGroup, "start", slow_start)
    with pytest.raises(LaunchError, match=r"did not start within 3 s: 2 of 3 node processes started"):
        launch_flight(config_dir, "figure8", "pid", duration_s=1.0, progress=False, log_dir=tmp_path / "logs",
                      startup_timeout_s=3.0)
    assert started == ["trajectory", "position_loop"]
    assert not _children_of_this_process()


@pytest.mark.graph
def test_ctrl_c_during_startup_stops_every_node_promptly(tmp_path, monkeypatch, config_dir):
    """Ctrl-C during start-up: a child started in the window was left running, and (with many
    vehicles) the teardown hung in rclpy for minutes."""
    from rfpid_bringup.launcher import launch_flight

    pids = _interrupting_popen(monkeypatch, after=2)
    seen: set[int] = set()
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            seen.update(_children_of_this_process())
            time.sleep(0.02)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            launch_flight(config_dir, "figure8", "pid", duration_s=1.0, vehicles=2, progress=False,
                          log_dir=tmp_path / "logs", record=tmp_path / "run.mcap")
        stopped_s = time.monotonic() - t0
    finally:
        stop.set()
        watcher.join()
    assert len(pids) == 2                      # nothing was started after the interrupt
    assert not [p for p in set(pids) | seen if alive(p)]
    assert stopped_s < 10.0, stopped_s         # teardown before the flight: SIGINT, 2 s, SIGTERM, 1 s, SIGKILL


@pytest.mark.graph
def test_sigint_to_a_starting_launcher_ends_it_with_130_and_no_node_left(tmp_path):
    launcher = subprocess.Popen(
        [PY, "-m", "rfpid_bringup.cli", "launch", "--processes", "--case", "figure8", "--controller", "pid",
         "--vehicles", "2", "--duration", "60", "--record", str(tmp_path / "run.mcap"),
         "--log-dir", str(tmp_path / "logs")],
        env=_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    seen: set[int] = set()
    try:
        wait_until(lambda: seen.update(children(launcher.pid)) or len(seen) >= 3 or launcher.poll() is not None,
                   STARTUP_S, "the launcher to start its nodes", poll_s=0.01)
        launcher.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        while launcher.poll() is None and time.monotonic() - t0 < 30:
            seen.update(children(launcher.pid))
            time.sleep(0.02)
        stopped_s = time.monotonic() - t0
        assert launcher.returncode == 130, launcher.stderr.read()
        assert "interrupted" in launcher.stderr.read()
        assert stopped_s < 10.0, stopped_s
        wait_until(lambda: not any(alive(p) for p in seen), GONE_S, "every node to be gone")
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        _kill_tree(p for p in seen if alive(p))
        launcher.stderr.close()


@pytest.mark.graph
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_or_sighup_to_a_flying_launcher_ends_it_cleanly_with_a_closed_recording(sig, tmp_path):
    """A service manager (SIGTERM) or a closed terminal (SIGHUP) mid-flight: the launcher tears the
    graph down as on Ctrl-C (they raised SystemExit at whatever bytecode ran), exits 128 + the
    signal's number with one line and no traceback, no node is left, and the recording is closed
    (its summary readable, no recovery needed)."""
    from rfpid_recording.bag_reader import open_summary

    record = tmp_path / "run.mcap"
    launcher = subprocess.Popen(
        [PY, "-m", "rfpid_bringup.cli", "launch", "--case", "figure8", "--controller", "pid", "--real-time",
         "--duration", "120", "--record", str(record), "--log-dir", str(tmp_path / "logs")],
        env=_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    seen: set[int] = set()
    try:
        sizes: set[int] = set()

        def flying():
            seen.update(children(launcher.pid))
            sizes.add(_size(record))
            assert launcher.poll() is None, launcher.stderr.read()
            return len(sizes - {0}) >= 2     # the recorder has flushed chunks of the flight
        wait_until(flying, STARTUP_S, "the launch to fly and record")
        launcher.send_signal(sig)
        launcher.wait(timeout=60)
        err = launcher.stderr.read()
        assert launcher.returncode == 128 + sig, err
        assert f"rfpid launch: stopped by {signal.Signals(sig).name}" in err and "Traceback" not in err, err
        wait_until(lambda: not any(alive(p) for p in seen), GONE_S, "every node to be gone")
        summary = open_summary(record)
        assert summary.message_count > 0
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        _kill_tree(p for p in seen if alive(p))
        launcher.stderr.close()
