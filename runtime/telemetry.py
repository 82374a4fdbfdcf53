"""Run telemetry: an MCAP recording (open it in Foxglove) and the summary printed at exit.

MCAP with JSON messages and JSON schemas: self-describing, one file, readable by Foxglove, the ``mcap`` CLI and a few
lines of Python (``mcap.reader``). Channels:

* ``/unilegs/tick``: per control tick — mode, state (q, dq, tau_est, quat, gyro), the velocity command, the action,
  the joint targets and gains sent, compute and wake-up lateness;
* ``/unilegs/event``: state transitions, faults, safety limits acting, notes.

Writing happens on a background thread fed by a queue, so recording never stalls the control loop.
"""

from __future__ import annotations

import json
import queue
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TICK_SCHEMA = {
    "type": "object", "title": "unilegs.Tick",
    "properties": {k: {"type": "array", "items": {"type": "number"}} for k in
                   ("q", "dq", "tau_est", "quat", "gyro", "cmd_vel", "action", "q_target", "kp", "kd")}
    | {"t": {"type": "number"}, "mode": {"type": "string"}, "compute_ms": {"type": "number"},
       "late_ms": {"type": "number"}},
}
EVENT_SCHEMA = {"type": "object", "title": "unilegs.Event",
                "properties": {"t": {"type": "number"}, "kind": {"type": "string"}, "detail": {"type": "string"}}}


class McapRecorder:
    """Append-only MCAP writer running on its own thread."""

    def __init__(self, path: str | Path, metadata: dict[str, str] | None = None) -> None:
        from mcap.writer import Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file)
        self._writer.start(profile="", library="unilegs")
        ids = {}
        for topic, schema in (("/unilegs/tick", TICK_SCHEMA), ("/unilegs/event", EVENT_SCHEMA)):
            sid = self._writer.register_schema(name=schema["title"], encoding="jsonschema",
                                               data=json.dumps(schema).encode())
            ids[topic] = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._ids = ids
        if metadata:
            self._writer.add_metadata("unilegs.run", {k: str(v) for k, v in metadata.items()})
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, daemon=True, name="unilegs-mcap")
        self._thread.start()

    def tick(self, t: float, record: dict) -> None:
        self._queue.put(("/unilegs/tick", t, record))

    def event(self, t: float, kind: str, detail: str) -> None:
        self._queue.put(("/unilegs/event", t, {"t": t, "kind": kind, "detail": detail}))

    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            topic, t, record = item
            data = json.dumps(record, default=_jsonable).encode()
            ns = int(max(t, 0.0) * 1e9)
            self._writer.add_message(self._ids[topic], log_time=ns, data=data, publish_time=ns)

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=10.0)
        self._writer.finish()
        self._file.close()


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return [float(v) for v in x.ravel()]
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x))


@dataclass
class RunStats:
    """Timing and event counts of one run, summarised at exit."""

    period: float
    compute: list[float] = field(default_factory=list)
    late: list[float] = field(default_factory=list)
    missed: int = 0
    transitions: list[tuple[float, str, str]] = field(default_factory=list)
    faults: list[tuple[float, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    start: float = 0.0
    end: float = 0.0

    def percentiles(self, values: list[float]) -> tuple[float, float, float]:
        if not values:
            return (float("nan"),) * 3
        a = np.asarray(values) * 1e3
        return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())

    def summary(self, safety_counts: dict | None = None) -> str:
        c50, c99, cmax = self.percentiles(self.compute)
        j50, j99, jmax = self.percentiles(self.late)
        lines = [
            "unilegs-run summary",
            f"  duration        {self.end - self.start:.2f} s, {len(self.compute)} ticks at {1 / self.period:.0f} Hz",
            f"  loop compute    p50 {c50:.3f} ms   p99 {c99:.3f} ms   max {cmax:.3f} ms",
            f"  period jitter   p50 {j50:.3f} ms   p99 {j99:.3f} ms   max {jmax:.3f} ms",
            f"  missed deadlines {self.missed}",
            "  transitions     " + (", ".join(f"{a}->{b} @{t:.2f}s" for t, a, b in self.transitions) or "none"),
            "  faults          " + ("; ".join(f"{d} @{t:.2f}s" for t, d in self.faults) or "none"),
        ]
        if safety_counts:
            lines.append("  safety limits   " + ", ".join(f"{k} x{v}" for k, v in sorted(safety_counts.items())))
        lines += [f"  note            {n}" for n in self.notes]
        return "\n".join(lines)
