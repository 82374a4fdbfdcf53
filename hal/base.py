"""The hardware interface every backend implements, in the spirit of ros2_control's hardware interface.

A backend exposes declared state (``RobotState``) and command (``JointCommand``) interfaces, in the joint order of the
robot description it was opened for. The lifecycle belongs to this base class, as ros2_control's ``SystemInterface``
keeps transitions in the framework; a backend implements hooks and never checks or sets the state itself:

    UNCONFIGURED --open()--> INACTIVE --enable()--> ACTIVE
         |                      |                     |
         |                      +------ damp() -------+--> DAMPING   (latched)
         |                      |                     |       |
         +------ close() -------+------- close() -----+-------+--> FINALIZED   (close() from any state; idempotent)

* ``open``: UNCONFIGURED -> INACTIVE, via ``on_configure`` (connect, start receiving state).
* ``enable``: INACTIVE -> ACTIVE, via ``on_activate``, which may refuse with ``HalError`` (state stays INACTIVE).
* ``write``: ACTIVE only, via ``on_write``; ignored in DAMPING; a non-finite command damps and raises ``HalError``.
* ``damp``: INACTIVE / ACTIVE / DAMPING -> DAMPING via ``on_damp`` (before ``open`` and after ``close`` a no-op);
  never raises. Only ``close`` leaves DAMPING:
  there is no way back to ACTIVE, so a fault can never be undone by a later command.
* ``close``: damp (if ever enabled), then ``on_cleanup`` (disconnect, join threads), -> FINALIZED.

Every other call in the wrong state raises ``HalStateError``. INACTIVE, ACTIVE and DAMPING can all ``read`` state.
"""

from __future__ import annotations

import abc
import contextlib
import enum
import time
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
    close_damp_s: float = 0.0
    """How long ``close`` holds damping before ``on_cleanup`` disconnects (robot links: their republish period x N)."""
    last_fault_t: float | None = None
    """When (``time.monotonic()``) it did, so a test or log can tell the backend's detection from the loop's."""

    @property
    @abc.abstractmethod
    def info(self) -> HalInfo:
        """Name, joint names (description order) and state rate."""

    @abc.abstractmethod
    def read(self) -> RobotState | None:
        """The latest state, or None when none has arrived yet. Never blocks for long."""

    # ---- the lifecycle: final, owned here ----------------------------------------------------------------------------
    def open(self) -> None:
        """Connect and start receiving state (UNCONFIGURED -> INACTIVE)."""
        self._require("open", Lifecycle.UNCONFIGURED)
        self.on_configure()
        self.lifecycle = Lifecycle.INACTIVE

    def enable(self) -> None:
        """Allow commands to reach the motors (INACTIVE -> ACTIVE); ``HalError`` when the backend refuses."""
        self._require("enable", Lifecycle.INACTIVE)
        self.on_activate()
        with self._lifecycle_guard():
            if self.lifecycle is not Lifecycle.INACTIVE:  # a watchdog damped while on_activate ran: stay damped
                raise HalError(f"the backend went to {self.lifecycle.value} while enabling; motors not enabled")
            self.lifecycle = Lifecycle.ACTIVE

    def write(self, cmd: JointCommand) -> None:
        """Send a joint command (ACTIVE only; ignored while DAMPING)."""
        if self.lifecycle is Lifecycle.DAMPING:
            return  # damping latches: only close() leaves it
        if self.lifecycle is not Lifecycle.ACTIVE:
            raise HalStateError(f"write() in state {self.lifecycle.value}: call enable() first")
        if not cmd.is_finite():
            self.last_fault, self.last_fault_t = "write() got a non-finite command", time.monotonic()
            self.damp()
            raise HalError("refused a non-finite command; the HAL is now damping")
        self.on_write(cmd)

    def damp(self) -> None:
        """Hold every motor in damping, from any state. Never raises: it is where every fault path ends. Before
        ``open`` and after ``close`` nothing is connected, so there is nothing to damp and the state stays."""
        if self.lifecycle in (Lifecycle.UNCONFIGURED, Lifecycle.FINALIZED):
            return
        try:
            with self._lifecycle_guard():
                try:
                    self.on_damp()
                finally:
                    self.lifecycle = Lifecycle.DAMPING
        except Exception as e:  # noqa: BLE001  a failing link must not stop the caller's own shutdown
            self.last_fault = self.last_fault or f"damp failed: {type(e).__name__}: {e}"
            self.last_fault_t = self.last_fault_t or time.monotonic()

    def close(self) -> None:
        """Damp the motors if they were ever enabled, disconnect, release resources (-> FINALIZED). Idempotent."""
        if self.lifecycle is Lifecycle.FINALIZED:
            return
        if self.lifecycle in (Lifecycle.ACTIVE, Lifecycle.DAMPING):
            self.damp()
            # a robot link keeps sending the damping frame meanwhile, so the motors hold it before the link goes
            time.sleep(self.close_damp_s)
        try:
            self.on_cleanup()
        finally:
            self.lifecycle = Lifecycle.FINALIZED

    def _lifecycle_guard(self) -> contextlib.AbstractContextManager[object]:
        """The lock transitions happen under. A backend whose own threads read ``lifecycle`` (a republish loop, a
        watchdog) returns its reentrant lock, so they never act on a half-done transition. Default: none."""
        return contextlib.nullcontext()

    def _require(self, call: str, state: Lifecycle) -> None:
        if self.lifecycle is not state:
            raise HalStateError(f"{call}() in state {self.lifecycle.value} (needs {state.value})")

    # ---- hooks: what a backend implements ----------------------------------------------------------------------------
    @abc.abstractmethod
    def on_configure(self) -> None:
        """Connect and start receiving state; raise ``HalError`` when that is impossible."""

    def on_activate(self) -> None:
        """Checks before the motors take commands (a second controller, no fresh state); raise ``HalError`` to
        refuse. Default: nothing to check."""
        return None

    @abc.abstractmethod
    def on_write(self, cmd: JointCommand) -> None:
        """Forward a finite command to the motors (the backend may still refuse its shape or its gains)."""

    @abc.abstractmethod
    def on_damp(self) -> None:
        """Put every motor in damping (kp = 0, kd > 0) as far as the link allows (INACTIVE, ACTIVE or DAMPING;
        ``lifecycle`` still holds the state it is called in)."""

    def on_cleanup(self) -> None:
        """Disconnect and release resources (after ``on_damp``). Default: nothing to release."""
        return None

    def __enter__(self) -> HardwareInterface:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
