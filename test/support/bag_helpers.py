"""Helpers shared by the recorder, replay and recovery tests."""

from __future__ import annotations

import selectors
import subprocess
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

TIMEOUT_S = 60.0  # upper bound for start-up and discovery on a loaded 2-core machine


def read_line(proc: subprocess.Popen, timeout: float = TIMEOUT_S) -> str:
    """Next stdout line of ``proc`` ('' if it ended); fails the test on timeout."""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            proc.kill()
            pytest.fail(f"no output from {proc.args[:3]} within {timeout} s")
    return proc.stdout.readline().strip()


def read_all(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Every message of an MCAP file by topic, as (log time, message), read with rosbags."""
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out
