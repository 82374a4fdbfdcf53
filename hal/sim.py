"""The MuJoCo backend: a simulated robot behind the same HAL as the real one.

The model comes from the robot description (``unilegs.mjcf.build_model``), from MuJoCo Menagerie
(``model="menagerie"``) or from any MJCF file (``model="path/to/robot.xml"``, a robot or a scene), joints mapped by
name; a file's own joint dynamics are kept, its actuators replaced by our torque motors
(``unilegs.mjcf.load_mjcf_spec``).
Like a motor driver, the latest ``JointCommand`` is applied as PD at every physics step (200 Hz), not once per policy
tick.

Two clocks:

* **real time** (default): physics runs in its own thread on absolute deadlines; ``read()`` returns the latest state.
* **lockstep** (tests, evaluation): nothing runs by itself; ``clock.sleep_until(t)`` advances physics to ``t``, so a
  run is deterministic and as fast as the CPU allows.

``SimRobot`` is the physics part alone (model, data, PD, state extraction); the Go2 emulator reuses it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from unilegs.binding import IMU_SENSORS, RobotBinding
from unilegs.contract import pd_torque
from unilegs.hal.base import HalError, HalInfo, HardwareInterface, JointCommand, Lifecycle, RobotState
from unilegs.mjcf import HeightField, home_qpos, load_model
from unilegs.robot import RobotDescription


class SimRobot:
    """A MuJoCo robot with description-ordered joint access and a motor-driver PD."""

    def __init__(self, desc: RobotDescription, model: str = "builtin", terrain: HeightField | None = None) -> None:
        """``model``: "builtin", "menagerie" or the path of an MJCF file (``DescriptionError`` if it does not fit)."""
        self.desc = desc
        self.model, joint_names = load_model(desc, model, terrain)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joint_names = joint_names
        self.binding = RobotBinding.of(m, desc, joint_names)
        self.qadr, self.vadr, self.act = self.binding.qpos, self.binding.dof, self.binding.actuator
        self.torque_limit = desc.torque_limit
        self._sensor = self.binding.sensors
        missing = [s for s in IMU_SENSORS if s not in self._sensor]
        if missing:
            raise HalError(f"the {model} model of {desc.name} has no {', '.join(missing)} sensor(s)")
        self.command = JointCommand.damping(desc.num_joints, 0.0)  # motors off: zero gains
        self.tau = np.zeros(desc.num_joints)
        self.reset()

    def reset(self, qpos: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = home_qpos(self.desc, self.model, self.joint_names) if qpos is None else qpos
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    def step(self) -> None:
        """One physics step with the PD of the latest command evaluated on the current state."""
        c = self.command
        q, dq = self.data.qpos[self.qadr], self.data.qvel[self.vadr]
        self.tau = pd_torque(c.q, q, dq, c.kp, c.kd, self.torque_limit, c.dq, c.tau_ff)
        self.data.ctrl[self.act] = self.tau
        mujoco.mj_step(self.model, self.data)

    def state(self, seq: int = 0, timestamp: float | None = None) -> RobotState:
        d = self.data
        contact = self.binding.contact(d.sensordata)
        return RobotState(
            timestamp=self.time if timestamp is None else timestamp,
            q=d.qpos[self.qadr].copy(),
            dq=d.qvel[self.vadr].copy(),
            tau_est=self.tau.copy(),
            quat=d.sensordata[self._sensor["imu_quat"]].copy(),
            gyro=d.sensordata[self._sensor["imu_gyro"]].copy(),
            accel=d.sensordata[self._sensor["imu_acc"]].copy(),
            foot_contact=contact,
            seq=seq,
            base_lin_vel=self.base_lin_vel(),
        )

    def base_lin_vel(self) -> np.ndarray:
        """Trunk linear velocity in the body frame, from MuJoCo's truth: the free joint's qvel[0:3] is the world-frame
        velocity of the trunk origin (legged_gym's and Isaac Lab's base_lin_vel: the root's, rotated into the body)."""
        w, x, y, z = self.data.qpos[3:7]
        out = np.empty(3)
        mujoco.mju_rotVecQuat(out, self.data.qvel[0:3], np.array([w, -x, -y, -z]))
        return out

    def heading_velocity(self) -> tuple[float, float, float]:
        """Trunk velocity in the heading frame (world velocity rotated by the trunk's yaw only: forward, left) and
        the yaw rate, from MuJoCo's truth: what a velocity command asks for."""
        w, x, y, z = self.data.qpos[3:7]
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy, wz = self.data.qvel[0], self.data.qvel[1], self.data.qvel[5]
        return float(c * vx + s * vy), float(-s * vx + c * vy), float(wz)

    @property
    def base_height(self) -> float:
        return float(self.data.qpos[2])


@dataclass
class SimFaults:
    """Faults a test can switch on to prove the runtime's watchdogs (a real robot produces them by itself)."""

    freeze_state: bool = False  # state stops updating (a dead link)
    nan_state: bool = False  # the next states carry NaN joint positions


class SimClock:
    """Lockstep clock: sleeping advances the simulation, so time is simulated time."""

    simulated = True

    def __init__(self, hal: SimHal) -> None:
        self.hal = hal

    def now(self) -> float:
        return self.hal.robot.time

    def sleep_until(self, t: float) -> None:
        self.hal.advance_to(t)


class SimHal(HardwareInterface):
    """MuJoCo backend. ``realtime=False`` selects lockstep; ``viewer=True`` opens a passive viewer where a display
    exists."""

    def __init__(
        self,
        desc: RobotDescription,
        model: str = "builtin",
        realtime: bool = True,
        viewer: bool = False,
        terrain: HeightField | None = None,
    ) -> None:
        self.desc = desc
        self.robot = SimRobot(desc, model, terrain)
        self.realtime = realtime
        self.want_viewer = viewer
        self.faults = SimFaults()
        self.lifecycle = Lifecycle.UNCONFIGURED
        self._lock = threading.Lock()
        self._state: RobotState | None = None
        self._seq = 0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._viewer = None
        self._t0 = 0.0
        self.clock = SimClock(self) if not realtime else None
        self._stats = {"states": 0, "frozen_states": 0, "commands": 0, "behind_resyncs": 0}

    @property
    def info(self) -> HalInfo:
        return HalInfo(
            name=f"sim:{self.desc.name}",
            joint_names=self.desc.joint_names,
            state_rate_hz=1.0 / self.robot.dt,
            notes={"realtime": self.realtime},
        )

    @property
    def stats(self) -> dict:
        """Counters, like the robot backends' (recorded on ``/unilegs/hal``): states published (one per physics
        step), states held back (``freeze_state``), commands accepted, resynchronisations of a physics thread that fell
        more than 0.1 s behind real time."""
        with self._lock:
            return dict(self._stats)

    def heading_velocity(self) -> tuple[float, float, float]:
        """``SimRobot.heading_velocity`` under the lock (in real time the physics thread steps the data)."""
        with self._lock:
            return self.robot.heading_velocity()

    # ---- lifecycle hooks (the transitions are HardwareInterface's) -------------------------------------------------
    def on_configure(self) -> None:
        self._publish()
        if self.want_viewer:
            self._open_viewer()
        if self.realtime:
            self._t0 = time.monotonic() - self.robot.time
            self._thread = threading.Thread(target=self._physics_loop, name="unilegs-sim-physics", daemon=True)
            self._thread.start()

    def on_write(self, cmd: JointCommand) -> None:
        with self._lock:
            self.robot.command = cmd
            self._stats["commands"] += 1

    def on_damp(self) -> None:
        with self._lock:
            self.robot.command = JointCommand.damping(self.desc.num_joints, self.desc.damp_kd)

    def on_cleanup(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._viewer is not None:
            self._viewer.close()

    # ---- state ----------------------------------------------------------------------------------------------------
    def read(self) -> RobotState | None:
        with self._lock:
            return self._state

    def _publish(self) -> None:
        """Snapshot the state for ``read()`` (under the lock held by the caller or not needed in lockstep)."""
        if self.faults.freeze_state:
            self._stats["frozen_states"] += 1
            return
        self._stats["states"] += 1
        self._seq += 1
        stamp = None if not self.realtime else self._t0 + self.robot.time
        state = self.robot.state(self._seq, stamp)
        if self.faults.nan_state:
            state.q[:] = np.nan
        self._state = state

    # ---- physics --------------------------------------------------------------------------------------------------
    def advance_to(self, t: float) -> None:
        """Lockstep: step physics until simulated time reaches ``t``."""
        while self.robot.time + 0.5 * self.robot.dt < t:
            with self._lock:
                self.robot.step()
                self._publish()
            self._sync_viewer()

    def _physics_loop(self) -> None:
        dt = self.robot.dt
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                self.robot.step()
                self._publish()
            self._sync_viewer()
            next_t += dt
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.1:  # fell far behind (debugger, suspend): resynchronise instead of racing
                next_t = time.monotonic()
                self._stats["behind_resyncs"] += 1

    # ---- viewer ---------------------------------------------------------------------------------------------------
    def _open_viewer(self) -> None:
        import os

        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            print("unilegs: no display found; running headless (the viewer needs DISPLAY)")
            return
        try:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.robot.model, self.robot.data)
        except Exception as e:  # a broken GL stack must not stop a run
            print(f"unilegs: viewer unavailable ({e}); running headless")
            self._viewer = None
        self._last_sync = 0.0

    def _sync_viewer(self) -> None:
        if self._viewer is None:
            return
        now = time.monotonic()
        if now - self._last_sync > 1 / 60:
            with self._lock:
                self._viewer.sync()
            self._last_sync = now
