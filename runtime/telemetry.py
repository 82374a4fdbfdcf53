"""Run telemetry: an MCAP recording (open it in Foxglove) and the summary printed at exit.

MCAP with JSON messages and JSON schemas: self-describing, one file, readable by Foxglove, the ``mcap`` CLI and a few
lines of Python (``mcap.reader``). Channels:

* ``/unilegs/tick``: per control tick — mode, state (q, dq, tau_est, quat, gyro), the velocity command, the action,
  the joint targets and gains sent, compute and wake-up lateness;
* ``/unilegs/event``: state transitions, faults, safety limits acting, notes;
* ``/unilegs/hal``: the backend's own counters (frames, rejected frames by reason, repeated ticks, published
  commands, foreign commands, faults), once a second.

Writing happens on a background thread fed by a queue, so recording never stalls the control loop. That thread
closes the chunk in progress and flushes the file every ``flush_s`` (0.5 s): a process killed outright (``kill -9``,
power) leaves a readable file that misses at most the last ``flush_s`` of the run (read it with
``mcap.stream_reader.StreamReader``; the summary section is only written by ``close()``). The file carries no
chunk or message indexes, so memory stays flat however long the run (see ``McapRecorder.__init__``).
"""

from __future__ import annotations

import json
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unilegs.checks import output_file

TICK_SCHEMA = {
    "type": "object",
    "title": "unilegs.Tick",
    "properties": {
        k: {"type": "array", "items": {"type": "number"}}
        for k in ("q", "dq", "tau_est", "quat", "gyro", "cmd_vel", "action", "q_target", "kp", "kd")
    }
    | {
        "t": {"type": "number"},
        "mode": {"type": "string"},
        "compute_ms": {"type": "number"},
        "late_ms": {"type": "number"},
    },
}
EVENT_SCHEMA = {
    "type": "object",
    "title": "unilegs.Event",
    "properties": {"t": {"type": "number"}, "kind": {"type": "string"}, "detail": {"type": "string"}},
}
HAL_SCHEMA = {
    "type": "object",
    "title": "unilegs.HalCounters",
    "properties": {
        "t": {"type": "number"},
        "hal": {"type": "string"},
        "counters": {"type": "object", "additionalProperties": {"type": "number"}},
        "last_fault": {"type": "string"},
    },
}
FLUSH_S = 0.5


class McapRecorder:
    """Append-only MCAP writer running on its own thread."""

    def __init__(self, path: str | Path, metadata: dict[str, str] | None = None, flush_s: float = FLUSH_S) -> None:
        from mcap.writer import IndexType, Writer

        self.path = output_file("--record", path)  # a directory, a file in the way, an unwritable folder: one line
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # "xb", not "wb": a recording never replaces a file (an earlier run, or the policy given by mistake)
        try:
            self._file = open(self.path, "xb")  # noqa: SIM115 - closed in close()
        except FileExistsError:
            raise OSError(f"{self.path} exists; a recording never replaces a file: give a new path") from None
        # No summary indexes: the writer would keep one chunk index per chunk in memory until close (see
        # _forget_chunk_indexes); without them readers read the file linearly (mcap's Python reader falls back by
        # itself, Foxglove loads it whole) and ``mcap recover`` rebuilds an indexed copy.
        self._writer = Writer(self._file, index_types=IndexType.NONE)
        self._writer.start(profile="", library="unilegs")
        self.flush_s = flush_s
        ids = {}
        for topic, schema in (
            ("/unilegs/tick", TICK_SCHEMA),
            ("/unilegs/event", EVENT_SCHEMA),
            ("/unilegs/hal", HAL_SCHEMA),
        ):
            sid = self._writer.register_schema(
                name=str(schema["title"]), encoding="jsonschema", data=json.dumps(schema).encode()
            )
            ids[topic] = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._ids = ids
        if metadata:
            self._writer.add_metadata("unilegs.run", {k: str(v) for k, v in metadata.items()})
        self._writer.flush()  # header, schemas and channels on disk before the first tick
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, daemon=True, name="unilegs-mcap")
        self._thread.start()

    def tick(self, t: float, record: dict) -> None:
        self._queue.put(("/unilegs/tick", t, record))

    def event(self, t: float, kind: str, detail: str) -> None:
        self._queue.put(("/unilegs/event", t, {"t": t, "kind": kind, "detail": detail}))

    def hal_counters(self, t: float, hal: str, counters: dict) -> None:
        """The backend's counters (numbers only; a list such as ``faults`` is sent as its length)."""
        self._queue.put(("/unilegs/hal", t, {"t": t, "hal": hal, **hal_record(counters)}))

    def _drain(self) -> None:
        next_flush = time.monotonic() + self.flush_s
        while True:
            try:
                item = self._queue.get(timeout=max(next_flush - time.monotonic(), 0.0))
            except queue.Empty:
                item = ()
            if item is None:
                return
            if item:
                topic, t, record = item
                data = json.dumps(record, default=_jsonable).encode()
                ns = int(max(t, 0.0) * 1e9)
                self._writer.add_message(self._ids[topic], log_time=ns, data=data, publish_time=ns)
            if time.monotonic() >= next_flush:  # a chunk per flush_s: kill -9 loses at most that much
                self._writer.flush()
                self._forget_chunk_indexes()
                next_flush = time.monotonic() + self.flush_s

    def _forget_chunk_indexes(self) -> None:
        """mcap 1.6's Writer appends a ChunkIndex per chunk to a private list even with ``IndexType.NONE`` (which
        only keeps them out of the summary): ~1.5 MB/hour at two chunks a second. With no index written, the list
        is dead weight; empty it. ``tests/reliability`` checks the attribute still exists (mcap is pinned)."""
        indexes = getattr(self._writer, "_Writer__chunk_indices", None)
        if indexes is not None:
            indexes.clear()

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=10.0)
        self._writer.finish()
        self._file.close()


def hal_record(counters: dict) -> dict:
    """``{"counters": {name: number}, "last_fault": str}`` from a HAL's ``stats`` dict."""
    out: dict[str, float] = {}
    last = ""
    for k, v in counters.items():
        if isinstance(v, bool):
            out[k] = int(v)
        elif isinstance(v, int | float):
            out[k] = v
        elif isinstance(v, list | tuple):
            out[k] = len(v)
            if k == "faults" and v:
                last = str(v[-1])
    return {"counters": out, "last_fault": last}


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return [float(v) for v in x.ravel()]
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x))


class Samples:
    """A run's timing samples in bounded memory: the last ``capacity`` values (a preallocated ring), and the count and
    maximum of all of them. Why: a list per tick grows without bound on a long run. 65,536 samples are 22 minutes at
    50 Hz, so
    percentiles cover the whole of any shorter run and the most recent 22 minutes of a longer one (the summary says
    which). ``len`` is the count of every sample; indexing and slicing address the retained ones, oldest first."""

    def __init__(self, capacity: int = 65536) -> None:
        self._buf = np.full(capacity, np.nan)  # written now so its pages are resident: RSS does not creep later
        self.count, self.max = 0, float("nan")

    def append(self, value: float) -> None:
        self._buf[self.count % len(self._buf)] = value
        self.count += 1
        if not value <= self.max:  # also replaces the initial NaN
            self.max = value

    def values(self) -> np.ndarray:
        """The retained samples, oldest first (a copy)."""
        n, cap = self.count, len(self._buf)
        if n <= cap:
            return self._buf[:n].copy()
        i = n % cap
        return np.concatenate([self._buf[i:], self._buf[:i]])

    @property
    def retained(self) -> int:
        return min(self.count, len(self._buf))

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, index):
        return self.values()[index]


BOUNDED_EVENTS = 1000
"""Transitions, faults and notes kept for the summary; later ones are counted, not stored."""


class _Bounded(list):
    """A list that keeps its first ``BOUNDED_EVENTS`` items and counts the rest (a fault repeating every tick)."""

    def __init__(self) -> None:
        super().__init__()
        self.dropped = 0

    def append(self, item) -> None:
        if len(self) >= BOUNDED_EVENTS:
            self.dropped += 1
        else:
            super().append(item)


@dataclass
class RunStats:
    """Timing and event counts of one run, summarised at exit (memory stays bounded however long it runs)."""

    period: float
    compute: Samples = field(default_factory=Samples)
    late: Samples = field(default_factory=Samples)
    missed: int = 0
    skipped: int = 0
    """Deadlines given up after a miss: the loop resynchronises to the next one instead of bursting to catch up."""
    transitions: _Bounded = field(default_factory=_Bounded)
    faults: _Bounded = field(default_factory=_Bounded)
    notes: _Bounded = field(default_factory=_Bounded)
    hal_counters: dict = field(default_factory=dict)
    """The backend's last counters (``hal_record`` form), for the summary."""
    start: float = 0.0
    end: float = 0.0

    def percentiles(self, values: Samples | list[float]) -> tuple[float, float, float]:
        if not len(values):
            return (float("nan"),) * 3
        if isinstance(values, Samples):
            a = values.values() * 1e3
            return float(np.percentile(a, 50)), float(np.percentile(a, 99)), values.max * 1e3
        a = np.asarray(values) * 1e3
        return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())

    def summary(self, safety_counts: dict | None = None) -> str:
        c50, c99, cmax = self.percentiles(self.compute)
        j50, j99, jmax = self.percentiles(self.late)
        window = (
            "" if self.compute.retained == self.compute.count else f" (p50/p99: last {self.compute.retained} ticks)"
        )
        faults = "; ".join(f"{d} @{t:.2f}s" for t, d in self.faults) or "none"
        if self.faults.dropped:
            faults += f" (+{self.faults.dropped} more)"
        lines = [
            "unilegs-run summary",
            f"  duration        {self.end - self.start:.2f} s, {len(self.compute)} ticks at {1 / self.period:.0f} Hz"
            + window,
            f"  loop compute    p50 {c50:.3f} ms   p99 {c99:.3f} ms   max {cmax:.3f} ms",
            f"  period jitter   p50 {j50:.3f} ms   p99 {j99:.3f} ms   max {jmax:.3f} ms",
            f"  missed deadlines {self.missed}"
            + (f" ({self.skipped} ticks skipped to resynchronise)" if self.skipped else ""),
            "  transitions     " + (", ".join(f"{a}->{b} @{t:.2f}s" for t, a, b in self.transitions) or "none"),
            "  faults          " + faults,
        ]
        if safety_counts:
            lines.append("  safety limits   " + ", ".join(f"{k} x{v}" for k, v in sorted(safety_counts.items())))
        if self.hal_counters:
            c = self.hal_counters
            lines.append(
                "  hal counters    "
                + ", ".join(f"{k} {v}" for k, v in c["counters"].items())
                + (f"; last fault: {c['last_fault']}" if c.get("last_fault") else "")
            )
        lines += [f"  note            {n}" for n in self.notes]
        return "\n".join(lines)
