"""A software MIT-mode motor bus for tests: python-can ``interface="virtual"`` motors that obey PD commands.

Why: ``vcan`` needs root and a kernel module the test machines do not have; a virtual bus in the same process
exercises exactly the frames ``CanHal`` sends and parses exactly the frames a motor answers, with real timing.

Each motor behaves like the Katz firmware as far as the host can see:
* every frame addressed to it is answered with a reply (id, p, v, tau, temperature, error) to ``master_id``;
* ``FF..FC`` enters motor mode, ``FF..FD`` leaves it (rest: no torque), ``FF..FE`` sets the current position to zero;
* in motor mode, a command frame (decoded with the motor's own ranges, so quantisation is real) sets
  ``tau = kp (p_des - p) + kd (v_des - v) + t_ff``, clamped to the torque range;
* no command for ``watchdog_s`` (25 ms in the firmware) zeroes kp, kd and t_ff: the motor spins free.
Dynamics: a rotor of ``inertia`` with viscous ``damping``, integrated (semi-implicit Euler, <= 0.5 ms steps) over the
wall time between frames. ``silence(id)`` makes a motor stop answering, for fault tests.

``CanFaults`` (``emu.faults``, switchable while running; the same names as the Go2 emulator's ``EmulatorFaults``)
injects what goes wrong on a motor bus, on every motor or on the ids in ``motors``:

* ``drop`` (probability a reply is lost), ``delay_s`` (every reply sent this late), ``duplicate`` (probability a reply
  is sent twice), ``silence`` (no reply at all);
* ``corrupt``: CAN frames carry their own CRC, so a flipped bit never reaches the host; what does is a reply with the
  wrong content for the protocol: half the time a motor id that is on no motor of this bus, half the time 5 data
  bytes (a reply needs at least 6);
* ``freeze``: the motor controller hangs: it answers nothing, ignores every frame and its own watchdog stops too, so
  the last command keeps acting. (A motor that kept answering with a frozen position could not be told from one at
  rest: an MIT reply carries no sequence counter.)
* ``nan``: 16/12-bit fixed point has no NaN; a broken sensor is emulated as the all-ones sentinel (p, v and tau at
  the top of their ranges), which the runtime must catch as an impossible joint velocity.

Every command frame is also counted per motor, as received on the bus (frozen or not): ``kp_frames`` (kp > 0),
``damp_frames`` (kp == 0), ``first_damp_t`` (monotonic time of the first kp == 0 frame after a kp > 0 one) and
``kp_after_damp`` (kp > 0 frames after that: must stay 0).
"""

from __future__ import annotations

import heapq
import itertools
import random
import threading
import time
from dataclasses import dataclass, field

import can

from unilegs.hal.can.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SPECIAL_FRAMES,
    ZERO_POSITION,
    MitCommand,
    MitRanges,
    pack_reply,
    unpack_command,
)

_MAX_STEP = 0.0005


@dataclass
class CanFaults:
    """Motor-bus faults (see the module docstring); they apply to the ids in ``motors``, or to all when None."""

    drop: float = 0.0  # probability of dropping a reply
    delay_s: float = 0.0  # every reply is sent this late
    duplicate: float = 0.0  # probability of sending a reply twice
    corrupt: float = 0.0  # probability of a reply with a wrong motor id or a wrong length
    freeze: bool = False  # the motor controller hangs: no reply, frames ignored, last command kept
    nan: bool = False  # the all-ones sentinel instead of p, v, tau (no NaN in fixed point)
    silence: bool = False  # stop replying
    motors: frozenset[int] | None = None

    def applies(self, motor_id: int) -> bool:
        return self.motors is None or motor_id in self.motors


_NO_FAULTS = CanFaults()


@dataclass
class EmulatedMotor:
    motor_id: int
    ranges: MitRanges
    p: float = 0.0
    v: float = 0.0
    tau: float = 0.0
    motor_mode: bool = False
    cmd: MitCommand = field(default_factory=lambda: MitCommand(0.0, 0.0, 0.0, 0.0, 0.0))
    last_cmd_t: float = 0.0
    silent: bool = False
    error: int = 0
    frames: int = 0
    kp_frames: int = 0
    damp_frames: int = 0
    kp_after_damp: int = 0
    first_damp_t: float | None = None

    def torque(self) -> float:
        if not self.motor_mode:
            return 0.0
        c = self.cmd
        tau = c.kp * (c.p - self.p) + c.kd * (c.v - self.v) + c.t_ff
        return min(max(tau, self.ranges.t_min), self.ranges.t_max)


class MitMotorEmulator:
    """Motors on a python-can bus (virtual by default) answering MIT-mode frames."""

    def __init__(
        self,
        channel: str,
        motors: dict[int, MitRanges],
        *,
        interface: str = "virtual",
        master_id: int = 0,
        inertia: float = 0.01,
        damping: float = 0.05,
        watchdog_s: float = 0.025,
        initial_p: dict[int, float] | None = None,
        faults: CanFaults | None = None,
        seed: int = 0,
    ) -> None:
        self.master_id = master_id
        self.faults = faults or CanFaults()
        self._rng = random.Random(seed)
        self._pending: list[tuple[float, int, can.Message]] = []  # delayed replies: (due, order, message)
        self._order = itertools.count()
        self.inertia, self.damping, self.watchdog_s = inertia, damping, watchdog_s
        self.motors = {mid: EmulatedMotor(mid, r, p=(initial_p or {}).get(mid, 0.0)) for mid, r in motors.items()}
        self._bus = can.Bus(channel=channel, interface=interface)
        self._lock = threading.Lock()
        self._t = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mit-emulator", daemon=True)
        self._thread.start()

    def silence(self, motor_id: int, silent: bool = True) -> None:
        """Make a motor stop (or resume) answering, as if its cable came loose."""
        with self._lock:
            self.motors[motor_id].silent = silent

    @property
    def stats(self) -> dict:
        """Command-frame counters over all motors (``first_damp_t``: the earliest)."""
        with self._lock:
            ms = list(self.motors.values())
            firsts = [m.first_damp_t for m in ms if m.first_damp_t is not None]
            return {
                "frames": sum(m.frames for m in ms),
                "kp_frames": sum(m.kp_frames for m in ms),
                "damp_frames": sum(m.damp_frames for m in ms),
                "kp_after_damp": sum(m.kp_after_damp for m in ms),
                "first_damp_t": min(firsts) if firsts else None,
            }

    def snapshot(self, motor_id: int) -> EmulatedMotor:
        with self._lock:
            self._integrate(time.monotonic())
            m = self.motors[motor_id]
            return EmulatedMotor(**{k: getattr(m, k) for k in m.__dataclass_fields__})

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._bus.shutdown()

    def __enter__(self) -> MitMotorEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- internals ---------------------------------------------------------------------------------------------

    def _integrate(self, now: float) -> None:
        dt_total = now - self._t
        self._t = now
        n = max(1, int(dt_total / _MAX_STEP) + 1) if dt_total > 0 else 0
        for m in self.motors.values():
            hung = self.faults.freeze and self.faults.applies(m.motor_id)  # a hung controller runs no watchdog
            if m.motor_mode and not hung and now - m.last_cmd_t > self.watchdog_s:
                m.cmd = MitCommand(m.cmd.p, m.cmd.v, 0.0, 0.0, 0.0)  # firmware watchdog: free spin
            for _ in range(n):
                dt = dt_total / n
                m.tau = m.torque()
                m.v += dt * (m.tau - self.damping * m.v) / self.inertia
                m.p += dt * m.v

    def _count(self, m: EmulatedMotor, data: bytes, now: float) -> None:
        if data in SPECIAL_FRAMES:
            return
        if unpack_command(data, m.ranges).kp > 0:
            m.kp_frames += 1
            if m.first_damp_t is not None:
                m.kp_after_damp += 1
        else:
            m.damp_frames += 1
            if m.first_damp_t is None and m.kp_frames:
                m.first_damp_t = now

    def _handle(self, msg: can.Message, now: float) -> list[tuple[float, can.Message]]:
        """The replies to one frame, each with the time it is due on the bus."""
        m = self.motors.get(msg.arbitration_id)
        if m is None or msg.is_extended_id or len(msg.data) != 8:
            return []
        data = bytes(msg.data)
        m.frames += 1
        self._count(m, data, now)
        f = self.faults if self.faults.applies(m.motor_id) else _NO_FAULTS
        if f.freeze:
            return []
        if data == ENTER_MOTOR_MODE:
            m.motor_mode, m.last_cmd_t = True, now
            m.cmd = MitCommand(m.p, 0.0, 0.0, 0.0, 0.0)
        elif data == EXIT_MOTOR_MODE:
            m.motor_mode = False
        elif data == ZERO_POSITION:
            m.p = 0.0
        elif m.motor_mode:
            m.cmd, m.last_cmd_t = unpack_command(data, m.ranges), now
        if m.silent or f.silence:
            return []
        m.tau = m.torque()
        reply = pack_reply(m.motor_id, m.p, m.v, m.tau, m.ranges, temperature=30, error=m.error)
        rng = self._rng
        if f.nan:
            reply = bytes([m.motor_id, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]) + reply[6:]
        if f.drop and rng.random() < f.drop:
            return []
        if f.corrupt and rng.random() < f.corrupt:
            if rng.random() < 0.5:
                wrong = next(i for i in itertools.count(m.motor_id + 0x40) if i & 0xFF not in self.motors)
                reply = bytes([wrong & 0xFF]) + reply[1:]
            else:
                reply = reply[:5]
        due = now + f.delay_s
        out = [(due, can.Message(arbitration_id=self.master_id, data=reply, is_extended_id=False))]
        if f.duplicate and rng.random() < f.duplicate:
            out.append(out[0])
        return out

    def _run(self) -> None:
        pending = self._pending
        while not self._stop.is_set():
            wait = 0.005 if not pending else min(0.005, max(0.0, pending[0][0] - time.monotonic()))
            msg = self._bus.recv(timeout=wait)
            now = time.monotonic()
            with self._lock:
                self._integrate(now)
                for due, reply in self._handle(msg, now) if msg is not None else []:
                    heapq.heappush(pending, (due, next(self._order), reply))
            while pending and pending[0][0] <= time.monotonic():
                try:
                    self._bus.send(heapq.heappop(pending)[2])
                except can.CanError:
                    pass
