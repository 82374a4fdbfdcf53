"""Reward terms: the paper's Table II plus a few listed extras, one small function per term.

Each function takes the step's ``RewardState`` and returns the *unweighted* term (N,). A term's function name is its
key in ``[rewards.scales]`` and its logged name ``reward/<name>``. The total is legged_gym's:
``sum_i w_i * r_i * dt``, clipped at 0 when ``only_positive`` (a step's reward is never negative, so surviving always
pays and penalties only shape how).

Table II (weight): lin_vel_tracking exp(-4|v_xy^cmd - v_xy|^2) (1.0), ang_vel_tracking exp(-4(w_z^cmd - w_z)^2) (0.5),
lin_vel_z v_z^2 (-2.0), ang_vel_xy |w_xy|^2 (-0.05), orientation |g_xy|^2 (-0.2), joint_acc |qdd|^2 (-2.5e-7),
joint_power sum |tau||qd| (-2e-5), body_height (h_des - h)^2 (-1.0), foot_clearance sum_k (p_des - p_z,k)^2 |v_xy,k|
(-0.01), action_rate |a_t - a_t-1|^2 (-0.01), smoothness |a_t - 2a_t-1 + a_t-2|^2 (-0.01), power_distribution
var(tau * qd)^2 (-1e-5).

Extras (CPU-scale shaping, not in the paper): feet_air_time, swing_height, stand_still. They are gait-clock free on
purpose: the contract's actor observation has no clock, so a reward keyed to a clock would pay for something the
actor cannot see.

Conventions: velocities in the trunk frame; "orientation" uses the x/y components of the projected gravity (its norm
is always 1, so the paper's |g|^2 can only mean the tilt part); heights are above the ground under the point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class RewardState:
    """Everything a reward term may read at one policy step, (N, ...) arrays."""

    dt: float  # policy step (s)
    command: np.ndarray  # (N, 3) vx, vy, wz
    lin_vel: np.ndarray  # (N, 3) trunk linear velocity, trunk frame
    ang_vel: np.ndarray  # (N, 3) trunk angular velocity, trunk frame
    gravity: np.ndarray  # (N, 3) projected gravity, trunk frame
    q: np.ndarray  # (N, n) joint positions
    dq: np.ndarray  # (N, n) joint velocities
    dq_prev: np.ndarray  # (N, n) joint velocities one policy step ago
    tau: np.ndarray  # (N, n) applied joint torques (last physics step)
    default_pose: np.ndarray  # (n,)
    base_height: np.ndarray  # (N,) trunk height above the ground
    height_target: float | np.ndarray  # the description's standing height (per env: (N,), with a family)
    foot_height: np.ndarray  # (N, nf) foot sphere bottom above the ground under it
    foot_vel_xy: np.ndarray  # (N, nf) horizontal foot speed
    contact: np.ndarray  # (N, nf) bool
    first_contact: np.ndarray  # (N, nf) bool: touchdown at this step
    air_time: np.ndarray  # (N, nf) time in the air so far (at a touchdown: the finished swing)
    action: np.ndarray  # (N, n) a_t (clipped)
    action_prev: np.ndarray  # (N, n) a_{t-1}
    action_prev2: np.ndarray  # (N, n) a_{t-2}
    # the reward parameters ([rewards] in base.toml; ``reward_params``)
    tracking_coef: float
    clearance_height: float | np.ndarray  # m (the config's value x the leg length; per env (N, 1))
    air_time_threshold: float
    max_swing_time: float
    power_distribution_exponent: float
    swing_gate: str = "lin"  # what swing_height is multiplied by: SWING_GATES


# ---- the paper's Table II --------------------------------------------------------------------------------------------
def lin_vel_tracking(s: RewardState) -> np.ndarray:
    err = np.sum((s.command[:, :2] - s.lin_vel[:, :2]) ** 2, axis=1)
    return np.exp(-s.tracking_coef * err)


def ang_vel_tracking(s: RewardState) -> np.ndarray:
    return np.exp(-s.tracking_coef * (s.command[:, 2] - s.ang_vel[:, 2]) ** 2)


def lin_vel_z(s: RewardState) -> np.ndarray:
    return s.lin_vel[:, 2] ** 2


def ang_vel_xy(s: RewardState) -> np.ndarray:
    return np.sum(s.ang_vel[:, :2] ** 2, axis=1)


def orientation(s: RewardState) -> np.ndarray:
    return np.sum(s.gravity[:, :2] ** 2, axis=1)


def joint_acc(s: RewardState) -> np.ndarray:
    return np.sum(((s.dq - s.dq_prev) / s.dt) ** 2, axis=1)


def joint_power(s: RewardState) -> np.ndarray:
    return np.sum(np.abs(s.tau) * np.abs(s.dq), axis=1)


def body_height(s: RewardState) -> np.ndarray:
    return (s.height_target - s.base_height) ** 2


def foot_clearance(s: RewardState) -> np.ndarray:
    return np.sum((s.clearance_height - s.foot_height) ** 2 * s.foot_vel_xy, axis=1)


def action_rate(s: RewardState) -> np.ndarray:
    return np.sum((s.action - s.action_prev) ** 2, axis=1)


def smoothness(s: RewardState) -> np.ndarray:
    return np.sum((s.action - 2.0 * s.action_prev + s.action_prev2) ** 2, axis=1)


def power_distribution(s: RewardState) -> np.ndarray:
    """var over joints of tau * dq, to the power 2 as Table II writes it (``power_distribution_exponent``)."""
    return np.var(s.tau * s.dq, axis=1) ** s.power_distribution_exponent


# ---- extras ----------------------------------------------------------------------------------------------------------
def _moving(s: RewardState) -> np.ndarray:
    return (np.linalg.norm(s.command[:, :2], axis=1) > 0.1) | (np.abs(s.command[:, 2]) > 0.1)


def feet_air_time(s: RewardState) -> np.ndarray:
    """legged_gym: at each touchdown, (swing time - threshold); only while a motion is commanded."""
    r = np.sum((s.air_time - s.air_time_threshold) * s.first_contact, axis=1)
    return r * _moving(s)


SWING_GATES = ("lin", "lin_ang")


def swing_height(s: RewardState) -> np.ndarray:
    """Mean over feet of min(h / h_des, 1) for feet in the air (< max_swing_time), times the tracking gate.

    Pays for lifting feet (the gait) without a clock. The cap stops a foot held up from paying forever; the product
    with the tracking term makes lifting feet pay only while the robot moves as commanded (ungated, a 2-minute
    probe learned to step in place instead of walking). Gate ``lin``: lin_vel_tracking only, so on a turn command
    (no linear velocity asked) high slow swings pay in full however slowly the robot turns; ``lin_ang``: times
    ang_vel_tracking too, so they pay only while it also turns as commanded.
    """
    lifted = (~s.contact) & (s.air_time < s.max_swing_time)
    h = np.clip(s.foot_height / s.clearance_height, 0.0, 1.0)
    gate = lin_vel_tracking(s)
    if s.swing_gate == "lin_ang":
        gate = gate * ang_vel_tracking(s)
    return np.mean(h * lifted, axis=1) * _moving(s) * gate


def stand_still(s: RewardState) -> np.ndarray:
    """Joint offset from the default pose when the command is zero: stand still, don't fidget."""
    return np.sum(np.abs(s.q - s.default_pose), axis=1) * ~_moving(s)


TERMS: dict[str, Callable[[RewardState], np.ndarray]] = {
    f.__name__: f
    for f in (
        lin_vel_tracking,
        ang_vel_tracking,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        joint_acc,
        joint_power,
        body_height,
        foot_clearance,
        action_rate,
        smoothness,
        power_distribution,
        feet_air_time,
        swing_height,
        stand_still,
    )
}
PAPER_TERMS = (
    "lin_vel_tracking",
    "ang_vel_tracking",
    "lin_vel_z",
    "ang_vel_xy",
    "orientation",
    "joint_acc",
    "joint_power",
    "body_height",
    "foot_clearance",
    "action_rate",
    "smoothness",
    "power_distribution",
)


def reward_params(cfg: dict, leg_length: float) -> dict[str, float | str]:
    """The RewardState parameters of a [rewards] config table (defaults: base.toml only; ``swing_gate`` "lin" when
    absent, as in the configs of runs from before it existed)."""
    gate = cfg.get("swing_gate", "lin")
    if gate not in SWING_GATES:
        raise ValueError(f"rewards.swing_gate must be one of {', '.join(SWING_GATES)}, got {gate!r}")
    return {
        "swing_gate": gate,
        "tracking_coef": float(cfg["tracking_coef"]),
        "clearance_height": float(cfg["clearance_height"]) * leg_length,
        "air_time_threshold": float(cfg["air_time_threshold"]),
        "max_swing_time": float(cfg["max_swing_time"]),
        "power_distribution_exponent": float(cfg["power_distribution_exponent"]),
    }


class RewardFunction:
    """The weighted sum of the configured terms; keeps the last step's per-term values for logging."""

    def __init__(self, cfg: dict) -> None:
        scales = cfg["scales"]
        unknown = [k for k in scales if k not in TERMS]
        if unknown:
            raise ValueError(f"unknown reward terms {unknown}; terms: {', '.join(TERMS)}")
        self.scales = {k: float(v) for k, v in scales.items() if float(v) != 0.0}
        self.names = list(self.scales)
        self.only_positive = bool(cfg["only_positive"])

    def __call__(self, s: RewardState) -> tuple[np.ndarray, np.ndarray]:
        """(total (N,), weighted terms (len(names), N)); both already multiplied by dt."""
        terms = np.stack([TERMS[k](s) * (w * s.dt) for k, w in self.scales.items()])
        total = terms.sum(axis=0)
        if self.only_positive:
            total = np.maximum(total, 0.0)
        return total, terms
