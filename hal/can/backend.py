"""``CanHal``: joints driven by MIT-mode motors (Katz firmware, CubeMars AK) on a CAN bus via python-can.

Configuration (a dict, e.g. from TOML)::

    {"interface": "socketcan", "channel": "can0",        # "virtual" for tests (hal/can/emulator.py)
     "master_id": 0, "rate_hz": 200, "reply_timeout_s": 0.1, "damp_kd": 1.0,
     "defaults": {"v_min": -50, "v_max": 50, "t_min": -18, "t_max": 18},   # MitRanges keys, for every motor
     "motors": {"FR_hip_joint": {"id": 1, "direction": -1, "offset": 0.0, "t_min": -25, "t_max": 25}, ...}}

Design decisions, and why:

* Joints are mapped by name: every description joint needs a ``motors`` entry and every entry a joint, otherwise the
  constructor refuses (an unlisted motor would sit uncommanded). ``direction`` (±1) and ``offset`` (rad) map the
  motor shaft to the joint: ``q = direction * p_motor + offset``.
* Ranges are per motor (``defaults`` then the motor's own keys): the fixed-point scaling depends on model and firmware.
* A thread sends one frame per motor every ``1 / rate_hz`` s; the firmware's own watchdog (25 ms) frees a motor that
  stops hearing from us. ``write`` sends at once and the thread skips a cycle it would duplicate, so bus load stays
  at ``max(rate_hz, write rate)``. Mind the bus: one command + reply is ~0.26 ms at 1 Mbit/s, so 12 motors on one bus
  top out near 300 Hz.
* What is sent when: INACTIVE (after ``open``): "exit motor mode" frames, which leave the motors at rest and make each
  one reply, so state can be read without commanding anything. ``enable``: "enter motor mode", then damping until
  the first ``write``. ``damp``: enter motor mode if needed, then kp = 0, kd = ``damp_kd`` frames only, until ``close``,
  which holds damping for ``close_damp_s`` and then exits motor mode.
* A motor that leaves a frame unanswered for ``reply_timeout_s``, or reports a CubeMars error code, is a
  fault: it is listed in ``stats["faults"]`` and ``stats["stale"]``, ``read()`` stops advancing ``seq`` /
  ``timestamp`` (a sweep counts only when every motor replied), and an ACTIVE HAL damps.
* No IMU on a motor bus: pass ``imu`` (a callable returning quat (w, x, y, z), gyro, accel) or get identity / zeros.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence

import can
import numpy as np

from unilegs.checks import number, unknown_keys
from unilegs.hal.base import HalError, HalInfo, HardwareInterface, JointCommand, Lifecycle, RobotState
from unilegs.hal.can.mit import (
    AK_ERRORS,
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    MitRanges,
    pack_command,
    unpack_reply,
)

ImuSource = Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]
_MOTOR_KEYS = {"id", "direction", "offset"}
# (low, high, low excluded) of every number a config may hold; a typo such as rate_hz = 0 or damp_kd = -5 (damping
# with kd 0) is refused here, with the key named, before the bus is opened
_NUMBERS = {
    "master_id": (0, 0x7FF, False),
    "rate_hz": (0.0, 2000.0, True),
    "reply_timeout_s": (0.0, 10.0, True),
    "connect_timeout_s": (0.0, 60.0, True),
    "damp_kd": (0.0, 100.0, True),
    "close_damp_s": (0.0, 10.0, False),
}
_TOP_KEYS = {*_NUMBERS, "interface", "channel", "bus_kwargs", "defaults", "motors"}


def check_config(config: dict) -> None:
    """Refuse unknown keys (with a did-you-mean) and out-of-range numbers, naming the key; ``HalError``."""
    if not isinstance(config, dict):
        raise HalError("CAN config must be a table")
    msg = unknown_keys("the CAN config", list(config), _TOP_KEYS)
    if msg:
        raise HalError(msg)
    try:
        for key, (lo, hi, lo_open) in _NUMBERS.items():
            if key in config:
                number(key, config[key], lo, hi, lo_open=lo_open, integer=key == "master_id")
        for key in ("interface", "channel"):
            if key in config and (not isinstance(config[key], str) or not config[key]):
                raise ValueError(f"{key} must be a non-empty string, got {config[key]!r}")
        for key in ("bus_kwargs", "defaults", "motors"):
            if key in config and not isinstance(config[key], dict):
                raise ValueError(f"[{key}] must be a table, got {config[key]!r}")
        for name, m in (config.get("motors") or {}).items():
            if not isinstance(m, dict):
                raise ValueError(f"[motors.{name}] must be a table, got {m!r}")
            if "id" in m:
                number(f"motors.{name}.id", m["id"], 1, 0x7FF, integer=True)
            if "direction" in m and m["direction"] not in (-1, 1):
                raise ValueError(f"motors.{name}.direction must be +1 or -1, got {m['direction']!r}")
            if "offset" in m:
                number(f"motors.{name}.offset", m["offset"], -4 * np.pi, 4 * np.pi, unit="rad")
    except ValueError as e:
        raise HalError(f"CAN config: {e}") from None


class CanHal(HardwareInterface):
    """MIT-mode motors on one CAN bus, in description joint order."""

    def __init__(self, joint_names: Sequence[str], config: dict, *, imu: ImuSource | None = None) -> None:
        self.joint_names = tuple(joint_names)
        check_config(config)
        motors = config.get("motors") or {}
        unknown = [n for n in motors if n not in self.joint_names]
        missing = [n for n in self.joint_names if n not in motors]
        if unknown or missing:
            raise HalError(f"CAN config must map every joint by name: no joint for {unknown}, no motor for {missing}")
        defaults = dict(config.get("defaults") or {})
        self.ids: list[int] = []
        self.ranges: list[MitRanges] = []
        self.direction = np.ones(len(self.joint_names))
        self.offset = np.zeros(len(self.joint_names))
        for i, name in enumerate(self.joint_names):
            m = motors[name]
            if "id" not in m:
                raise HalError(f"CAN motor for {name} has no 'id'")
            try:
                own = {k: v for k, v in m.items() if k not in _MOTOR_KEYS}
                self.ranges.append(MitRanges.from_dict({**defaults, **own}))
            except (TypeError, ValueError) as e:
                raise HalError(f"CAN motor for {name}: {e}") from e
            self.ids.append(int(m["id"]))
            self.direction[i] = float(m.get("direction", 1.0))
            self.offset[i] = float(m.get("offset", 0.0))
        if sorted(set(self.direction)) not in ([-1.0], [1.0], [-1.0, 1.0]):
            raise HalError("CAN motor 'direction' must be +1 or -1")
        self.master_id = int(config.get("master_id", 0))
        if len(set(self.ids)) != len(self.ids) or self.master_id in self.ids:
            raise HalError(f"CAN motor ids must be unique and differ from master_id {self.master_id}: {self.ids}")
        self._slot = {mid: i for i, mid in enumerate(self.ids)}
        self.interface = config.get("interface", "socketcan")
        self.channel = config.get("channel", "can0")
        self.bus_kwargs = dict(config.get("bus_kwargs") or {})
        self.period = 1.0 / float(config.get("rate_hz", 200.0))
        self.reply_timeout_s = float(config.get("reply_timeout_s", 0.1))
        self.connect_timeout_s = float(config.get("connect_timeout_s", 1.0))
        self.damp_kd = float(config.get("damp_kd", 1.0))
        self.close_damp_s = float(config.get("close_damp_s", 0.1))
        self._imu = imu
        self.lifecycle = Lifecycle.UNCONFIGURED

        n = len(self.ids)
        self._lock = threading.Lock()  # replies and stats
        self._p, self._v, self._tau = np.zeros(n), np.zeros(n), np.zeros(n)
        self._reply_t = np.full(n, -np.inf)
        self._errors = [0] * n  # last CubeMars error code per motor
        self._unanswered = np.full(n, np.inf)  # per motor: when the oldest frame still without a reply was sent
        self._since_sweep: set[int] = set()
        self._sweep_t = 0.0
        self._seq = 0
        self._stats: dict = {"replies": 0, "sent": 0, "send_errors": 0, "faults": [], "stale": []}
        self._send_lock = threading.RLock()  # target frames, every send and the lifecycle transitions
        self._frames: list[bytes] = [EXIT_MOTOR_MODE] * n
        self._last_send = 0.0
        self._bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- HardwareInterface -------------------------------------------------------------------------------------

    @property
    def info(self) -> HalInfo:
        return HalInfo(
            name="can-mit",
            joint_names=self.joint_names,
            state_rate_hz=1.0 / self.period,
            notes={"interface": self.interface, "channel": self.channel, "ids": list(self.ids),
                   "imu": self._imu is not None},
        )  # fmt: skip

    @property
    def stats(self) -> dict:
        with self._lock:
            return {**self._stats, "faults": list(self._stats["faults"]), "stale": list(self._stats["stale"])}

    # ---- lifecycle hooks (the transitions, their guards and the latched DAMP are HardwareInterface's) ----------------
    def _lifecycle_guard(self) -> contextlib.AbstractContextManager[object]:
        return self._send_lock  # the sender thread reads lifecycle and frames together under it

    def on_configure(self) -> None:
        try:
            self._bus = can.Bus(channel=self.channel, interface=self.interface, **self.bus_kwargs)
        except Exception as e:
            hint = " (bring it up: ip link set can0 up type can bitrate 1000000)" * (self.interface == "socketcan")
            raise HalError(f"cannot open CAN bus {self.interface}:{self.channel}: {e}{hint}") from e
        self._notifier = can.Notifier(self._bus, [self._on_message], timeout=0.05)
        end = time.monotonic() + self.connect_timeout_s
        while time.monotonic() < end and not np.all(np.isfinite(self._reply_t)):
            self._send_all()  # "exit motor mode": harmless, and every motor answers it
            time.sleep(0.02)
        replies = zip(self.joint_names, self.ids, self._reply_t, strict=True)
        silent = [f"{n} (id {mid})" for n, mid, t in replies if t == -np.inf]
        if silent:
            self._shutdown_bus()
            raise HalError(
                f"no reply within {self.connect_timeout_s:.1f} s on {self.interface}:{self.channel} from {silent}; "
                "check power, wiring, CAN ids and bitrate"
            )
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="can-mit", daemon=True)
        self._thread.start()

    def read(self) -> RobotState | None:
        with self._lock:
            if self._seq == 0:
                return None
            p, v, tau, t, seq = self._p.copy(), self._v.copy(), self._tau.copy(), self._sweep_t, self._seq
        if self._imu is not None:
            quat, gyro, accel = (np.asarray(a, dtype=np.float64) for a in self._imu())
        else:
            quat, gyro, accel = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3)
        d = self.direction
        return RobotState(timestamp=t, q=d * p + self.offset, dq=d * v, tau_est=d * tau,
                          quat=quat, gyro=gyro, accel=accel, foot_contact=None, seq=seq)  # fmt: skip

    def on_activate(self) -> None:
        stale = self.stats["stale"]
        if stale:
            raise HalError(f"refusing to enable: motors not replying {stale}")
        with self._send_lock:  # motor mode, holding damping; the base class makes it ACTIVE under the same lock
            self._send_frames([ENTER_MOTOR_MODE] * len(self.ids))
            self._set_damping()
            self._send_all()

    def on_write(self, cmd: JointCommand) -> None:
        n = len(self.ids)
        if any(np.shape(a) != (n,) for a in (cmd.q, cmd.dq, cmd.kp, cmd.kd, cmd.tau_ff)):
            raise HalError(f"JointCommand fields must have shape ({n},)")
        if not cmd.is_finite() or np.any(cmd.kp < 0) or np.any(cmd.kd < 0):
            self._fault("write() got a non-finite command or negative gains")
            raise HalError("refused a non-finite command or negative gains; the HAL is now damping")
        d = self.direction
        p, v, t = d * (cmd.q - self.offset), d * cmd.dq, d * cmd.tau_ff
        frames = [pack_command(p[i], v[i], cmd.kp[i], cmd.kd[i], t[i], r) for i, r in enumerate(self.ranges)]
        with self._send_lock:
            if self.lifecycle is not Lifecycle.ACTIVE:
                return
            self._frames = frames
            self._send_all()

    def on_damp(self) -> None:
        with self._send_lock:
            if self._bus is None:
                return
            if self.lifecycle is Lifecycle.INACTIVE:  # damping needs motor mode
                self._send_frames([ENTER_MOTOR_MODE] * len(self.ids))
            self._set_damping()
            self._send_all()

    def on_cleanup(self) -> None:
        if self._bus is None:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        with self._send_lock:
            try:
                self._send_frames([EXIT_MOTOR_MODE] * len(self.ids))
            except Exception:
                pass
        self._shutdown_bus()

    # ---- internals ---------------------------------------------------------------------------------------------

    def _set_damping(self) -> None:
        self._frames = [pack_command(0.0, 0.0, 0.0, self.damp_kd, 0.0, r) for r in self.ranges]

    def _send_frames(self, frames: list[bytes]) -> None:
        bus = self._bus
        if bus is None:  # not open (or already shut): nothing to send on
            return
        for i, (mid, data) in enumerate(zip(self.ids, frames, strict=True)):
            try:
                # A bounded send: with no ACK on the bus (motors unpowered) the kernel queue fills and an unbounded
                # send would block damp() for ever.
                bus.send(can.Message(arbitration_id=mid, data=data, is_extended_id=False), timeout=0.005)
            except can.CanError:
                self._stats["send_errors"] += 1
                continue
            with self._lock:
                self._stats["sent"] += 1
                if self._unanswered[i] == np.inf:
                    self._unanswered[i] = time.monotonic()

    def _send_all(self) -> None:
        if self._bus is None:
            return
        self._send_frames(self._frames)
        self._last_send = time.monotonic()

    def _loop(self) -> None:
        deadline = time.monotonic()
        while True:
            deadline += self.period
            now = time.monotonic()
            if now - deadline > self.period:
                deadline = now
            if self._stop.wait(max(deadline - now, 0.0)):
                return
            with self._send_lock:
                if time.monotonic() - self._last_send >= 0.5 * self.period:
                    self._send_all()
            self._check_faults()

    def _check_faults(self) -> None:
        now = time.monotonic()
        with self._lock:
            # Late = a frame sent to it has waited longer than reply_timeout_s. Measured from our sends, so a stall
            # of this process (nothing sent) is not taken for a dead motor.
            late = now - self._unanswered > self.reply_timeout_s
            stale = [self.joint_names[i] for i in np.flatnonzero(late)]
            new = [n for n in stale if n not in self._stats["stale"]]
            self._stats["stale"] = stale
        if new:
            self._fault(f"no reply for {self.reply_timeout_s * 1e3:.0f} ms from {new}")

    def _fault(self, why: str) -> None:
        self.last_fault, self.last_fault_t = why, time.monotonic()
        with self._lock:
            self._stats["faults"].append(why)
        if self.lifecycle is Lifecycle.ACTIVE:
            self.damp()

    def _on_message(self, msg: can.Message) -> None:
        if msg.arbitration_id != self.master_id or msg.is_extended_id or len(msg.data) < 6:
            return
        i = self._slot.get(msg.data[0])
        if i is None:
            return
        r = unpack_reply(bytes(msg.data), self.ranges[i])
        now = time.monotonic()
        with self._lock:
            self._p[i], self._v[i], self._tau[i], self._reply_t[i] = r.p, r.v, r.tau, now
            self._unanswered[i] = np.inf
            self._stats["replies"] += 1
            self._since_sweep.add(i)
            if len(self._since_sweep) == len(self.ids):
                self._since_sweep.clear()
                self._sweep_t, self._seq = now, self._seq + 1
            new_error = bool(r.error) and r.error != self._errors[i]
            self._errors[i] = r.error or 0
        if new_error:
            why = AK_ERRORS.get(r.error, "unknown")
            self._fault(f"{self.joint_names[i]} (id {r.motor_id}) reports error {r.error}: {why}")

    def _shutdown_bus(self) -> None:
        if self._notifier is not None:
            self._notifier.stop(timeout=1.0)
            self._notifier = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
