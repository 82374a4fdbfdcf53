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
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import can

from unilegs.hal.can.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    ZERO_POSITION,
    MitCommand,
    MitRanges,
    pack_reply,
    unpack_command,
)

_MAX_STEP = 0.0005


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
    ) -> None:
        self.master_id = master_id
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
            if m.motor_mode and now - m.last_cmd_t > self.watchdog_s:
                m.cmd = MitCommand(m.cmd.p, m.cmd.v, 0.0, 0.0, 0.0)  # firmware watchdog: free spin
            for _ in range(n):
                dt = dt_total / n
                m.tau = m.torque()
                m.v += dt * (m.tau - self.damping * m.v) / self.inertia
                m.p += dt * m.v

    def _handle(self, msg: can.Message, now: float) -> can.Message | None:
        m = self.motors.get(msg.arbitration_id)
        if m is None or msg.is_extended_id or len(msg.data) != 8:
            return None
        data = bytes(msg.data)
        m.frames += 1
        if data == ENTER_MOTOR_MODE:
            m.motor_mode, m.last_cmd_t = True, now
            m.cmd = MitCommand(m.p, 0.0, 0.0, 0.0, 0.0)
        elif data == EXIT_MOTOR_MODE:
            m.motor_mode = False
        elif data == ZERO_POSITION:
            m.p = 0.0
        elif m.motor_mode:
            m.cmd, m.last_cmd_t = unpack_command(data, m.ranges), now
        if m.silent:
            return None
        m.tau = m.torque()
        reply = pack_reply(m.motor_id, m.p, m.v, m.tau, m.ranges, temperature=30, error=m.error)
        return can.Message(arbitration_id=self.master_id, data=reply, is_extended_id=False)

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.005)
            now = time.monotonic()
            with self._lock:
                self._integrate(now)
                reply = self._handle(msg, now) if msg is not None else None
            if reply is not None:
                try:
                    self._bus.send(reply)
                except can.CanError:
                    pass
