"""The Python API for experiments: fly one flight or a grid, with in-memory overrides.

    import rfpid_experiments as rx

    flight = rx.fly(case="urban", controller="rfpid", seed=3, overrides={"position_loop.rbf.eta_p": 10.0})
    flight.metrics["rmse_m"], flight.samples.position_m          # metrics dict, numpy time series

    flights = rx.fly_grid([rx.FlightSpec("figure8", c, seed=s) for c in ("pid", "rfpid") for s in range(5)])

``controller`` is a variant of ``config/variants.yaml`` (pid, fpid, rfpid, rfpid_ff, …), flown with
its tuned parameters (``config/tuned/``) when it has them; ``overrides`` ({"<node>.<parameter>":
value}) go on top of everything, checked like the files (a typo or an out-of-range value is a
ConfigFileError naming it). ``seed`` drives the disturbance, ``init_seed`` (default: ``seed``)
the controller's initialisation; ``scenario`` (default ``nominal``) names the disturbances of
``config/scenarios/`` the plant flies. No config folder is copied or written. ``rfpid run`` and
``rfpid compare`` fly through these functions.
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from rfpid_common.config_files import default_config_dir
from rfpid_common.parent_death import die_with_parent
from rfpid_experiments.flight_metrics import FlightSamples
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop


@dataclass(frozen=True)
class FlightSpec:
    """What identifies one headless flight."""

    case: str
    controller: str = "pid"
    seed: int = 0
    init_seed: int | None = None
    duration_s: float | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    config_dir: str | None = None      # None: the installed configuration
    use_tuned: bool = True             # False: the variant without its tuned file (rfpid tune's trials)
    scenario: str = "nominal"          # config/scenarios/<scenario>.yaml: the plant's disturbances


@dataclass(frozen=True)
class Flight:
    """One flown flight: its status, metrics (None values when it failed) and time series."""

    spec: FlightSpec
    status: str                       # "ok", or why the flight failed
    summary: dict                     # the `rfpid run --json` object
    samples: FlightSamples | None     # per tick: t_s, position_m, reference_m, euler_rad, ... (numpy)
    replaced: tuple[str, ...] = ()    # values set in the files that the variant replaces (RunSetup.replaced)

    @property
    def metrics(self) -> dict:
        return self.summary


def fly_spec(spec: FlightSpec, keep_samples: bool = True, on_tick: Callable[[int, int], None] | None = None) -> Flight:
    """Fly ``spec`` in this process."""
    config_dir = Path(spec.config_dir) if spec.config_dir else default_config_dir()
    setup = load_run_setup(config_dir, spec.case, spec.controller, spec.seed, spec.duration_s,
                           init_seed=spec.init_seed, overrides=dict(spec.overrides) or None,
                           use_tuned=spec.use_tuned, scenario=spec.scenario)
    result = ClosedLoop(setup).run(on_tick)
    return Flight(spec, result.status, result.summary(), result.samples if keep_samples else None, setup.replaced)


def fly(case: str, controller: str = "pid", seed: int = 0, *, init_seed: int | None = None,
        duration_s: float | None = None, overrides: Mapping[str, Any] | None = None,
        config_dir: str | Path | None = None, scenario: str = "nominal") -> Flight:
    """Fly one headless flight; see the module docstring."""
    return fly_spec(FlightSpec(case, controller, seed, init_seed, duration_s, dict(overrides or {}),
                               str(config_dir) if config_dir else None, scenario=scenario))


def fly_summary(spec: FlightSpec) -> Flight:
    """``fly_spec`` without the time series (what worker processes send back)."""
    return fly_spec(spec, keep_samples=False)


class GridInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`fly_grid`: ``flights`` holds, in spec order, every flight that had
    finished (``None`` for the others). A KeyboardInterrupt, so code that stops on Ctrl-C still does."""

    def __init__(self, flights: list[Flight | None]):
        self.flights = flights
        self.finished = sum(f is not None for f in flights)
        super().__init__(f"interrupted: {self.finished} of {len(flights)} flights finished")


def init_flight_worker(parent_pid: int) -> None:
    """Initialiser of a flight worker process. It leaves Ctrl-C, SIGTERM and SIGHUP (which a
    terminal, a job scheduler or a closed session send to the whole process group) to the parent,
    which stops it; otherwise each would abandon only its current flight and go on, or die under
    the parent's pool. It dies with its parent (:func:`rfpid_common.parent_death.die_with_parent`,
    SIGKILL: it only computes), so a command killed by a job scheduler leaves no worker running."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    die_with_parent(parent_pid)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the pool now: queued flights cancelled, running ones killed (SIGKILL: they only compute,
    and ignore the other signals, :func:`init_flight_worker`)."""
    import threading

    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public API before 3.14
    # The pool's feeder thread may still write to a killed worker's pipe: EPIPE, not a SIGPIPE
    # death (`rfpid` restores SIGPIPE's default action so that `rfpid ... | head` ends quietly).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGPIPE, signal.SIG_IGN) if main and hasattr(signal, "SIGPIPE") else None
    try:
        for process in processes:
            if process.is_alive():
                process.kill()
        pool.shutdown(wait=True, cancel_futures=True)
    finally:
        if previous is not None:
            signal.signal(signal.SIGPIPE, previous)


def collect(pool: ProcessPoolExecutor, submit: Callable[[], dict], hand_out: Callable[[Any, Any], None],
            results: list) -> None:
    """Hand out the result of each future of ``submit()`` ({future: key}) as it completes, then shut
    ``pool`` down. Ctrl-C: hand out the futures already done, stop the workers at once and raise
    :class:`GridInterrupted` with ``results`` (which ``hand_out`` fills)."""
    futures: dict = {}
    handed: set = set()
    try:
        futures = submit()
        for fut in as_completed(futures):
            hand_out(futures[fut], fut.result())
            handed.add(fut)
    except KeyboardInterrupt:
        for fut, key in futures.items():  # finished, but not yet handed out by as_completed
            if fut not in handed and fut.done() and not fut.cancelled() and fut.exception() is None:
                hand_out(key, fut.result())
        _stop_workers(pool)
        raise GridInterrupted(results) from None
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)


def fly_grid(specs: Iterable[FlightSpec], workers: int | None = None, keep_samples: bool = False,
             on_done: Callable[[Flight], None] | None = None) -> list[Flight]:
    """Fly every spec on ``workers`` processes (default: one per core); results in spec order.
    Time series are dropped unless ``keep_samples`` (they are ~1 MB per 20 s flight).

    Ctrl-C (KeyboardInterrupt) stops the grid at once, workers included, and raises
    :class:`GridInterrupted` carrying the flights finished so far."""
    specs = list(specs)
    workers = min(workers or os.cpu_count() or 1, max(len(specs), 1))
    job = fly_spec if keep_samples else fly_summary
    results: list[Flight | None] = [None] * len(specs)
    if workers == 1:
        try:
            for i, spec in enumerate(specs):
                results[i] = job(spec)
                if on_done:
                    on_done(results[i])
        except KeyboardInterrupt:
            raise GridInterrupted(results) from None
        return results  # type: ignore[return-value]
    pool = ProcessPoolExecutor(max_workers=workers, initializer=init_flight_worker, initargs=(os.getpid(),))

    def hand_out(i: int, flight: Flight) -> None:
        results[i] = flight
        if on_done:
            on_done(flight)

    collect(pool, lambda: {pool.submit(job, spec): i for i, spec in enumerate(specs)}, hand_out, results)
    return results  # type: ignore[return-value]
