"""The process table as /proc shows it, read independently of the process supervisor under test."""

from __future__ import annotations

import os
from typing import Iterator

GONE = (b"Z", b"X")   # zombie, dead: exited, whether reaped or not


def stat_fields(pid: int) -> list[bytes] | None:
    """``/proc/<pid>/stat`` after the command name (state, ppid, pgrp, …); None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return None
    return stat[stat.rfind(b")") + 2:].split()   # the command name may hold spaces and parentheses


def alive(pid: int) -> bool:
    """True if ``pid`` is a running (non-zombie) process."""
    fields = stat_fields(pid)
    return fields is not None and fields[0] not in GONE


def live_processes() -> Iterator[tuple[int, list[bytes]]]:
    """(pid, stat fields) of every running process."""
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            fields = stat_fields(int(entry.name))
            if fields is not None and fields[0] not in GONE:
                yield int(entry.name), fields


def children(pid: int) -> dict[int, str]:
    """Live child processes of ``pid``: pid -> command line."""
    out = {}
    for child, fields in live_processes():
        if int(fields[1]) == pid:
            try:
                with open(f"/proc/{child}/cmdline", "rb") as f:
                    out[child] = f.read().replace(b"\x00", b" ").decode(errors="replace")
            except OSError:
                continue
    return out


def group_members(pgid: int) -> list[int]:
    """Live processes of process group ``pgid``."""
    return [pid for pid, fields in live_processes() if int(fields[2]) == pgid]


def signal_state(pid: int) -> str:
    """The SigBlk / SigIgn / SigCgt masks of ``/proc/<pid>/status`` (bit n-1 is signal n; SIGINT is
    0x2), for failure messages of tests that signal a process; "" if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            lines = [line.split() for line in f if line.startswith(("SigBlk", "SigIgn", "SigCgt"))]
    except OSError:
        return ""
    return " ".join(f"{name}{value.lstrip('0') or '0'}" for name, value in lines)
