"""One topic's messages of a flight, one per tick, decoded at arrival and spilled to disk behind it.

:class:`~rfpid_bringup.flight_monitor.FlightMonitor` keeps every tick's message of each topic it
scores until the flight ends, to rebuild the samples then. Kept as raw CDR, that is about 1.8 KB
per vehicle and tick (1.6 GB for an hour at 250 Hz). A :class:`TickStore` keeps each message as a
row of float64 (what the monitor's checks and the samples read of it) in blocks of
``block`` rows, plus a 64-bit digest of the raw bytes to tell a repeat from a different message.
Once the flight is ``horizon`` rows past a block, the block is written to an unnamed temporary
file and leaves memory: what stays per row is one state byte (:data:`ABSENT`, :data:`READ`,
:data:`UNREADABLE`). A message for a row of a block on disk is *stale*: the flight left that row
behind, so no node of the graph can still use it.

Pure Python and numpy (no rclpy): rows are indices the caller chooses (the monitor uses the tick,
or the position tick for the setpoints).
"""

from __future__ import annotations

import tempfile
from typing import Callable, Iterator

import numpy as np

ABSENT, READ, UNREADABLE = 0, 1, 2   # a row's state: no message yet; a message read into the row; one that could not be
BLOCK_ROWS = 4096

#: put()'s answers
NEW, SAME, OTHER, STALE = "new", "same", "other", "stale"


class TickStore:
    """Rows of ``columns`` float64 by index; ``read(raw)`` gives a message's row (a sequence of
    ``columns`` floats) or None when the message cannot be read as one (empty, malformed)."""

    def __init__(self, columns: int, read: Callable[[bytes], object], horizon: int, block: int = BLOCK_ROWS):
        if columns < 1 or horizon < 0 or block < 1:
            raise ValueError(f"TickStore: columns {columns}, horizon {horizon}, block {block}")
        self.columns, self.read, self.horizon, self.block = columns, read, horizon, block
        self.state = bytearray()              # per row; grows with the flight (one byte a row)
        self.count = 0                        # rows that hold a message (READ or UNREADABLE)
        self._values: dict[int, np.ndarray] = {}     # block → (block, columns), the blocks in memory
        self._digests: dict[int, np.ndarray] = {}    # block → (block,) int64
        self._on_disk: dict[int, int] = {}           # block → offset in the spill file
        self._file = None
        self.spilled_below = 0                # rows below it are in blocks on disk

    def read_row(self, raw: bytes) -> np.ndarray | None:
        """``raw`` decoded as a row, or None when it cannot be (``read`` returned None or raised)."""
        try:
            row = self.read(raw)
        except Exception:  # noqa: BLE001 - a message of the right type that our decoder cannot read is unreadable
            return None
        return None if row is None else np.asarray(row, dtype=np.float64)

    def put(self, i: int, raw: bytes) -> str:
        """Keep ``raw`` as row ``i``'s message: NEW (kept), SAME (a repeat of the kept one), OTHER (a
        different message for a row that has one: the caller decides) or STALE (the row is on disk)."""
        if i < self.spilled_below:
            return STALE
        b, r = divmod(i, self.block)
        if i >= len(self.state):
            self.state.extend(bytes(i + 1 - len(self.state)))
        digest = hash(raw)
        if self.state[i] != ABSENT:
            return SAME if self._digests[b][r] == digest else OTHER
        values = self._values.get(b)
        if values is None:
            values = self._values[b] = np.zeros((self.block, self.columns))
            self._digests[b] = np.zeros(self.block, dtype=np.int64)
        self._digests[b][r] = digest
        row = self.read_row(raw)
        if row is None or row.shape != (self.columns,):
            self.state[i] = UNREADABLE
        else:
            values[r] = row
            self.state[i] = READ
        self.count += 1
        return NEW

    def row(self, i: int) -> np.ndarray | None:
        """Row ``i`` (a view) when it holds a read message and is in memory, else None."""
        if i >= len(self.state) or self.state[i] != READ or i < self.spilled_below:
            return None
        b, r = divmod(i, self.block)
        return self._values[b][r]

    def replace(self, i: int, row: np.ndarray | None) -> None:
        """Make ``row`` (None: unreadable) row ``i``'s message, in place of the one kept (in memory)."""
        b, r = divmod(i, self.block)
        if row is None:
            self.state[i] = UNREADABLE
        else:
            self._values[b][r] = row
            self.state[i] = READ

    def has(self, i: int) -> bool:
        return i < len(self.state) and self.state[i] != ABSENT

    def absent(self, upto: int) -> tuple[int, int]:
        """(how many, the first) of rows 0..upto that hold no message (first is -1 when none)."""
        n = upto + 1
        state = np.frombuffer(bytes(self.state[:n]), dtype=np.uint8)
        gaps = np.flatnonzero(state == ABSENT)
        missing = int(len(gaps)) + max(0, n - len(state))
        first = int(gaps[0]) if len(gaps) else (len(state) if missing else -1)
        return missing, first

    def blocks_behind(self, front: int) -> Iterator[tuple[int, int]]:
        """(first row, end row) of each block in memory that ends ``horizon`` rows or more before ``front``,
        in order: the blocks :meth:`spill` will write."""
        for b in sorted(self._values):
            end = (b + 1) * self.block
            if end + self.horizon > front:
                break
            yield b * self.block, end

    def spill(self, front: int) -> None:
        """Write the blocks ``horizon`` rows or more behind ``front`` to the spill file and drop them
        from memory (settle their rows first: a row on disk is not changed again)."""
        for start, end in list(self.blocks_behind(front)):
            b = start // self.block
            if self._file is None:
                self._file = tempfile.TemporaryFile(prefix="rfpid-ticks-")
            self._file.seek(0, 2)
            self._on_disk[b] = self._file.tell()
            self._file.write(self._values.pop(b).tobytes())
            del self._digests[b]
            self.spilled_below = end

    def rows(self, upto: int) -> tuple[np.ndarray, np.ndarray]:
        """(indices, values (n, columns)) of the rows 0..upto that hold a read message, in order,
        read back from the spill file where they were written."""
        n = min(upto + 1, len(self.state))
        state = np.frombuffer(bytes(self.state[:n]), dtype=np.uint8)
        indices = np.flatnonzero(state == READ)
        if not len(indices):
            return indices, np.zeros((0, self.columns))
        blocks = []
        for b in range(int(indices[-1]) // self.block + 1):
            if b in self._values:
                blocks.append(self._values[b])
            elif b in self._on_disk:
                self._file.seek(self._on_disk[b])
                data = self._file.read(self.block * self.columns * 8)
                blocks.append(np.frombuffer(data, dtype=np.float64).reshape(self.block, self.columns))
            else:   # a block no message reached (every row absent)
                blocks.append(np.zeros((self.block, self.columns)))
        return indices, np.concatenate(blocks)[indices]

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


__all__ = ["ABSENT", "BLOCK_ROWS", "NEW", "OTHER", "READ", "SAME", "STALE", "UNREADABLE", "TickStore"]
