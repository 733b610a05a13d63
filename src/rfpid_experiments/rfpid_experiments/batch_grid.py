"""A grid of headless flights on the batch engine, on every core of this machine (no rclpy).

:func:`fly_grid_batched` deals the specs to one batch per worker process (round robin over the
specs sorted by controller, scenario and case, so every worker gets a share of every kind of
flight and the cores finish together), each flown by
:func:`rfpid_experiments.batch_engine.fly_batch`. The workers report their progress in
vehicle-seconds of sim time through a queue, so a progress bar moves during the batches, not
only at their ends. A flight is deterministic from its spec: the flights equal those of one
``fly_batch(specs)`` in this process, however they were dealt. Ctrl-C stops the workers and raises
:class:`~rfpid_experiments.flights.GridInterrupted` with the flights of the batches that had
finished. ``rfpid compare`` and ``rfpid tune`` fly through here (``--engine batch``, their
default), or through :mod:`rfpid_experiments.cluster` with ``--dask``.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Sequence

from rfpid_experiments.batch_engine import fly_batch
from rfpid_experiments.flights import Flight, FlightSpec, GridInterrupted, collect, init_flight_worker

#: At most this many flights per batch: the batch keeps every flight's time series until it ends
#: (~0.56 MB per 20 s flight), so a grid of thousands is flown as several batches per worker.
MAX_BATCH = 1024

_progress_queue = None


def _init_worker(parent_pid: int, progress_queue) -> None:
    global _progress_queue
    init_flight_worker(parent_pid)
    _progress_queue = progress_queue


def _fly_batch_reporting(specs: Sequence[FlightSpec]) -> list[Flight]:
    """fly_batch in a worker, its progress sent to the parent's queue."""
    q = _progress_queue
    return fly_batch(specs, on_progress=None if q is None else q.put)


def deal(specs: Sequence[FlightSpec], batches: int) -> list[list[int]]:
    """Indices of ``specs`` dealt round robin to ``batches`` batches after a stable sort by
    (controller, scenario, case): each batch holds a share of every kind of flight."""
    order = sorted(range(len(specs)), key=lambda i: (specs[i].controller, specs[i].scenario, specs[i].case))
    return [b for b in (order[j::batches] for j in range(batches)) if b]


def fly_grid_batched(specs: Sequence[FlightSpec], workers: int | None = None,
                     on_progress: Callable[[float], None] | None = None,
                     on_done: Callable[[Flight], None] | None = None) -> list[Flight]:
    """Fly every spec on the batch engine on ``workers`` processes (default: one per core); Flights
    (summaries) in spec order. ``on_progress(vehicle_seconds)`` as the batches advance,
    ``on_done(flight)`` for each flight when its batch ends."""
    specs = list(specs)
    workers = max(1, min(workers or os.cpu_count() or 1, len(specs)))
    n_batches = max(workers, -(-len(specs) // MAX_BATCH))
    batches = deal(specs, n_batches)
    results: list[Flight | None] = [None] * len(specs)

    def keep(indices, flights):
        for i, flight in zip(indices, flights):
            results[i] = flight
            if on_done:
                on_done(flight)

    if workers == 1:
        try:
            for indices in batches:
                keep(indices, fly_batch([specs[i] for i in indices], on_progress))
        except KeyboardInterrupt:
            raise GridInterrupted(results) from None
        return results  # type: ignore[return-value]
    progress = multiprocessing.get_context().Queue() if on_progress else None
    stop = threading.Event()

    def drain():
        while not stop.is_set() or not progress.empty():
            try:
                on_progress(progress.get(timeout=0.1))
            except queue.Empty:
                pass

    reader = threading.Thread(target=drain, daemon=True) if progress is not None else None
    if reader is not None:
        reader.start()
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(), progress))
    try:
        collect(pool, lambda: {pool.submit(_fly_batch_reporting, [specs[i] for i in b]): b for b in batches}, keep,
                results)
    finally:
        stop.set()
        if reader is not None:
            reader.join(5.0)
    return results  # type: ignore[return-value]
