"""Start, watch and stop a group of node processes (what ``ros2 launch`` does for us).

Generic: a node is a name and an argv. Each runs in its own session
(``start_new_session=True``), so it is the leader of its own process group and
a terminal Ctrl-C reaches only the supervisor, which then forwards the signals
itself, in order, to each whole group::

    env = isolated_ros_env()
    with ProcessGroup(log_dir, env=env) as group:
        group.start("talker", [sys.executable, "-m", "pkg.talker",
                               *ros_args(params_files=["talker.yaml"], remaps={"out": "chatter"},
                                         params={"use_sim_time": True})])
        failed = group.wait_any()          # blocks until a node exits
        if failed is not None:
            print(failed)                  # name, exit code, last log lines

Output: stdout and stderr of a node are merged into one pipe; a reader thread
writes every line to ``<log_dir>/<name>.log`` (flushed per line), keeps the
last ``tail_lines`` lines in memory and optionally echoes them. Children get
``PYTHONUNBUFFERED=1`` and ``ROS_LOG_DIR=<log_dir>`` unless the environment
already sets them, so Python prints are not lost in a buffer when a node is
killed, and rcl's own log files land beside ours instead of in ``~/.ros/log``.

Exit detection: a node that exits before :meth:`ProcessGroup.shutdown` is an
unexpected exit; :meth:`ProcessGroup.wait_any`, :meth:`ProcessGroup.exited`
and :meth:`ProcessGroup.check` report it as a :class:`NodeExit` (name, pid,
exit code, log path, last lines). Exit codes follow :mod:`subprocess`: negative
means killed by that signal. An exited node is not reaped until shutdown: its
zombie keeps its pid, hence its process-group id, from being reused, so
signalling the group later can never hit an unrelated process.

Teardown (:meth:`ProcessGroup.shutdown`, always run by the context manager,
also on exceptions and KeyboardInterrupt): SIGINT to every group, wait up to
``sigint_timeout_s`` for every process of every group (read from ``/proc``,
so grandchildren count) to be gone, then SIGTERM and ``sigterm_timeout_s``,
then SIGKILL and ``sigkill_timeout_s``; then all leaders are reaped. A second
SIGINT or a SIGTERM during teardown skips to the next signal at once. Inside
the ``with`` block SIGTERM and SIGHUP to the supervisor raise
:class:`Terminated` (``SystemExit(128 + signum)``) so teardown runs and the supervisor exits with the
conventional code. A signal that arrives while a child is being started is held
back until the child is registered (raised inside ``Popen`` it would leave a
child no teardown knows of, or be lost in an at-fork hook).

Dying with the supervisor: a supervisor killed by SIGKILL cannot clean up, so
each child is started with the Linux parent-death signal
(``prctl(PR_SET_PDEATHSIG)``, ``parent_death_signal``, default SIGKILL; None
turns it off): the kernel sends it to the child the moment the supervisor
dies. The kernel ties it to the *thread* that forked, so children are always
forked from a thread that lives as long as the process (the main thread, or
a daemon spawner thread when :meth:`ProcessGroup.start` is called from
another thread); a supervisor that died between fork and ``prctl`` is caught
by comparing ``getppid()``. SIGKILL because nobody is left to escalate: a
child that ignored a gentler signal would fly on (a recorder killed so loses
at most its last flush interval; ``rfpid recover`` rebuilds the file).
Limits: a grandchild that moves to another process group or session escapes
the group signals, and grandchildren get no parent-death signal. Linux only
(``/proc``, ``waitid``, ``prctl``).
"""

from __future__ import annotations

import collections
import json
import numbers
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from rfpid_common.parent_death import PR_SET_PDEATHSIG, libc_prctl

_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
_POLL_S = 0.02
_YAML_ESCAPE = re.compile("[\x7f-\x9f\u2028\u2029\ufeff\ufffe\uffff]")


# --------------------------------------------------------------------------- ros args


def _param_value_text(value: Any) -> str:
    """A ``-p name:=value`` value as rcl's YAML parser reads it back to the same type."""
    if isinstance(value, bool) or getattr(getattr(value, "dtype", None), "kind", "") == "b":  # numpy bool too
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        value = float(value)
        if 0.0 < abs(value) < sys.float_info.min:
            raise ValueError(f"subnormal double {value!r}: rcl's parser (strtod underflow) reads it as a string")
        return repr(value)  # always has '.', 'e', 'inf' or 'nan': stays a double
    if isinstance(value, str):
        if "\x00" in value:
            raise ValueError("a parameter string cannot contain NUL")
        # A YAML double-quoted scalar is always a string. Characters libyaml
        # refuses raw (non-printables) or folds (line separators) are escaped.
        return _YAML_ESCAPE.sub(lambda m: f"\\u{ord(m.group()):04x}", json.dumps(value, ensure_ascii=False))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_param_value_text(v) for v in value) + "]"
    raise TypeError(f"unsupported parameter value {value!r}")


def _pairs(remaps: Mapping[str, str] | Iterable[tuple[str, str]]) -> list[tuple[str, str]]:
    return list(remaps.items()) if isinstance(remaps, Mapping) else [tuple(p) for p in remaps]


def ros_args(
    *,
    params_files: Iterable[str | os.PathLike] = (),
    remaps: Mapping[str, str] | Iterable[tuple[str, str]] = (),
    params: Mapping[str, Any] | None = None,
    node_name: str | None = None,
    namespace: str | None = None,
    log_level: str | None = None,
    enclave: str | None = None,
) -> list[str]:
    """Standard ``--ros-args`` arguments, to append to a node's argv.

    ``--ros-args [--params-file F]... [-r __node:=N] [-r __ns:=/NS] [-r old:=new]...
    [-p name:=value]... [--log-level L] [--enclave E] --`` (the trailing ``--`` ends the ROS
    arguments so anything appended later stays a program argument). Values:
    bool -> ``true``/``false``, int, float (always with a ``.``/exponent, so a
    double stays a double; subnormals raise ValueError because rcl would read
    them as strings), str (double-quoted, so ``"1"`` stays a string; NUL raises
    ValueError), lists of those. Returns ``[]`` when there is nothing to pass.
    """
    out: list[str] = []
    for f in params_files:
        out += ["--params-file", os.fspath(f)]
    if node_name is not None:
        out += ["-r", f"__node:={node_name}"]
    if namespace is not None:
        out += ["-r", f"__ns:={namespace if namespace.startswith('/') else '/' + namespace}"]
    for old, new in _pairs(remaps):
        out += ["-r", f"{old}:={new}"]
    for name, value in (params or {}).items():
        out += ["-p", f"{name}:={_param_value_text(value)}"]
    if log_level is not None:
        out += ["--log-level", log_level]
    if enclave is not None:
        out += ["--enclave", enclave]
    return ["--ros-args", *out, "--"] if out else []


# --------------------------------------------------------------------------- reports


def describe_returncode(returncode: int) -> str:
    """``'code 3'`` or ``'signal SIGKILL (-9)'``."""
    if returncode < 0:
        try:
            return f"signal {signal.Signals(-returncode).name} ({returncode})"
        except ValueError:
            return f"signal {-returncode} ({returncode})"
    return f"code {returncode}"


@dataclass(frozen=True)
class NodeExit:
    """A node process that exited: who, how, and what it said last."""

    name: str
    pid: int
    returncode: int
    log_path: Path
    tail: tuple[str, ...]

    def __str__(self) -> str:
        head = f"node '{self.name}' (pid {self.pid}) exited with {describe_returncode(self.returncode)}"
        if not self.tail:
            return f"{head}; no output (log: {self.log_path})"
        lines = "\n".join("    " + line for line in self.tail)
        return f"{head}; last {len(self.tail)} lines of {self.log_path}:\n{lines}"


class NodeExitedError(RuntimeError):
    """Raised by :meth:`ProcessGroup.check` when nodes exited unexpectedly."""

    def __init__(self, exits: Sequence[NodeExit]):
        self.exits = tuple(exits)
        super().__init__("\n".join(str(e) for e in self.exits))


# --------------------------------------------------------------------------- /proc


def _live_pgids(pgids: set[int]) -> set[int]:
    """The subset of ``pgids`` that still has a running (non-zombie) member."""
    live: set[int] = set()
    if not pgids:
        return live
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                stat = f.read()
        except OSError:
            continue
        # pid (comm) state ppid pgrp ...; comm may contain spaces and parentheses
        fields = stat[stat.rfind(b")") + 2 :].split()
        if len(fields) > 2 and fields[0] not in (b"Z", b"X") and int(fields[2]) in pgids:
            live.add(int(fields[2]))
    return live


# --------------------------------------------------------------------------- dying with the parent

def _parent_death_preexec(sig: int):
    """A ``preexec_fn``: the child gets ``sig`` when the thread that forked it dies
    (:mod:`rfpid_common.parent_death`).

    Runs in the child between fork and exec, so it only calls the ctypes function resolved
    beforehand and ``os`` functions. If the parent is already gone (it died before ``prctl``
    ran), the child exits at once instead of running orphaned.
    """
    prctl, parent = libc_prctl(), os.getpid()

    def preexec() -> None:
        if prctl is None:
            return
        if prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0 or os.getppid() != parent:
            os._exit(255)

    return preexec


class Terminated(SystemExit):
    """SIGTERM or SIGHUP ended the command: exit status ``128 + signum``, as a shell reports it."""

    def __init__(self, signum: int):
        super().__init__(128 + signum)
        self.signum = signum
        self.name = signal.Signals(signum).name


class _Spawner:
    """A daemon thread that lives as long as the process and forks children on request.

    The parent-death signal fires when the forking *thread* ends, so a child started from a
    short-lived thread would be killed with that thread; such requests are run here instead.
    """

    _lock = threading.Lock()
    _requests: queue.Queue | None = None

    @classmethod
    def run(cls, fn: Callable[[], Any]) -> Any:
        if threading.current_thread() is threading.main_thread():
            return fn()
        with cls._lock:
            if cls._requests is None:
                cls._requests = queue.Queue()
                threading.Thread(target=cls._serve, args=(cls._requests,), daemon=True, name="spawner").start()
        done: queue.Queue = queue.Queue(maxsize=1)
        cls._requests.put((fn, done))
        ok, value = done.get()
        if not ok:
            raise value
        return value

    @staticmethod
    def _serve(requests: queue.Queue) -> None:
        while True:
            fn, done = requests.get()
            try:
                done.put((True, fn()))
            except BaseException as err:  # handed to the caller
                done.put((False, err))


class _signals_held:
    """Hold ``signals`` back while the block runs; then let the first one received act, through
    the handler that was in place (main thread only; elsewhere a no-op, as Python runs signal
    handlers in the main thread)."""

    def __init__(self, signals: Iterable[int]):
        self.signals = tuple(signals)
        self.received: list[int] = []
        self.saved: dict[int, Any] = {}

    def __enter__(self) -> "_signals_held":
        if threading.current_thread() is threading.main_thread():
            self.saved = {sig: signal.signal(sig, lambda signum, frame: self.received.append(signum))
                          for sig in self.signals}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.saved.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        if self.received:
            sig = self.received[0]
            handler = self.saved.get(sig)
            if callable(handler):
                handler(sig, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(sig)


# --------------------------------------------------------------------------- one node


class NodeProcess:
    """One child process in its own session, with its output captured.

    Created and started by :meth:`ProcessGroup.start`; usable alone as well.
    """

    def __init__(
        self,
        name: str,
        argv: Sequence[str],
        *,
        log_dir: str | os.PathLike,
        env: Mapping[str, str] | None = None,
        cwd: str | os.PathLike | None = None,
        tail_lines: int = 50,
        echo: Callable[[str, str], None] | None = None,
        parent_death_signal: int | None = signal.SIGKILL,
    ):
        if not _NAME_RE.match(name):
            raise ValueError(f"node name {name!r}: use letters, digits, '_', '.', '-'")
        if not argv:
            raise ValueError(f"node {name!r}: empty argv")
        self.name = name
        self.argv = list(argv)
        self.log_path = Path(log_dir) / f"{name}.log"
        self._env = dict(os.environ if env is None else env)
        self._env.setdefault("PYTHONUNBUFFERED", "1")
        self._env.setdefault("ROS_LOG_DIR", os.fspath(log_dir))
        self.parent_death_signal = parent_death_signal
        self._cwd = cwd
        self._tail: collections.deque[str] = collections.deque(maxlen=tail_lines)
        self._echo = echo
        self._cond = threading.Condition()
        self._popen: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._returncode: int | None = None

    # -- life cycle

    def start(self) -> None:
        """Start the process (its own session and process group, the parent-death signal set) and
        its reader thread."""
        if self._popen is not None:
            raise RuntimeError(f"node {self.name!r} already started")
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "wb")
        sig = self.parent_death_signal
        # Signals are held back until the child and its reader are set up (see ProcessGroup.start).
        with _signals_held((signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
            try:
                self._popen = _Spawner.run(lambda: subprocess.Popen(
                    self.argv,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                    env=self._env,
                    cwd=self._cwd,
                    start_new_session=True,
                    preexec_fn=None if sig is None else _parent_death_preexec(sig),
                ))
            except BaseException:
                log.close()
                raise
            self._reader = threading.Thread(target=self._read, args=(self._popen.stdout, log), daemon=True,
                                            name=f"log-{self.name}")
            self._reader.start()

    def _read(self, pipe, log) -> None:
        with pipe, log:
            for raw in iter(pipe.readline, b""):
                log.write(raw)
                log.flush()
                line = raw.decode("utf-8", "replace").rstrip("\r\n")
                with self._cond:
                    self._tail.append(line)
                    self._cond.notify_all()
                if self._echo is not None:
                    self._echo(self.name, line)
        with self._cond:
            self._cond.notify_all()

    @property
    def pid(self) -> int:
        if self._popen is None:
            raise RuntimeError(f"node {self.name!r} not started")
        return self._popen.pid

    def exit_status(self) -> int | None:
        """Exit code if the process has exited, else None. Does not reap it."""
        if self._returncode is None and self._popen is not None:
            if self._popen.returncode is not None:
                self._returncode = self._popen.returncode
            else:
                try:
                    info = os.waitid(os.P_PID, self._popen.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
                except ChildProcessError:  # reaped elsewhere
                    info = None
                    self._returncode = self._popen.wait()
                if info is not None:
                    exited = info.si_code == os.CLD_EXITED
                    self._returncode = info.si_status if exited else -info.si_status
        return self._returncode

    @property
    def running(self) -> bool:
        return self._popen is not None and self.exit_status() is None

    def signal_group(self, sig: int) -> bool:
        """Send ``sig`` to the node's whole process group; False if nobody is left."""
        if self._popen is None or self._popen.returncode is not None:
            return False  # reaped: the group id may belong to someone else now
        try:
            os.killpg(self._popen.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def reap(self, reader_timeout_s: float = 2.0) -> int:
        """Wait for the (already signalled or exited) process, collect its code, finish the log."""
        if self._popen is None:
            raise RuntimeError(f"node {self.name!r} not started")
        self._returncode = self._popen.wait()
        if self._reader is not None:
            self._reader.join(reader_timeout_s)
        return self._returncode

    # -- output

    def tail(self, n: int | None = None) -> list[str]:
        """The last ``n`` (default: all kept) lines of output."""
        with self._cond:
            lines = list(self._tail)
        return lines if n is None else lines[-n:] if n > 0 else []

    def output_finished(self, timeout_s: float) -> bool:
        """Wait until the output pipe reached end of file (all lines are in the tail)."""
        if self._reader is None:
            return True
        self._reader.join(timeout_s)
        return not self._reader.is_alive()

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        """True once ``text`` appears in the node's log, False after ``timeout_s`` or at exit."""
        deadline = time.monotonic() + timeout_s
        needle = text.encode()
        with self._cond:
            while True:
                finished = self._reader is not None and not self._reader.is_alive()
                try:
                    if needle in self.log_path.read_bytes():
                        return True
                except FileNotFoundError:
                    pass
                left = deadline - time.monotonic()
                if left <= 0 or finished:
                    return False
                self._cond.wait(min(left, 0.2))

    def exit_report(self, reader_timeout_s: float = 1.0) -> NodeExit | None:
        """A :class:`NodeExit` if the process has exited (waits briefly for its last lines)."""
        code = self.exit_status()
        if code is None:
            return None
        self.output_finished(reader_timeout_s)
        return NodeExit(self.name, self.pid, code, self.log_path, tuple(self.tail()))


# --------------------------------------------------------------------------- the group


class ProcessGroup:
    """Nodes started together and always stopped together (see module docstring)."""

    def __init__(
        self,
        log_dir: str | os.PathLike,
        *,
        env: Mapping[str, str] | None = None,
        tail_lines: int = 50,
        sigint_timeout_s: float = 5.0,
        sigterm_timeout_s: float = 3.0,
        sigkill_timeout_s: float = 2.0,
        echo: Callable[[str, str], None] | None = None,
        parent_death_signal: int | None = signal.SIGKILL,
    ):
        self.log_dir = Path(log_dir)
        self.env = dict(os.environ if env is None else env)
        self.tail_lines = tail_lines
        self.sigint_timeout_s = sigint_timeout_s
        self.sigterm_timeout_s = sigterm_timeout_s
        self.sigkill_timeout_s = sigkill_timeout_s
        self.echo = echo
        self.parent_death_signal = parent_death_signal
        self.nodes: dict[str, NodeProcess] = {}
        self.returncodes: dict[str, int] | None = None  # set by shutdown
        self._skip = threading.Event()
        self._saved_handlers: dict[int, Any] = {}

    # -- starting

    def start(
        self,
        name: str,
        argv: Sequence[str],
        *,
        env: Mapping[str, str] | None = None,
        cwd: str | os.PathLike | None = None,
    ) -> NodeProcess:
        """Start ``argv`` as node ``name``; ``env`` entries override the group's environment."""
        if self.returncodes is not None:
            raise RuntimeError("process group already shut down")
        if name in self.nodes:
            raise ValueError(f"node name {name!r} already used in this group")
        node = NodeProcess(name, argv, log_dir=self.log_dir, env={**self.env, **(env or {})}, cwd=cwd,
                           tail_lines=self.tail_lines, echo=self.echo, parent_death_signal=self.parent_death_signal)
        # A Ctrl-C raised inside Popen (after the fork, before Popen returns) would leave a child
        # that no teardown knows of; held back until the node is registered, it is raised here.
        with _signals_held((signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
            node.start()
            self.nodes[name] = node
        return node

    # -- watching

    def exited(self) -> list[NodeExit]:
        """Reports for every node that has exited so far, in start order."""
        return [r for r in (n.exit_report() for n in self.nodes.values()) if r is not None]

    def check(self) -> None:
        """Raise :class:`NodeExitedError` if any node has exited."""
        exits = self.exited()
        if exits:
            raise NodeExitedError(exits)

    def wait_any(self, timeout_s: float | None = None) -> NodeExit | None:
        """Block until some node exits and return its report (None on timeout)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            for node in self.nodes.values():
                if node.exit_status() is not None:
                    return node.exit_report()
            if deadline is not None and time.monotonic() >= deadline:
                return None
            time.sleep(_POLL_S)

    # -- stopping

    def shutdown(
        self,
        sigint_timeout_s: float | None = None,
        sigterm_timeout_s: float | None = None,
        sigkill_timeout_s: float | None = None,
    ) -> dict[str, int]:
        """SIGINT, wait, SIGTERM, wait, SIGKILL, wait; reap. Returns exit codes by node name.

        Idempotent. Timeouts default to the ones given to the constructor.
        """
        if self.returncodes is not None:
            return self.returncodes
        steps = (
            (signal.SIGINT, self.sigint_timeout_s if sigint_timeout_s is None else sigint_timeout_s),
            (signal.SIGTERM, self.sigterm_timeout_s if sigterm_timeout_s is None else sigterm_timeout_s),
            (signal.SIGKILL, self.sigkill_timeout_s if sigkill_timeout_s is None else sigkill_timeout_s),
        )
        saved = self._install({signal.SIGINT: self._on_skip, signal.SIGTERM: self._on_skip})
        try:
            pgids = {n.pid: n for n in self.nodes.values()}
            for sig, timeout_s in steps:
                live = _live_pgids(set(pgids))
                if not live:
                    break
                self._skip.clear()
                for pgid in live:
                    pgids[pgid].signal_group(sig)
                deadline = time.monotonic() + timeout_s
                while live and time.monotonic() < deadline and not self._skip.is_set():
                    self._skip.wait(_POLL_S)
                    live = _live_pgids(live)
        finally:
            self.returncodes = {name: node.reap() for name, node in self.nodes.items()}
            self._restore(saved)
        return self.returncodes

    # -- signals (main thread only; elsewhere Python cannot install handlers)

    def _on_skip(self, signum, frame) -> None:
        self._skip.set()

    @staticmethod
    def _on_terminate(signum, frame) -> None:
        raise Terminated(signum)

    @staticmethod
    def _install(handlers: Mapping[int, Callable]) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        return {sig: signal.signal(sig, h) for sig, h in handlers.items()}

    @staticmethod
    def _restore(saved: Mapping[int, Any]) -> None:
        for sig, handler in saved.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)

    def __enter__(self) -> "ProcessGroup":
        self._saved_handlers = self._install({signal.SIGTERM: self._on_terminate, signal.SIGHUP: self._on_terminate})
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.shutdown()
        finally:
            self._restore(self._saved_handlers)
            self._saved_handlers = {}
