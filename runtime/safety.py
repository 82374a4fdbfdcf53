"""Safety limits and fault checks of the control loop.

Two kinds of protection, both configurable (``SafetyConfig``) and counted whenever they act:

* **limits** reshape a joint target and the loop goes on: the joint range (with a margin), a per-tick target step,
  and a torque estimate |kp (q* - q)| <= torque_limit * torque_fraction;
* **faults** end the run in DAMP: non-finite state or policy output, tilt beyond ``max_tilt_deg`` (from the projected
  gravity), a joint faster than ``velocity_fraction`` of its limit, stale state, loop overrun.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from unilegs.checks import number
from unilegs.contract import MAX_TARGET_STEP, TargetLimits, projected_gravity
from unilegs.hal.base import RobotState
from unilegs.robot import JOINT_MARGIN, RobotDescription


@dataclass
class SafetyConfig:
    """Every threshold of the loop's protections."""

    joint_margin: float = JOINT_MARGIN
    """rad kept clear of each joint's mechanical limit."""
    max_target_step: float = MAX_TARGET_STEP
    """rad a joint target may move in one control tick (the contract's value: training applies the same clamp)."""
    torque_fraction: float = 1.0
    """|kp (q* - q)| is held at or below this fraction of the joint's torque limit."""
    velocity_fraction: float = 1.2
    """DAMP when any |dq| exceeds this fraction of the joint's velocity limit."""
    max_tilt_deg: float = 60.0
    """DAMP when the trunk tilts further than this from upright (STAND and WALK)."""
    stale_state_s: float = 0.1
    """DAMP when no fresh state arrived for this long (5 ticks at 50 Hz; the Unitree SDK's own default is 1 s)."""
    overrun_s: float | None = None
    """DAMP when a tick starts this late (default: 2.5 control periods, 50 ms at 50 Hz). The HAL keeps republishing the
    last target in between (Go2: 500 Hz), so a single late tick is not dangerous; a loop that stalls for several is."""
    command_timeout_s: float = 0.5
    """A streamed velocity command older than this is replaced by zero."""

    def __post_init__(self) -> None:
        # every threshold finite and in a stated range: a NaN compares false with everything and would switch its
        # check off (``--max-tilt nan`` once let a frozen state run on), a tilt over 90 deg means upside down
        number("joint_margin", self.joint_margin, 0.0, 0.5, unit="rad")
        number("max_target_step", self.max_target_step, 0.0, 10.0, lo_open=True, unit="rad")
        number("torque_fraction", self.torque_fraction, 0.0, 1.0, lo_open=True)
        number("velocity_fraction", self.velocity_fraction, 0.0, 10.0, lo_open=True)
        number("max_tilt_deg", self.max_tilt_deg, 0.0, 90.0, lo_open=True, unit="deg")
        number("stale_state_s", self.stale_state_s, 0.0, 10.0, lo_open=True, unit="s")
        if self.overrun_s is not None:
            number("overrun_s", self.overrun_s, 0.0, 10.0, lo_open=True, unit="s")
        number("command_timeout_s", self.command_timeout_s, 0.0, 60.0, lo_open=True, unit="s")


@dataclass
class Fault:
    """Why the loop went to DAMP."""

    kind: str
    detail: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}"


@dataclass
class SafetyFilter:
    """Clamps joint targets and reports faults for one robot."""

    desc: RobotDescription
    config: SafetyConfig = field(default_factory=SafetyConfig)
    counts: Counter = field(default_factory=Counter)
    acted: dict[str, int] = field(default_factory=dict)
    """The limits that acted in the last ``clamp_targets`` call, with how many joints each clamped."""

    def __post_init__(self) -> None:
        c = self.config
        # the contract's limiter, the one the training env applies: the policy learned under the same clamps
        self.limits = TargetLimits.from_robot(self.desc, c.joint_margin, c.torque_fraction, c.max_target_step)
        self.lower, self.upper, self.tau_max = self.limits.lower, self.limits.upper, self.limits.tau_max
        self.dq_max = self.desc.velocity_limit * self.config.velocity_fraction
        self.cos_tilt = math.cos(math.radians(self.config.max_tilt_deg))

    def clamp_targets(self, q_target: np.ndarray, prev_target: np.ndarray, q: np.ndarray, kp: np.ndarray) -> np.ndarray:
        """Apply the three target limits and count the joints each one clamped (``acted``, ``counts``)."""
        out, self.acted = self.limit_targets(q_target, prev_target, q, kp)
        self.counts.update(self.acted)
        return out

    def limit_targets(
        self, q_target: np.ndarray, prev_target: np.ndarray, q: np.ndarray, kp: np.ndarray
    ) -> tuple[np.ndarray, dict[str, int]]:
        """The three target limits in order of authority (range last: it is the hard wall), and how many joints each
        clamped; changes nothing in the filter."""
        return self.limits.apply_counted(q_target, prev_target, q, kp)

    def check_state(self, state: RobotState, check_tilt: bool) -> Fault | None:
        """A fault in this state, or None."""
        # Fast path, every tick: a NaN or inf anywhere makes the total non-finite. Only then are the fields checked
        # one by one, to name the field (finite values whose sum overflows are not a fault).
        total = float(state.q.sum()) + float(state.dq.sum()) + float(state.quat.sum()) + float(state.gyro.sum())
        if not math.isfinite(total):
            for name in ("q", "dq", "quat", "gyro"):
                if not np.all(np.isfinite(getattr(state, name))):
                    return Fault("nan_state", f"non-finite {name} in robot state")
        over = np.abs(state.dq) > self.dq_max
        if np.any(over):
            j = int(np.argmax(over))
            return Fault(
                "joint_velocity", f"{self.desc.joint_names[j]} at {state.dq[j]:.1f} rad/s (limit {self.dq_max[j]:.1f})"
            )
        if check_tilt:
            gz = projected_gravity(state.quat)[2]
            if gz > -self.cos_tilt:
                tilt = math.degrees(math.acos(float(np.clip(-gz, -1.0, 1.0))))
                return Fault("tilt", f"trunk tilted {tilt:.0f} deg (limit {self.config.max_tilt_deg:.0f})")
        return None
