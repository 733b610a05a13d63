"""The suite's shared fixtures and rules: markers, the core guard, one DDS domain range per worker.

Markers (registered in ``pytest.ini``; docs/architecture.md, "Testing"):

``core``
    Given to every test not marked ``graph`` or ``process``: no child process, no socket, no
    rclpy context. While a core test runs, starting a process (``subprocess``, ``os.fork``,
    ``multiprocessing``), binding or connecting a socket, or initialising an rclpy context raises
    :class:`CoreTestEscaped` naming the test and what it did, so the marker cannot drift from the
    truth. ``pytest -m core`` is the loop to run while working on the core.
``graph``
    Real nodes over DDS (composed or as processes), in an isolated domain.
``process``
    Child processes or sockets, but no DDS graph (CLI runs, the Dask cluster, colcon).
``slow``
    Takes more than about 10 s on an idle 2-core machine.

Parallel runs (pytest-xdist, ``-n`` in ``pytest.ini``): each worker gets its own slice of the
automatic ROS domain ids through ``RFPID_DOMAIN_IDS``, which its graphs and every child they
start inherit, so two workers can never pick one domain at the same moment; pytest gives each
worker its own temporary folders.

Property tests draw the same examples on every run (profile ``ci``, the default): a test run
gives the same verdict on the same code. ``HYPOTHESIS_PROFILE=explore`` draws fresh random
examples on each run (1000 for a test that sets no count of its own) to look for new
counterexamples; add each one found as an ``@example``.
"""

from __future__ import annotations

import _posixsubprocess
import os
import shutil
import signal
import socket
import subprocess
import warnings
from pathlib import Path

import pytest
from hypothesis import settings
from repo_paths import CONFIG_DIR

from rfpid_bringup.ros_environment import (
    CANDIDATE_DOMAIN_IDS,
    DOMAIN_RANGE_VARIABLE,
    FASTDDS_PROFILE,
    PROFILES_VARIABLE,
)

settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

NOT_CORE = ("graph", "process")


def worker_domain_range(worker: str, workers: int) -> str:
    """``LO-HI`` of worker ``gwK``'s contiguous slice of the automatic domain ids (one of ``workers``)."""
    k = int(worker.removeprefix("gw"))
    ids = CANDIDATE_DOMAIN_IDS
    lo, hi = k * len(ids) // workers, (k + 1) * len(ids) // workers
    return f"{ids[lo]}-{ids[hi - 1]}"


def sigint_as_from_a_terminal() -> None:
    """Give SIGINT Python's handler if this process started with it ignored. A non-interactive
    shell starts a background job (``.ci/run &``, ``nohup … &``) with SIGINT and SIGQUIT ignored,
    Python then leaves SIGINT ignored, and every child a test starts inherits that: the tests of
    Ctrl-C would send a signal nobody receives. The suite runs as if started from a terminal."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_configure(config):
    sigint_as_from_a_terminal()   # in the main process and in every xdist worker
    # The graph's Fast DDS profile (100 ms heartbeats), as the launcher gives it: Fast DDS reads it
    # when a process creates its first participant, so a test worker sets it before any test does.
    os.environ.setdefault(PROFILES_VARIABLE, str(FASTDDS_PROFILE))
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        os.environ[DOMAIN_RANGE_VARIABLE] = worker_domain_range(worker, int(os.environ["PYTEST_XDIST_WORKER_COUNT"]))


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark ``core`` every test that is not ``graph`` or ``process`` (before ``-m`` selects), and
    put the files with the most ``slow`` tests first: xdist hands out files in this order, so the
    long ones start at once and the short ones fill the gaps at the end (longest first)."""
    slow: dict = {}   # test file → its number of slow tests
    for item in items:
        if not any(item.get_closest_marker(m) for m in NOT_CORE):
            item.add_marker(pytest.mark.core)
        slow[item.path] = slow.get(item.path, 0) + (item.get_closest_marker("slow") is not None)
    items.sort(key=lambda item: -slow[item.path])   # stable: a file's tests keep their order


class CoreTestEscaped(RuntimeError):
    """A test marked core did something only a graph or process test may do."""


@pytest.fixture(autouse=True)
def _core_tests_stay_core(request, monkeypatch):
    """Inside a core test, refuse what makes a test ``graph`` or ``process`` (see the module docstring)."""
    if request.node.get_closest_marker("core") is None:
        yield
        return
    import rclpy.context

    def refuse(what: str):
        def refused(*args, **kwargs):
            raise CoreTestEscaped(f"{request.node.nodeid} is marked core but {what}: mark it graph or process")
        return refused

    monkeypatch.setattr(_posixsubprocess, "fork_exec", refuse("starts a child process"))   # multiprocessing
    monkeypatch.setattr(subprocess, "_fork_exec", refuse("starts a child process"))        # subprocess's own alias
    for name in ("fork", "forkpty", "posix_spawn", "posix_spawnp"):
        monkeypatch.setattr(os, name, refuse("starts a child process"))
    for name in ("bind", "connect", "connect_ex"):
        monkeypatch.setattr(socket.socket, name, refuse("opens a socket"))
    monkeypatch.setattr(rclpy.context.Context, "init", refuse("initialises an rclpy context"))
    yield


def _os_ignores(sig: int) -> bool:
    """Whether the process's disposition of ``sig`` is SIG_IGN as the kernel sees it (sigaction),
    which Python's ``signal.getsignal`` does not show when C code (a library's handler) set it."""
    import ctypes

    class SigAction(ctypes.Structure):   # glibc's struct sigaction on Linux
        _fields_ = [("handler", ctypes.c_void_p), ("mask", ctypes.c_ulong * 16), ("flags", ctypes.c_int),
                    ("restorer", ctypes.c_void_p)]

    action = SigAction()
    if ctypes.CDLL(None, use_errno=True).sigaction(sig, None, ctypes.byref(action)) != 0:
        return False
    return action.handler == 1   # SIG_IGN


@pytest.fixture(autouse=True)
def _signal_handlers_restored(request):
    """Every test starts with the SIGINT and SIGTERM handlers of the one before: a test (or code it
    calls in-process) that leaves one changed gets a warning naming it, and the handler back. A
    SIGINT left ignored (or blocked) would otherwise be inherited by every child the worker starts
    next (and Ctrl-C tests fail in cascade), also when C code did it behind Python's back."""
    # Start from an OS-level state that matches Python's view: re-installing Python's handler also
    # undoes a handler that C code put under it (which signal.getsignal cannot see).
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not None:
            signal.signal(sig, signal.getsignal(sig))
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    blocked_before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    yield
    # Blocked in this (main) thread: never delivered here, and blocked in every child forked from it.
    for sig in set(signal.pthread_sigmask(signal.SIG_BLOCK, [])) - set(blocked_before):
        if sig in saved:
            warnings.warn(f"{request.node.nodeid} left {sig.name} blocked in the main thread; unblocked",
                          RuntimeWarning, stacklevel=1)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, [sig])
    for sig, handler in saved.items():
        if handler is not None and signal.getsignal(sig) != handler:
            warnings.warn(f"{request.node.nodeid} left the {sig.name} handler changed "
                          f"({signal.getsignal(sig)!r}); restored", RuntimeWarning, stacklevel=1)
            signal.signal(sig, handler)
        elif handler not in (None, signal.SIG_IGN) and _os_ignores(sig):
            warnings.warn(f"{request.node.nodeid} left {sig.name} ignored at the OS level (Python's handler "
                          f"{handler!r} not called); restored", RuntimeWarning, stacklevel=1)
            signal.signal(sig, handler)


@pytest.fixture
def config_dir() -> Path:
    return CONFIG_DIR


@pytest.fixture
def untuned_config_dir(tmp_path) -> Path:
    """The shipped configuration without config/tuned/: every variant flies controller.yaml's values
    (for tests whose expectations are those values)."""
    copy = tmp_path / "config_untuned"
    shutil.copytree(CONFIG_DIR, copy, ignore=shutil.ignore_patterns("tuned"))
    return copy


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for child processes: an isolated localhost DDS domain, unbuffered output."""
    from rfpid_bringup.ros_environment import isolated_ros_env

    env = isolated_ros_env()
    env["PYTHONUNBUFFERED"] = "1"
    return env
