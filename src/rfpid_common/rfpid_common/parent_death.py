"""Child processes that end with their parent, even when it is SIGKILLed (Linux, no rclpy).

``prctl(PR_SET_PDEATHSIG, sig)`` asks the kernel to send ``sig`` to the calling process when the
thread that forked it ends: a parent killed with SIGKILL (a job scheduler's time limit, the OOM
killer) can clean nothing up, and its children would otherwise run on, re-parented to init. A
parent that died between the fork and the ``prctl`` is caught by comparing ``getppid()`` with the
parent's pid. Elsewhere than Linux :func:`libc_prctl` is None and nothing is set.
"""

from __future__ import annotations

import ctypes
import os
import signal

PR_SET_PDEATHSIG = 1
_prctl = None


def libc_prctl():
    """libc's ``prctl`` as a ctypes function (resolved once), None where there is none. Resolve it
    before forking when the child may only call async-signal-safe code (a ``preexec_fn``)."""
    global _prctl
    if _prctl is None:
        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl
        except (AttributeError, OSError):
            return None
        prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
        prctl.restype = ctypes.c_int
        _prctl = prctl
    return _prctl


def die_with_parent(parent_pid: int, sig: int = signal.SIGKILL) -> bool:
    """In a child: get ``sig`` when the parent's forking thread ends; exit at once (status 255)
    if ``parent_pid`` is already gone. False where ``prctl`` is not available."""
    prctl = libc_prctl()
    if prctl is None or prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        return False
    if os.getppid() != parent_pid:
        os._exit(255)
    return True


__all__ = ["PR_SET_PDEATHSIG", "die_with_parent", "libc_prctl"]
