"""The suite's guards (test/conftest.py): a core test that starts a process, opens a socket or
initialises an rclpy context fails naming what it did, a process or graph test may do each; and a
suite started as a background job gets Ctrl-C as one started from a terminal."""

from __future__ import annotations

import multiprocessing
import os
import shlex
import socket
import subprocess
import sys

import pytest
from conftest import CoreTestEscaped, worker_domain_range

from rfpid_bringup.ros_environment import CANDIDATE_DOMAIN_IDS, candidate_domain_ids


def test_a_core_test_cannot_start_a_process_open_a_socket_or_an_rclpy_context(request):
    assert request.node.get_closest_marker("core") is not None   # given by the conftest, not written here
    with pytest.raises(CoreTestEscaped, match="marked core but starts a child process"):
        subprocess.run(["true"])
    with pytest.raises(CoreTestEscaped, match="starts a child process"):
        multiprocessing.get_context("spawn").Process(target=print).start()
    with pytest.raises(CoreTestEscaped, match="starts a child process"):
        os.fork()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        with pytest.raises(CoreTestEscaped, match="opens a socket"):
            sock.bind(("127.0.0.1", 0))
        with pytest.raises(CoreTestEscaped, match="opens a socket"):
            sock.connect(("127.0.0.1", 9))
    import rclpy

    with pytest.raises(CoreTestEscaped, match="initialises an rclpy context"):
        rclpy.init(context=rclpy.Context())


@pytest.mark.process
def test_a_process_test_may_start_a_process_and_open_a_socket(request):
    assert request.node.get_closest_marker("core") is None
    assert subprocess.run(["true"]).returncode == 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))


def test_the_workers_domain_ranges_are_disjoint_and_cover_every_candidate():
    for workers in (1, 2, 3, 8):
        ranges = [candidate_domain_ids({"RFPID_DOMAIN_IDS": worker_domain_range(f"gw{k}", workers)})
                  for k in range(workers)]
        assert sum(len(r) for r in ranges) == len(CANDIDATE_DOMAIN_IDS)
        assert sorted(i for r in ranges for i in r) == sorted(CANDIDATE_DOMAIN_IDS)


@pytest.mark.process
@pytest.mark.parametrize("guarded", [False, True])
def test_a_suite_started_as_a_background_job_gets_ctrl_c_as_from_a_terminal(guarded):
    """bash starts `cmd &` with SIGINT ignored and Python keeps it so (SIG_IGN, inherited by every
    child): Ctrl-C tests then failed, in a cascade on one worker, whenever no earlier test of that
    worker had installed a handler. conftest.sigint_as_from_a_terminal gives Python's back."""
    support = os.path.dirname(os.path.abspath(__file__))
    code = (f"import sys; sys.path[:0] = [{os.path.dirname(support)!r}, {support!r}]; import signal; "
            + ("import conftest; conftest.sigint_as_from_a_terminal(); " if guarded else "")
            + "print(signal.getsignal(signal.SIGINT))")   # 1: SIG_IGN
    background = f"{shlex.quote(sys.executable)} -c {shlex.quote(code)} & wait"
    done = subprocess.run(["bash", "-c", background], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == ("<built-in function default_int_handler>" if guarded else "1")
