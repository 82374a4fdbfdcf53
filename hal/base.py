"""The hardware interface every backend implements, in the spirit of ros2_control's hardware interface.

A backend exposes declared state (``RobotState``) and command (``JointCommand``) interfaces, in the joint order of the
robot description it was opened for, and an explicit lifecycle:

    UNCONFIGURED --open()--> INACTIVE --enable()--> ACTIVE --damp()--> DAMPING
         ^                      |  ^                  |                   |
         +------- close() ------+  +---- (reopen) ----+---- close() ------+--> FINALIZED

* INACTIVE: state can be read; commands are refused (``write`` raises ``HalStateError``).
* ACTIVE: ``write`` forwards joint commands to the motors.
* DAMPING: the backend itself holds the motors in damping (kp = 0, kd > 0); ``write`` is ignored. Only ``close`` leaves
  it. ``damp`` may be called from any state, never raises, and is what every fault path ends in.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass, field

import numpy as np


class Lifecycle(enum.Enum):
    """Lifecycle states of a hardware backend."""

    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    DAMPING = "damping"
    FINALIZED = "finalized"


class HalError(RuntimeError):
    """A backend could not do what was asked (no link, refused, bad frame)."""


class HalStateError(HalError):
    """A call was made in a lifecycle state that does not allow it."""


@dataclass
class RobotState:
    """One measured state of the robot, in the joint order of the robot description.

    Attributes:
        timestamp: when the state was measured, seconds on the backend's clock (``time.monotonic`` for real time,
            simulated time in lockstep).
        q: joint positions (rad), shape (n,).
        dq: joint velocities (rad/s), shape (n,).
        tau_est: estimated joint torques (N·m), shape (n,).
        quat: IMU orientation quaternion (w, x, y, z), world-from-body.
        gyro: IMU angular velocity in the body frame (rad/s), shape (3,).
        accel: IMU specific force in the body frame (m/s²), shape (3,).
        foot_contact: per-foot contact flags when the backend knows them, else None.
        seq: a counter that increases with every fresh state (used by the stale-state watchdog).
        base_lin_vel: trunk linear velocity in the body frame (m/s) where the backend knows it (simulation: MuJoCo's
            truth), else None: a real robot measures no such thing, so a policy that reads it is refused there.
    """

    timestamp: float
    q: np.ndarray
    dq: np.ndarray
    tau_est: np.ndarray
    quat: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    foot_contact: np.ndarray | None = None
    seq: int = 0
    base_lin_vel: np.ndarray | None = None


@dataclass
class JointCommand:
    """Per-joint motor command: tau = tau_ff + kp (q - q_meas) + kd (dq - dq_meas), in description joint order."""

    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau_ff: np.ndarray

    @classmethod
    def damping(cls, n: int, kd: float) -> JointCommand:
        """The safe damping command: no stiffness, no feed-forward, velocity damped towards zero."""
        z = np.zeros(n)
        return cls(q=z.copy(), dq=z.copy(), kp=z.copy(), kd=np.full(n, float(kd)), tau_ff=z.copy())

    def is_finite(self) -> bool:
        """True when every field is finite."""
        return all(np.all(np.isfinite(a)) for a in (self.q, self.dq, self.kp, self.kd, self.tau_ff))


@dataclass
class HalInfo:
    """What a backend tells about itself once opened."""

    name: str
    joint_names: tuple[str, ...]
    state_rate_hz: float
    notes: dict = field(default_factory=dict)


class HardwareInterface(abc.ABC):
    """The small interface every backend (sim, go2, can) implements; the runtime loop only talks to this."""

    lifecycle: Lifecycle = Lifecycle.UNCONFIGURED
    last_fault: str | None = None
    """Why the backend damped on its own (its link watchdog, a motor error), for the runtime's fault report."""
    last_fault_t: float | None = None
    """When (``time.monotonic()``) it did, so a test or log can tell the backend's detection from the loop's."""

    @property
    @abc.abstractmethod
    def info(self) -> HalInfo:
        """Name, joint names (description order) and state rate."""

    @abc.abstractmethod
    def open(self) -> None:
        """Connect and start receiving state (UNCONFIGURED -> INACTIVE)."""

    @abc.abstractmethod
    def read(self) -> RobotState | None:
        """The latest state, or None when none has arrived yet. Never blocks for long."""

    @abc.abstractmethod
    def write(self, cmd: JointCommand) -> None:
        """Send a joint command (ACTIVE only)."""

    @abc.abstractmethod
    def enable(self) -> None:
        """Allow commands to reach the motors (INACTIVE -> ACTIVE); refuse with ``HalError`` when unsafe."""

    @abc.abstractmethod
    def damp(self) -> None:
        """Hold every motor in damping from any state. Must never raise."""

    @abc.abstractmethod
    def close(self) -> None:
        """Damp, disconnect and release resources (-> FINALIZED). Idempotent."""

    def __enter__(self) -> HardwareInterface:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
