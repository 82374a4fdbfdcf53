"""Operator inputs: where the velocity command and the stand / walk / damp requests come from.

Every source implements ``poll(now) -> OperatorInput``. Sources: a fixed ``--cmd vx,vy,wz``; the keyboard of the
terminal; a zenoh key (``unilegs/cmd_vel``, JSON ``[vx, vy, wz]`` or ``{"vx":..,"vy":..,"wz":..}``); and the Go2
wireless remote (in ``unilegs.hal.go2``). A streamed command older than the timeout reads as zero, so a dead joystick
or network stops the robot instead of leaving it running at the last speed.
"""

from __future__ import annotations

import json
import queue
import sys
import threading
from dataclasses import dataclass, field

import numpy as np

STAND, WALK, DAMP, QUIT = "stand", "walk", "damp", "quit"


@dataclass
class OperatorInput:
    """What the operator wants this tick."""

    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    events: list[str] = field(default_factory=list)
    command_timed_out: bool = False


class FixedCommand:
    """A constant velocity command (``--cmd vx,vy,wz``)."""

    def __init__(self, velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.velocity = np.asarray(velocity, dtype=np.float64)

    def poll(self, now: float) -> OperatorInput:
        return OperatorInput(velocity=self.velocity.copy())

    def close(self) -> None:
        pass


def parse_cmd(text: str) -> tuple[float, float, float]:
    """``"0.5,0,0.2"`` -> (0.5, 0.0, 0.2) with a clear error."""
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(values)):
        raise ValueError(f"--cmd takes three numbers vx,vy,wz (m/s, m/s, rad/s), got {text!r}")
    vx, vy, wz = values
    return vx, vy, wz


class StreamedCommand:
    """A velocity command that arrives from elsewhere and expires after ``timeout_s``."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._velocity = np.zeros(3)
        self._stamp: float | None = None

    def set(self, velocity: np.ndarray, stamp: float) -> None:
        with self._lock:
            self._velocity, self._stamp = np.asarray(velocity, dtype=np.float64), stamp

    def poll(self, now: float) -> OperatorInput:
        with self._lock:
            velocity, stamp = self._velocity.copy(), self._stamp
        timed_out = stamp is None or now - stamp > self.timeout_s
        return OperatorInput(
            velocity=np.zeros(3) if timed_out else velocity,
            events=[],
            command_timed_out=timed_out and stamp is not None,
        )

    def close(self) -> None:
        pass


class ZenohCommand(StreamedCommand):
    """Velocity commands from a zenoh key; the clock is the caller's (``now`` passed to ``poll``)."""

    def __init__(self, clock_now, key: str = "unilegs/cmd_vel", timeout_s: float = 0.5, config=None) -> None:
        super().__init__(timeout_s)
        import zenoh

        self._now = clock_now
        self.key = key
        self.rejected = 0
        self._session = zenoh.open(config if config is not None else _loopback_config())
        self._sub = self._session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample) -> None:
        try:
            v = json.loads(sample.payload.to_bytes())
            if isinstance(v, dict):
                v = [v.get("vx", 0.0), v.get("vy", 0.0), v.get("wz", 0.0)]
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(arr)
        except (ValueError, TypeError):
            self.rejected += 1
            return
        self.set(arr, self._now())

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()


def _loopback_config():
    import zenoh

    return zenoh.Config.from_json5(
        '{mode: "peer", scouting: {multicast: {enabled: false}, gossip: {enabled: false}},'
        ' listen: {endpoints: ["tcp/127.0.0.1:0"]}}'
    )


KEY_HELP = "keys: w/s vx ±0.1, a/d vy ±0.1, q/e wz ±0.2, space zero, 1 stand, 2 walk, x damp (e-stop), Ctrl-C quit"


class KeyboardCommand:
    """Terminal keyboard teleoperation (cbreak mode on a TTY; nothing happens without one)."""

    STEP = {"w": (0, 0.1), "s": (0, -0.1), "a": (1, 0.1), "d": (1, -0.1), "q": (2, 0.2), "e": (2, -0.2)}
    EVENTS = {"1": STAND, "2": WALK, "x": DAMP, "\x1b": DAMP}

    def __init__(self, limits: dict[str, tuple[float, float]]) -> None:
        self.limits = [limits["vx"], limits["vy"], limits["wz"]]
        self.velocity = np.zeros(3)
        self._events: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._old = None
        self._stop = threading.Event()
        if sys.stdin.isatty():
            import termios
            import tty

            self._old = termios.tcgetattr(sys.stdin)
            tty.setcbreak(sys.stdin.fileno())
            threading.Thread(target=self._reader, daemon=True, name="unilegs-keyboard").start()
            print(KEY_HELP)

    def _reader(self) -> None:
        import select

        while not self._stop.is_set():
            ready, _, _ = select.select([sys.stdin], [], [], 0.1)
            if ready:
                self.handle_key(sys.stdin.read(1))

    def handle_key(self, key: str) -> None:
        key = key.lower()
        if key in self.STEP:
            i, dv = self.STEP[key]
            lo, hi = self.limits[i]
            self.velocity[i] = float(np.clip(self.velocity[i] + dv, lo, hi))
        elif key == " ":
            self.velocity[:] = 0.0
        elif key in self.EVENTS:
            self._events.put(self.EVENTS[key])

    def poll(self, now: float) -> OperatorInput:
        events = []
        while not self._events.empty():
            events.append(self._events.get())
        return OperatorInput(velocity=self.velocity.copy(), events=events)

    def close(self) -> None:
        self._stop.set()
        if self._old is not None:
            import termios

            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self._old)
            self._old = None


class CombinedInput:
    """Several sources at once: events from all; velocity from the first source that is not timed out / non-zero."""

    def __init__(self, sources: list) -> None:
        self.sources = sources

    def poll(self, now: float) -> OperatorInput:
        polls = [s.poll(now) for s in self.sources]
        out = OperatorInput()
        for p in polls:
            out.events.extend(p.events)
            out.command_timed_out |= p.command_timed_out
        for p in polls:
            if np.any(p.velocity != 0.0):
                out.velocity = p.velocity
                break
        return out

    def close(self) -> None:
        for s in self.sources:
            s.close()


class Go2RemoteInput:
    """The Go2 wireless remote (``LowState.wireless_remote``) as an operator input.

    L2+A: stand up; Start: walk; L2+B: damp, from any state (unitree_rl_lab's mapping). Sticks: vx = ly, vy = -lx,
    wz = -rx, scaled to the robot's command ranges. Button presses count on their rising edge only, so a held button
    fires once, and a button already held when the runtime starts does not fire until released and pressed again.
    """

    def __init__(self, hal, ranges: dict[str, tuple[float, float]]) -> None:
        self.hal = hal
        self.scale = np.array([max(abs(ranges[k][0]), abs(ranges[k][1])) for k in ("vx", "vy", "wz")])
        self.lo = np.array([ranges[k][0] for k in ("vx", "vy", "wz")])
        self.hi = np.array([ranges[k][1] for k in ("vx", "vy", "wz")])
        self._held: set[str] | None = None  # None until the first remote state is seen

    def poll(self, now: float) -> OperatorInput:
        remote = self.hal.remote
        if remote is None:
            return OperatorInput()
        chords = {
            "stand": remote.pressed("L2") and remote.pressed("A"),
            "walk": remote.pressed("start"),
            "damp": remote.pressed("L2") and remote.pressed("B"),
        }
        if self._held is None:  # held before we started (a stuck key, a leftover chord): not a press, ignored
            self._held = {name for name, down in chords.items() if down}
        events = [name for name, down in chords.items() if down and name not in self._held]
        self._held = {name for name, down in chords.items() if down}
        velocity = np.clip(np.asarray(remote.velocity_command()) * self.scale, self.lo, self.hi)
        return OperatorInput(
            velocity=velocity, events=[{"stand": STAND, "walk": WALK, "damp": DAMP}[e] for e in events]
        )

    def close(self) -> None:
        pass
