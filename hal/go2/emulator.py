"""A Go2 on the far side of zenoh: MuJoCo physics speaking the unitree_sdk2 wire format.

What a real Go2 with zenoh-bridge-dds does, as far as a low-level controller can tell:

* publishes ``rt/lowstate`` (1180-byte CDR sample, SDK CRC) at 500 Hz: tick (ms), IMU quaternion / gyro / accelerometer
  / rpy, the 12 motors' q, dq, tau_est, foot forces, and the wireless remote (scriptable here);
* applies the latest valid ``rt/lowcmd`` at 1 kHz as tau = tau_ff + kp (q* - q) + kd (dq* - dq), saturated at the
  motor's torque limit; motors whose mode is not 0x01 (servo) produce no torque;
* drops LowCmd frames with a bad size, header, head, CRC or level_flag (counted in ``stats``);
* falls back to damping (kp = 0, kd = ``damp_kd``) when no valid LowCmd arrived for ``cmd_timeout_s``.

``EmulatorFaults`` injects what a real link does wrong (drop, delay, duplicate, corrupt, frozen state, NaN fields) so
the runtime's watchdogs can be proven against the real wire path.
"""

from __future__ import annotations

import dataclasses
import random
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from unilegs.checks import number
from unilegs.hal.base import JointCommand
from unilegs.hal.go2.messages import (
    GO2_LEGS,
    GO2_MOTOR_NAMES,
    KEY_BITS,
    LOWLEVEL,
    MODE_SERVO,
    FrameError,
    LowCmd,
    LowState,
    Remote,
)
from unilegs.hal.go2.transport import ZenohOptions, open_session
from unilegs.hal.sim import SimRobot
from unilegs.robot import RobotDescription, load_robot

PHYSICS_HZ = 1000.0
STATE_HZ = 500.0


@dataclass
class EmulatorFaults:
    """Link and sensor faults, applied to the LowState stream (what the controller sees)."""

    drop: float = 0.0  # probability of dropping a LowState frame
    delay_s: float = 0.0  # every LowState frame is sent this late
    duplicate: float = 0.0  # probability of sending a frame twice
    corrupt: float = 0.0  # probability of flipping a byte (the CRC then fails)
    freeze: bool = False  # keep sending the same frame (same tick, same values)
    nan: bool = False  # NaN joint positions (with a valid CRC: the sensor itself is broken)
    silence: bool = False  # stop sending LowState altogether


def _float(text: str) -> float | str:
    """``text`` as a float, or the text itself (``number`` then names it in its one-line refusal)."""
    try:
        return float(text)
    except ValueError:
        return text


@dataclass
class RemoteScript:
    """Remote states over time: [(t_from_s, Remote), ...], each held until the next entry."""

    steps: list[tuple[float, Remote]] = field(default_factory=list)

    @classmethod
    def parse(cls, text: str) -> RemoteScript:
        """``"1:L2+A,3:start,5:ly=0.5,9:L2+B"`` (seconds: keys joined by + or stick=value); ``ValueError`` with one
        line for a time that is not a finite number >= 0, an unknown key or stick, or a stick outside [-1, 1]."""
        sticks_known = ("lx", "rx", "ry", "ly", "l2")
        steps = []
        for item in filter(None, (s.strip() for s in text.split(","))):
            t, _, spec = item.partition(":")
            keys, sticks = [], {}
            for part in filter(None, spec.split("+")):
                if "=" in part:
                    name, _, value = part.partition("=")
                    if name not in sticks_known:
                        raise ValueError(
                            f"--remote {item!r}: unknown stick {name!r}; sticks: {', '.join(sticks_known)}"
                        )
                    sticks[name] = number(f"--remote {item!r}: stick {name}", _float(value), -1.0, 1.0)
                elif part in KEY_BITS:
                    keys.append(part)
                else:
                    raise ValueError(f"--remote {item!r}: unknown key {part!r}; keys: {', '.join(KEY_BITS)}")
            steps.append(
                (number(f"--remote {item!r}: the time", _float(t), 0.0, unit="s"), Remote.pressing(*keys, **sticks))
            )
        return cls(sorted(steps, key=lambda s: s[0]))

    def at(self, t: float) -> Remote:
        current = Remote()
        for start, remote in self.steps:
            if t >= start:
                current = remote
        return current


class Go2Emulator:
    """MuJoCo Go2 behind zenoh keys ``rt/lowstate`` / ``rt/lowcmd`` (with the bridge's optional scope prefix)."""

    def __init__(
        self,
        desc: RobotDescription | None = None,
        model: str = "builtin",
        options: ZenohOptions | None = None,
        cmd_timeout_s: float = 0.2,
        damp_kd: float = 3.0,
        remote: RemoteScript | None = None,
        faults: EmulatorFaults | None = None,
        seed: int = 0,
    ) -> None:
        self.desc = desc or load_robot("go2")
        missing = [n for n in GO2_MOTOR_NAMES if n not in self.desc.joint_names]
        if missing:
            raise ValueError(f"robot {self.desc.name} is not a Go2: it lacks {missing}")
        self.robot = SimRobot(self.desc, model)
        self.robot.model.opt.timestep = 1.0 / PHYSICS_HZ
        self.sdk_to_desc = np.array([self.desc.joint_names.index(n) for n in GO2_MOTOR_NAMES])
        self.opts = dataclasses.replace(options or ZenohOptions(), serve=True)
        self.cmd_timeout_s, self.damp_kd = cmd_timeout_s, damp_kd
        self.remote = remote or RemoteScript()
        self.faults = faults or EmulatorFaults()
        self.rng = random.Random(seed)
        # lowcmd_kp: valid LowCmd frames with kp > 0 on some motor; lowcmd_damping: with kp == 0 on all 12.
        # first_damp_t: seconds after start() of the first kp == 0 frame that followed a kp > 0 frame (the controller
        # went from holding a pose to damping); lowcmd_kp_after_damp: kp > 0 frames received after it (must stay 0);
        # lowcmd_sources: LowCmd samples (valid or not) per sender (first 8 hex digits of its tag, or "untagged").
        self.stats: dict[str, Any] = {
            "lowcmd_ok": 0,
            "lowcmd_rejected": 0,
            "lowcmd_bad_level": 0,
            "lowstate_sent": 0,
            "timeouts": 0,
            "last_reject": "",
            "lowcmd_kp": 0,
            "lowcmd_damping": 0,
            "lowcmd_kp_after_damp": 0,
            "first_damp_t": None,
            "last_kp_max": None,
            "lowcmd_sources": {},
        }
        self._lock = threading.Lock()
        self._cmd: JointCommand = JointCommand.damping(12, damp_kd)
        self._servo = np.zeros(12, dtype=bool)
        self._last_cmd_t: float | None = None
        self._timed_out = True
        self._frozen: bytes | None = None
        self._delayed: deque[tuple[float, bytes]] = deque()
        self._tick = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._session = None
        self.t0 = 0.0

    # ---- zenoh side -------------------------------------------------------------------------------------------------
    def start(self) -> None:
        self._session = session = open_session(self.opts)
        self._pub = session.declare_publisher(self.opts.lowstate_key)
        self._sub = session.declare_subscriber(self.opts.lowcmd_key, self._on_lowcmd)
        self.t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="unilegs-go2-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._session is not None:
            self._sub.undeclare()
            self._pub.undeclare()
            self._session.close()
            self._session = None

    def _on_lowcmd(self, sample) -> None:
        # who sent it: unilegs controllers tag their samples with a session id (zenoh attachment); others do not.
        # Two keys here mean two commanders reached the robot.
        att = getattr(sample, "attachment", None)
        src = att.to_bytes().hex()[:8] if att is not None else "untagged"
        with self._lock:
            by_src = self.stats["lowcmd_sources"]
            by_src[src] = by_src.get(src, 0) + 1
        try:
            cmd = LowCmd.decode(sample.payload.to_bytes())
        except FrameError as e:
            with self._lock:
                self.stats["lowcmd_rejected"] += 1
                self.stats["last_reject"] = str(e)
            return
        if int(cmd.rec["level_flag"]) != LOWLEVEL:
            with self._lock:
                self.stats["lowcmd_bad_level"] += 1
            return
        self._count_gains(float(np.max(cmd.kp[:12])))
        d = np.empty(12)
        jc = JointCommand(q=d.copy(), dq=d.copy(), kp=d.copy(), kd=d.copy(), tau_ff=d.copy())
        for field_name, src in (("q", cmd.q), ("dq", cmd.dq), ("kp", cmd.kp), ("kd", cmd.kd), ("tau_ff", cmd.tau)):
            getattr(jc, field_name)[self.sdk_to_desc] = src[:12]
        servo = np.zeros(12, dtype=bool)
        servo[self.sdk_to_desc] = cmd.mode[:12] == MODE_SERVO
        # a motor that is not in servo mode gives no torque; so does a non-finite field
        ok = servo & np.isfinite(jc.q) & np.isfinite(jc.kp) & np.isfinite(jc.kd) & np.isfinite(jc.tau_ff)
        for name in ("q", "dq", "kp", "kd", "tau_ff"):
            getattr(jc, name)[~ok] = 0.0
        with self._lock:
            self._cmd, self._servo = jc, ok
            self._last_cmd_t = time.monotonic()
            self.stats["lowcmd_ok"] += 1

    def _count_gains(self, kp_max: float) -> None:
        """Stiff (kp > 0) vs damping (kp == 0) frames, and any stiff frame after the controller went to damping."""
        with self._lock:
            st = self.stats
            if kp_max > 0 or not np.isfinite(kp_max):
                st["lowcmd_kp"] += 1
                if st["first_damp_t"] is not None:
                    st["lowcmd_kp_after_damp"] += 1
            else:
                st["lowcmd_damping"] += 1
                if st["first_damp_t"] is None and st["lowcmd_kp"] > 0:
                    st["first_damp_t"] = time.monotonic() - self.t0
            st["last_kp_max"] = kp_max

    # ---- physics + state ------------------------------------------------------------------------------------------
    def _command_now(self, now: float) -> JointCommand:
        with self._lock:
            stale = self._last_cmd_t is None or now - self._last_cmd_t > self.cmd_timeout_s
            if stale and not self._timed_out:
                self.stats["timeouts"] += 1
            self._timed_out = stale
            return JointCommand.damping(12, self.damp_kd) if stale else self._cmd

    def _run(self) -> None:
        dt = 1.0 / PHYSICS_HZ
        per_state = int(PHYSICS_HZ / STATE_HZ)
        state = LowState.go2()
        k, next_t = 0, time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            self.robot.command = self._command_now(now)
            self.robot.step()
            if k % per_state == 0:
                self._publish_state(state, now)
            k += 1
            next_t += dt
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.1:
                next_t = time.monotonic()

    def _fill(self, msg: LowState, now: float) -> None:
        s = self.robot.state()
        d = self.robot.data
        idx = self.sdk_to_desc
        # the robot's ms clock at sampling, as on a Go2: wall time, not simulated time (physics that falls behind
        # must not read as a late link), strictly increasing (two samples within one ms must not look repeated)
        self._tick = max(self._tick + 1, int((now - self.t0) * 1000.0))
        msg.tick = self._tick & 0xFFFFFFFF
        msg.q[:12], msg.dq[:12], msg.tau_est[:12] = s.q[idx], s.dq[idx], s.tau_est[idx]
        msg.mode[:12] = MODE_SERVO
        msg.quaternion[:] = s.quat
        msg.gyroscope[:] = s.gyro
        msg.accelerometer[:] = s.accel
        w, x, y, z = s.quat
        msg.rpy[:] = (
            np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
            np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
        )
        if s.foot_contact is not None:
            forces = d.sensordata[self.robot.binding.touch]
            by_leg = dict(zip((leg.name for leg in self.desc.legs), forces, strict=True))
            msg.foot_force[:] = [int(min(by_leg.get(leg, 0.0), 32767)) for leg in GO2_LEGS]
        msg.remote = self.remote.at(now - self.t0)
        if self.faults.nan:
            msg.q[:12] = np.nan

    def _publish_state(self, msg: LowState, now: float) -> None:
        f = self.faults
        if f.silence:
            return
        if f.freeze and self._frozen is not None:
            payload = self._frozen
        else:
            self._fill(msg, now)
            payload = msg.encode()
            self._frozen = payload if f.freeze else None
        if f.drop and self.rng.random() < f.drop:
            return
        if f.corrupt and self.rng.random() < f.corrupt:
            b = bytearray(payload)
            # Any byte the CRC covers, after the header/head/level flag and before the crc word. Payload bytes 82, 83
            # are CDR padding that never reaches the C image (lowstate_cdr_to_c), so a flip there would pass the CRC.
            i = self.rng.randrange(8, len(b) - 6)
            b[i + 2 if i >= 82 else i] ^= 0xFF
            payload = bytes(b)
        if f.delay_s > 0:
            self._delayed.append((now + f.delay_s, payload))
            while self._delayed and self._delayed[0][0] <= now:
                self._put(self._delayed.popleft()[1])
            return
        self._put(payload)
        if f.duplicate and self.rng.random() < f.duplicate:
            self._put(payload)

    def _put(self, payload: bytes) -> None:
        self._pub.put(payload)
        self.stats["lowstate_sent"] += 1

    # ---- inspection (tests) ---------------------------------------------------------------------------------------
    @property
    def base_height(self) -> float:
        return self.robot.base_height

    def trunk_motion(self) -> dict:
        """Ground truth for reports: trunk position (world, m), heading, velocity in the heading frame (forward,
        left; m/s) and yaw rate (rad/s, world z)."""
        qpos, qvel = self.robot.data.qpos[:7].copy(), self.robot.data.qvel[:6].copy()  # a report: a torn read is fine
        w, x, y, z = qpos[3:7]
        yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        c, s_ = np.cos(yaw), np.sin(yaw)
        vx, vy = qvel[0], qvel[1]  # world frame for a free joint
        # angular velocity of a free joint is in the body frame: rotate it to the world to read the yaw rate
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, qpos[3:7])
        wz = float((rot.reshape(3, 3) @ qvel[3:6])[2])
        return {
            "pos": [round(float(v), 4) for v in qpos[:3]],
            "yaw": round(yaw, 4),
            "v_heading": [round(float(c * vx + s_ * vy), 4), round(float(-s_ * vx + c * vy), 4)],
            "yaw_rate": round(wz, 4),
        }

    def current_command(self) -> tuple[JointCommand, bool]:
        """The command being applied now and whether it is the timeout damping."""
        now = time.monotonic()
        with self._lock:
            stale = self._last_cmd_t is None or now - self._last_cmd_t > self.cmd_timeout_s
            return self._cmd, stale
