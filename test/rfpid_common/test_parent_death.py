"""rfpid_common.parent_death: a child that asked for it dies with its parent, also when the parent
is SIGKILLed, and one whose parent died before it asked exits at once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from proc_table import alive

# A parent that forks one child and waits; the child asks to die with it (after DELAY s), writes
# MARK once it has asked, and would then sleep a minute.
PARENT = """
import os, sys, time
from rfpid_common.parent_death import die_with_parent
delay, mark = float(sys.argv[1]), sys.argv[2]
parent = os.getpid()
child = os.fork()
if child == 0:
    time.sleep(delay)
    die_with_parent(parent)
    open(mark, "w").close()
    time.sleep(60)
    os._exit(0)
print(child, flush=True)
time.sleep(0.0 if delay else 60)
"""


def _wait_gone(pid: int, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while alive(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


@pytest.mark.process
def test_a_child_dies_with_its_sigkilled_parent(tmp_path):
    mark = tmp_path / "asked"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, "0", str(mark)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    try:
        deadline = time.monotonic() + 30
        while not mark.exists():
            assert time.monotonic() < deadline and alive(child), "the child never asked"
            time.sleep(0.02)
        assert alive(child)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        assert _wait_gone(child), "the child outlived its SIGKILLed parent"
    finally:
        parent.kill()
        parent.wait()
        parent.stdout.close()
        if alive(child):
            os.kill(child, signal.SIGKILL)


@pytest.mark.process
def test_a_child_whose_parent_is_already_gone_exits_at_once(tmp_path):
    mark = tmp_path / "asked"
    # The parent exits at once; the child asks 0.5 s later, finds another parent and exits (255).
    parent = subprocess.run([sys.executable, "-c", PARENT.replace("time.sleep(0.0 if delay else 60)", ""), "0.5",
                             str(mark)], capture_output=True, text=True, timeout=60)
    child = int(parent.stdout)
    try:
        assert _wait_gone(child), "the orphaned child ran on"
        assert not mark.exists()
    finally:
        if alive(child):
            os.kill(child, signal.SIGKILL)
