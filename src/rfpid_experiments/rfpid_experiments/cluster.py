"""Batches of headless flights on a Dask distributed cluster (``rfpid compare/tune --dask ADDRESS``).

How it works: :func:`fly_on_cluster` connects a ``distributed.Client`` to the scheduler, checks
that the workers fly with this client's code and configuration files (:func:`flight_fingerprint`),
cuts the specs into batches (:func:`split_batches`: specs of the same controller, scenario and
case next to each other, what the batch engine runs well together; at most ``batch_size``
flights, and no more than an equal share per connected worker), submits one task per batch,
``rfpid_experiments.batch_engine.fly_batch(batch_specs)`` (summaries, no time series), gathers
the batches as they finish and returns the flights in spec order. A
flight is deterministic from its :class:`~rfpid_experiments.flights.FlightSpec`, so the flights
equal those of ``fly_batch(specs)`` run locally, summary for summary, whichever worker flew them
and however the specs were batched. Only bookkeeping runs on the client.

Failures: a task that raises is retried ``retries`` times (Dask's ``retries``); a worker that
dies (killed, out of memory, machine lost) has its batches rescheduled on the others by the
scheduler (up to ``distributed.scheduler.allowed-failures`` deaths per batch, default 3, then
``KilledWorker``). A one-line ``ConfigFileError`` naming the address for: a scheduler not reached
within ``connect_timeout_s`` (also a peer that accepts and never answers, or answers something
else than Dask), a scheduler or worker that cannot import this code, a worker whose code
(sources of :data:`FLIGHT_PACKAGES`, numpy version) or configuration files differ from the
client's, or that does not see the configuration folder, a ConfigFileError raised by a batch.
Ctrl-C (and any error) cancels every batch on the cluster and closes the client; Ctrl-C then
raises ``GridInterrupted`` (a ``KeyboardInterrupt``, as :func:`~rfpid_experiments.flights.fly_grid`
raises) carrying the flights already gathered. A batch already running on a worker cannot be
stopped there: it runs to its end and its result is dropped (so keep a batch to about a minute
of work). With no worker connected, the batches wait for one.

Running a cluster (dask and distributed are in ``requirements.txt``)::

    # one scheduler (port 8786; its dashboard needs bokeh, which is not installed: --no-dashboard)
    .venv/bin/dask scheduler --port 8786 --no-dashboard
    # on every worker machine: one single-threaded worker process per core
    .venv/bin/dask worker tcp://SCHEDULER:8786 --nworkers -1 --nthreads 1 --no-dashboard
    # on the client
    rfpid compare ... --dask tcp://SCHEDULER:8786

Scheduler and workers must run from the same venv or installation as the client (for a source
tree: the same ``PYTHONPATH``): the scheduler unpickles the specs, the workers fly them with their
own code. The specs carry ``config_dir`` as a path string, so every worker must see the
configuration folder at that same path (a shared file system, or an identical copy at the same
path), or the specs leave ``config_dir`` None and each worker flies its own default
configuration (``default_config_dir()``, ``$RFPID_CONFIG_DIR`` first), which must then hold the
client's files. Bitwise-equal numbers across machines also need the same numpy wheels and libm
(same CPU family). ``--nthreads 1``: the flights are numpy-bound Python holding the GIL, so
threads would only queue.

No module here imports rclpy; ``distributed`` is imported only when a cluster is used.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import importlib.util
import math
import threading
import uuid
from pathlib import Path
from typing import Callable, Sequence

from rfpid_common.config_files import ConfigFileError, default_config_dir
from rfpid_control import controller_plugins
from rfpid_experiments.batch_engine import fly_batch
from rfpid_experiments.flights import Flight, FlightSpec, GridInterrupted

CONNECT_TIMEOUT_S = 10.0
KEY_PREFIX = "rfpid-fly_batch"  # task keys: <prefix>-<run token>-<batch number>
#: The packages a flight's numbers come from (the code fingerprint hashes their sources).
FLIGHT_PACKAGES = ("rfpid_common", "rfpid_sim", "rfpid_control", "rfpid_trajectory", "rfpid_recording",
                   "rfpid_experiments")


def split_batches(specs: Sequence[FlightSpec], batch_size: int) -> list[list[int]]:
    """Indices into ``specs``, one list per batch: the indices sorted (stably) by (controller,
    scenario, case), then cut into ``ceil(len(specs) / batch_size)`` consecutive chunks of
    at most ``batch_size`` indices whose sizes differ by at most one. Deterministic; every index
    appears exactly once; no empty batch (none at all for no specs)."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ConfigFileError(f"dask batch size: must be an integer of at least 1 (got {batch_size!r})")
    order = sorted(range(len(specs)), key=lambda i: (specs[i].controller, specs[i].scenario, specs[i].case))
    count = math.ceil(len(order) / batch_size)
    small, extra = divmod(len(order), count) if count else (0, 0)
    batches, start = [], 0
    for b in range(count):
        size = small + (b < extra)
        batches.append(order[start:start + size])
        start += size
    return batches


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """Open one Dask comm to ``address`` (connect and handshake) and close it, all within
    ``timeout_s`` of wall time; ConfigFileError naming the address otherwise.

    ``distributed.Client(timeout=...)`` bounds the TCP connect only: a peer that accepts and then
    stays silent (a firewall, an HTTP server, a wrong port) would hold it in the handshake for
    good, and a peer that answers garbage makes it fail with an arbitrary exception and a traceback
    at garbage collection. The probe runs in a thread with its own event loop (so it works whether
    or not the caller runs one) and is abandoned, as a daemon, when it overruns."""
    from distributed.comm import connect
    from distributed.security import Security

    connection_args = Security().get_connection_args("client")  # TLS etc. from the Dask config, as Client does
    outcome: dict[str, BaseException | bool] = {}

    async def handshake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout_s, **connection_args), timeout_s + 0.5)
        await comm.close()

    def run() -> None:
        try:
            asyncio.run(handshake())
            outcome["ok"] = True
        except BaseException as err:  # noqa: BLE001 - reported below, in one line
            outcome["error"] = err

    probe = threading.Thread(target=run, name="rfpid-dask-probe", daemon=True)
    probe.start()
    probe.join(timeout_s + 1.5)
    if outcome.get("ok"):
        return
    from distributed.comm import CommClosedError

    err = outcome.get("error")
    if err is None or isinstance(err, asyncio.TimeoutError) or str(err).startswith("Timed out"):
        reason = f"no answer within {timeout_s:g} s (is `dask scheduler` running there, its port reachable from here?)"
    elif isinstance(err, CommClosedError) or not isinstance(err, (OSError, ValueError, TypeError)):
        reason = (f"what answers there does not speak Dask's protocol ({type(err).__name__}; "
                  f"the scheduler listens on 8786 unless told otherwise)")
    else:  # a bad address, an unknown scheme, a TLS setting
        reason = _first_line(err)
    raise ConfigFileError(f"dask: cannot connect to a Dask scheduler at {address}: {reason}")


def _connect(address: str, timeout_s: float):
    from distributed import Client

    if not isinstance(address, str) or not address.strip():
        raise ConfigFileError(f"dask: the scheduler address must be like tcp://HOST:8786 (got {address!r})")
    address = address.strip()
    _probe_scheduler(address, timeout_s)
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except Exception as err:  # the probe passed, so this is rare (the scheduler went away meanwhile)
        raise ConfigFileError(f"dask: cannot connect to a Dask scheduler at {address}: {_first_line(err)}") from None


def _folder_digest(folder: Path, pattern: str = "*") -> str:
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob(pattern) if p.is_file() and "__pycache__" not in p.parts):
        digest.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _code_digest() -> str:
    import numpy

    parts = []
    for package in FLIGHT_PACKAGES:
        found = importlib.util.find_spec(package)
        folders = list(found.submodule_search_locations or []) if found else []
        parts.append(f"{package}={_folder_digest(Path(folders[0]), '*.py') if folders else 'missing'}")
    return hashlib.sha256(";".join(parts).encode()).hexdigest()[:16] + f" numpy {numpy.__version__}"


_CODE_AT_IMPORT = _code_digest()  # ~15 ms


def code_fingerprint() -> str:
    """What a flight's numbers depend on besides its spec and configuration: a digest of the
    sources of :data:`FLIGHT_PACKAGES`, as they were when this module was imported (with the batch
    engine and the flight code it imports), and numpy's version. So a long-lived worker started
    before an edit of the source tree reports the code it runs, not the edited files."""
    return _CODE_AT_IMPORT


def flight_fingerprint(config_dirs: Sequence[str | None]) -> dict:
    """What this process would fly the specs with: :func:`code_fingerprint` and a digest of each
    configuration folder (``None``: the default one, ``default_config_dir()``; a digest of None
    when the folder is not there). Run on every worker before a run, and compared with the client's."""
    configs = {}
    for config_dir in config_dirs:
        folder = Path(config_dir) if config_dir else default_config_dir()
        configs[config_dir] = _folder_digest(folder) if folder.is_dir() else None
    return {"code": code_fingerprint(), "config": configs, "plugins": plugin_versions()}


def plugin_versions() -> dict[str, str]:
    """``name → distribution==version`` of every installed controller plug-in (rfpid_control.controller_plugins):
    a flight of a plug-in's law depends on its code as it depends on ours."""
    return {name: controller_plugins.plugin_version(name) for name in controller_plugins.installed()}


def check_fingerprints(ours: dict, theirs: dict, address: str) -> None:
    """ConfigFileError (one line, naming the first worker that differs) unless every worker's
    :func:`flight_fingerprint` (or the exception it raised) equals ``ours``."""
    for worker, fingerprint in sorted(theirs.items()):
        if isinstance(fingerprint, BaseException):
            raise ConfigFileError(f"dask: worker {worker} of {address} cannot run rfpid "
                                  f"({type(fingerprint).__name__}: {_first_line(fingerprint)}): "
                                  f"start the workers from the same installation as this client")
        if fingerprint.get("plugins") != ours["plugins"]:
            there = fingerprint.get("plugins") or {}
            name = next(n for n in sorted({*ours["plugins"], *there}) if ours["plugins"].get(n) != there.get(n))
            raise ConfigFileError(f"dask: worker {worker} of {address} has other controller plug-ins than this client "
                                  f"({name}: {there.get(name, 'absent')} there, {ours['plugins'].get(name, 'absent')} "
                                  f"here): install the same plug-ins where the workers run")
        if fingerprint["code"] != ours["code"]:
            raise ConfigFileError(f"dask: worker {worker} of {address} runs other code than this client "
                                  f"({fingerprint['code']} there, {ours['code']} here): its flights would differ; "
                                  f"(re)start the workers from the same installation as this client")
        for config_dir, digest in ours["config"].items():
            there = fingerprint["config"].get(config_dir)
            name = config_dir or "the default configuration folder"
            if there is None:
                raise ConfigFileError(f"dask: worker {worker} of {address} has no configuration folder {name}: "
                                      f"workers must see it at the same path (or fly the installed default)")
            if there != digest:
                raise ConfigFileError(f"dask: worker {worker} of {address} sees other files in {name} "
                                      f"than this client: its flights would differ")


def _check_workers(client, specs: Sequence[FlightSpec], address: str) -> int:
    """The workers present now fly with this client's code and configuration files; the
    scheduler, which unpickles the tasks, imports this module. Workers that join later are not
    checked. Returns the number of workers (0 when the client lacks a configuration folder itself:
    then the batches' flights say so)."""
    config_dirs = sorted({s.config_dir for s in specs}, key=lambda d: (d is not None, d or ""))
    ours = flight_fingerprint(config_dirs)
    if any(digest is None for digest in ours["config"].values()):  # the client's own problem: as fly_batch says it
        return 0
    try:
        client.run_on_scheduler(code_fingerprint)  # it only unpickles the specs: importing this module will do
    except Exception as err:  # noqa: BLE001 - the scheduler cannot import this module
        raise ConfigFileError(f"dask: the scheduler at {address} cannot unpickle this client's flights "
                              f"({type(err).__name__}: {_first_line(err)}): start it from the same installation "
                              f"as this client") from None
    theirs = client.run(flight_fingerprint, config_dirs, on_error="return")
    check_fingerprints(ours, theirs, address)
    return len(theirs)


def _batch_result(future, address: str) -> list[Flight]:
    """``future.result()``, with the errors a user can fix (not a bug) as one-line ConfigFileErrors."""
    from concurrent.futures import CancelledError

    try:
        return future.result()
    except ConfigFileError as err:
        raise ConfigFileError(f"dask: on a worker of {address}: {err}") from None
    except ImportError as err:
        raise ConfigFileError(f"dask: a worker of {address} cannot import the flight code ({_first_line(err)}): "
                              f"start the workers from the same installation as this client") from None
    except CancelledError:
        raise ConfigFileError(f"dask: the Dask scheduler at {address} dropped a batch "
                              f"(connection lost, or the scheduler restarted)") from None
    except RuntimeError as err:
        if "deserializ" not in str(err):
            raise
        raise ConfigFileError(f"dask: the scheduler at {address} cannot unpickle this client's flights "
                              f"({_first_line(err)}): start it from the same installation") from None


def fly_on_cluster(specs: Sequence[FlightSpec], address: str, batch_size: int = 256,
                   on_progress: Callable[[float], None] | None = None, retries: int = 3, *,
                   connect_timeout_s: float = CONNECT_TIMEOUT_S,
                   on_done: Callable[[Flight], None] | None = None) -> list[Flight]:
    """Fly ``specs`` on the Dask cluster whose scheduler is at ``address`` (``tcp://HOST:8786``),
    in batches (:func:`split_batches`) of at most ``batch_size`` specs, and at most
    ``ceil(len(specs) / W)`` with W workers connected at the start (so that each gets work;
    the flights do not depend on the batching), each batch a task ``fly_batch(batch_specs)``
    retried up to ``retries`` times when it raises. Returns the flights (summaries, no time
    series) in spec order, equal to ``fly_batch(specs)`` run here. ``on_progress(vehicle_seconds)``
    is called once per finished batch with the sum of its flights' ``summary["sim_duration_s"]``,
    ``on_done(flight)`` for each flight of it. See the module docstring for errors and Ctrl-C."""
    specs = list(specs)
    split_batches(specs[:1], batch_size)  # refuses a bad batch_size before connecting
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ConfigFileError(f"dask retries: must be an integer of at least 0 (got {retries!r})")
    flights: list[Flight | None] = [None] * len(specs)
    if not specs:
        return []
    from distributed import as_completed

    client = None
    futures: dict = {}
    batches: list[list[int]] = []
    try:
        client = _connect(address, connect_timeout_s)
        workers = _check_workers(client, specs, address)
        batches = split_batches(specs, max(1, min(batch_size, math.ceil(len(specs) / max(workers, 1)))))
        token = uuid.uuid4().hex[:12]  # keys unique to this run: other clients may share the scheduler
        for b, indices in enumerate(batches):
            future = client.submit(fly_batch, [specs[i] for i in indices], retries=retries, pure=False,
                                   key=f"{KEY_PREFIX}-{token}-{b:05d}")
            futures[future] = b
        for future in as_completed(list(futures), loop=client.loop):
            _place(flights, batches[futures[future]], _batch_result(future, address), specs)
            future.release()  # the cluster may forget it
            if on_done is not None:
                for i in batches[futures[future]]:
                    on_done(flights[i])
            if on_progress is not None:
                on_progress(sum(float(flights[i].summary.get("sim_duration_s") or 0.0)
                                for i in batches[futures[future]]))
        return flights  # type: ignore[return-value]
    except KeyboardInterrupt:
        if client is not None:
            _keep_finished(flights, futures, batches, specs)
            client.cancel(list(futures), force=True)
        raise GridInterrupted(flights) from None
    except BaseException:
        if client is not None and futures:
            client.cancel(list(futures), force=True)
        raise
    finally:
        if client is not None:
            client.close()


def _place(flights: list[Flight | None], indices: list[int], batch: list[Flight], specs: list[FlightSpec]) -> None:
    """Put a batch's flights at their spec's index, with the caller's spec objects; a batch that
    does not answer its specs one for one is a worker running other code."""
    if len(batch) != len(indices) or any(f.spec != specs[i] for f, i in zip(batch, indices)):
        raise RuntimeError(f"dask: a batch of {len(indices)} specs came back as {len(batch)} flights of other specs "
                           f"(do the workers run the same rfpid code as this client?)")
    for flight, i in zip(batch, indices):
        flights[i] = dataclasses.replace(flight, spec=specs[i])


def _keep_finished(flights, futures, batches, specs) -> None:
    """After Ctrl-C: the batches that had finished but were not yet gathered, if they come at once."""
    for future, b in futures.items():
        if flights[batches[b][0]] is None and future.status == "finished":
            try:
                _place(flights, batches[b], future.result(timeout=1.0), specs)
            except BaseException:  # noqa: BLE001 - best effort; the interrupt wins
                pass
