"""The observation/action contract shared by training, export and the runtime. Written once, imported by all.

Observation frame (the paper's Table I, actor side), in this order, each term scaled then the whole frame clipped:

    ====================  =========  ===========================================
    term                  size       scale
    ====================  =========  ===========================================
    base_ang_vel          3          0.25        gyro, body frame (rad/s)
    projected_gravity     3          1.0         R^T (0, 0, -1); (0, 0, -1) upright
    command               3          (2, 2, 0.25) vx, vy (m/s), wz (rad/s)
    joint_pos             n          1.0         q - default_pose (rad)
    joint_vel             n          0.05        dq (rad/s)
    prev_action           n          1.0         the last action a in [-1, 1]
    ====================  =========  ===========================================

History: H = 5 frames, ordered **oldest first, newest last**, concatenated frame by frame (frame-major):
``obs = [frame(t-4), frame(t-3), frame(t-2), frame(t-1), frame(t)]``, length H * (9 + 3n). On reset, every slot is
filled with the first frame (no zeros: a zero frame would claim the robot is weightless and lying still).

Action: a in [-1, 1]^n (clipped), mapped to joint targets ``q_target = q_center + a * q_range``; center and range come
from each joint's action range in the robot description. Targets are tracked by PD at every physics step:
``tau = clip(tau_ff + kp (q_target - q) + kd (dq_target - dq), -tau_max, tau_max)``.

The same numbers travel in the ONNX file's metadata (``contract_metadata``), and the runtime refuses a policy whose
metadata does not match the robot it is about to drive (``check_policy_metadata``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from unilegs.robot import JOINT_MARGIN, RobotDescription, target_bounds

CONTRACT_VERSION = 1
HISTORY_LENGTH = 5
OBS_CLIP = 100.0
COMMAND_SCALE = (2.0, 2.0, 0.25)
TERM_SCALES = {
    "base_ang_vel": 0.25,
    "projected_gravity": 1.0,
    "command": COMMAND_SCALE,
    "joint_pos": 1.0,
    "joint_vel": 0.05,
    "prev_action": 1.0,
}
HISTORY_ORDER = "oldest_first"
MAX_TARGET_STEP = 0.35
"""rad a joint target may move per control tick: the runtime clamps to it, so training must step under it too."""


class ContractError(ValueError):
    """A policy, observation or metadata does not match the contract of the robot it is used with."""


class Stacked:
    """Sizes of an observation of ``history`` frames of ``terms`` ((name, size) pairs); shared by every layout."""

    terms: tuple[tuple[str, int], ...]
    history: int

    @property
    def frame_size(self) -> int:
        return sum(size for _, size in self.terms)

    @property
    def size(self) -> int:
        return self.history * self.frame_size


@dataclass(frozen=True)
class ObservationLayout(Stacked):
    """Where each term sits in one frame, and how frames are stacked."""

    num_joints: int
    history: int = HISTORY_LENGTH
    terms: tuple[tuple[str, int], ...] = field(init=False)

    def __post_init__(self) -> None:
        n = self.num_joints
        object.__setattr__(
            self,
            "terms",
            (
                ("base_ang_vel", 3),
                ("projected_gravity", 3),
                ("command", 3),
                ("joint_pos", n),
                ("joint_vel", n),
                ("prev_action", n),
            ),
        )

    def slices(self) -> dict[str, slice]:
        """Slice of each term inside one frame."""
        out, start = {}, 0
        for name, size in self.terms:
            out[name] = slice(start, start + size)
            start += size
        return out

    def scale_vector(self) -> np.ndarray:
        """Per-element scale of one frame."""
        parts = []
        for name, size in self.terms:
            parts.append(np.broadcast_to(np.asarray(TERM_SCALES[name], dtype=np.float64), (size,)))
        return np.concatenate(parts)


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """Gravity direction in the body frame, R(q)^T (0, 0, -1), for quaternions (..., 4) in (w, x, y, z) order."""
    if quat_wxyz.ndim == 1 and quat_wxyz.dtype == np.float64:
        # One state (the runtime, every tick): Python floats, one array at the end. The same IEEE double operations
        # in the same order as the batched path, so the result is bit-identical, for a tenth of the numpy calls.
        w, x, y, z = quat_wxyz.tolist()
        return np.array([2.0 * (w * y - x * z), -2.0 * (w * x + y * z), -(1.0 - 2.0 * (x * x + y * y))])
    w, x, y, z = (quat_wxyz[..., i] for i in range(4))
    return np.stack([2.0 * (w * y - x * z), -2.0 * (w * x + y * z), -(1.0 - 2.0 * (x * x + y * y))], axis=-1)


def observation_frame(
    base_ang_vel: np.ndarray,
    quat_wxyz: np.ndarray,
    command: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    prev_action: np.ndarray,
    default_pose: np.ndarray,
    scale: np.ndarray | None = None,
) -> np.ndarray:
    """One scaled, clipped observation frame; works on single states (n,) and batches (N, n) alike."""
    frame = np.concatenate(
        [base_ang_vel, projected_gravity(quat_wxyz), command, q - default_pose, dq, prev_action], axis=-1
    )
    if scale is None:
        scale = ObservationLayout(q.shape[-1]).scale_vector()
    return np.clip(frame * scale, -OBS_CLIP, OBS_CLIP)


class ObservationHistory:
    """H frames per environment, oldest first; ``reset`` fills every slot with the given frame.

    Storage is (N, H, F) float32 so that ``flat()`` is a view, not a copy, and feeds the policy directly.
    """

    def __init__(self, num_envs: int, layout: ObservationLayout) -> None:
        self.layout = layout
        self.buffer = np.zeros((num_envs, layout.history, layout.frame_size), dtype=np.float32)

    def reset(self, frame: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Fill the whole history of ``ids`` (all envs when None) with ``frame`` (len(ids), F)."""
        sel = slice(None) if ids is None else ids
        self.buffer[sel] = np.asarray(frame, dtype=np.float32)[:, None, :]

    def push(self, frame: np.ndarray) -> None:
        """Append the newest frame (N, F) and drop the oldest."""
        self.buffer[:, :-1] = self.buffer[:, 1:]
        self.buffer[:, -1] = frame

    def flat(self) -> np.ndarray:
        """(N, H * F), oldest frame first."""
        return self.buffer.reshape(self.buffer.shape[0], -1)


@dataclass(frozen=True)
class ActionMapping:
    """a in [-1, 1] <-> joint position targets, per joint: q_target = q_center + a * q_range."""

    q_center: np.ndarray
    q_range: np.ndarray

    @classmethod
    def from_robot(cls, desc: RobotDescription) -> ActionMapping:
        return cls(desc.q_center, desc.q_range)

    def to_targets(self, action: np.ndarray) -> np.ndarray:
        return self.q_center + np.clip(action, -1.0, 1.0) * self.q_range

    def to_action(self, q_target: np.ndarray) -> np.ndarray:
        return np.clip((q_target - self.q_center) / self.q_range, -1.0, 1.0)


@dataclass(frozen=True)
class TargetLimits:
    """The one joint-target limiter, applied by the training env at every policy step and by the runtime's safety
    filter at every tick, in order of authority (the range last: it is the hard wall):

    1. ``target_step``: at most ``max_step`` rad from the previous target;
    2. ``torque_estimate``: |kp (q* - q)| <= ``tau_max`` (with the nominal kp: what the controller knows);
    3. ``joint_range``: inside the joint range minus ``JOINT_MARGIN``.

    Works on (n,) or (N, n) arrays. ``unilegs.robot`` refuses an action range that reaches into the margin, so a
    policy's full range is always reachable.
    """

    lower: np.ndarray
    upper: np.ndarray
    tau_max: np.ndarray
    max_step: float = MAX_TARGET_STEP
    NAMES = ("target_step", "torque_estimate", "joint_range")

    @classmethod
    def from_robot(
        cls,
        desc: RobotDescription,
        margin: float = JOINT_MARGIN,
        torque_fraction: float = 1.0,
        max_step: float = MAX_TARGET_STEP,
    ) -> TargetLimits:
        lower, upper = target_bounds(desc.joint_lower, desc.joint_upper, margin)
        return cls(lower, upper, desc.torque_limit * torque_fraction, float(max_step))

    def bounds(
        self, prev_target: np.ndarray, q: np.ndarray, kp: np.ndarray | float
    ) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """(lo, hi) of each limit, in the order they are applied."""
        kp = np.asarray(kp, dtype=float)
        band = np.where(kp > 0, self.tau_max / np.maximum(kp, 1e-9), np.inf)
        return (
            (prev_target - self.max_step, prev_target + self.max_step),
            (q - band, q + band),
            (self.lower, self.upper),
        )

    def apply(self, q_target: np.ndarray, prev_target: np.ndarray, q: np.ndarray, kp: np.ndarray | float) -> np.ndarray:
        out = q_target
        for lo, hi in self.bounds(prev_target, q, kp):
            out = np.minimum(np.maximum(out, lo), hi)
        return out

    def apply_counted(
        self, q_target: np.ndarray, prev_target: np.ndarray, q: np.ndarray, kp: np.ndarray | float
    ) -> tuple[np.ndarray, dict[str, int]]:
        """``apply`` and, per limit that acted, how many joints it clamped (the runtime logs them)."""
        acted: dict[str, int] = {}
        out = q_target
        for name, (lo, hi) in zip(self.NAMES, self.bounds(prev_target, q, kp), strict=True):
            clamped = np.minimum(np.maximum(out, lo), hi)
            changed = int(np.count_nonzero(clamped != out))
            if changed:
                acted[name] = changed
            out = clamped
        return out, acted


def pd_torque(
    q_target: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    kp: np.ndarray | float,
    kd: np.ndarray | float,
    torque_limit: np.ndarray,
    dq_target: np.ndarray | float = 0.0,
    tau_ff: np.ndarray | float = 0.0,
) -> np.ndarray:
    """The motor driver's PD law, saturated at the torque limit (what a real motor can give)."""
    tau = tau_ff + kp * (q_target - q) + kd * (dq_target - dq)
    return np.clip(tau, -torque_limit, torque_limit)


# ---- metadata carried by an exported policy ------------------------------------------------------------------------
def contract_metadata(desc: RobotDescription, layout: ObservationLayout | None = None) -> dict[str, str]:
    """The ``unilegs.*`` ONNX metadata entries for a policy that drives ``desc`` (JSON strings, full precision)."""
    layout = layout or ObservationLayout(desc.num_joints)
    entries = {
        "contract_version": CONTRACT_VERSION,
        "robot": desc.name,
        "joint_names": list(desc.joint_names),
        "obs_terms": [[name, size] for name, size in layout.terms],
        "obs_scales": {k: v for k, v in TERM_SCALES.items()},
        "obs_clip": OBS_CLIP,
        "obs_size": layout.size,
        "history": layout.history,
        "history_order": HISTORY_ORDER,
        "default_pose": desc.default_pose.tolist(),
        "action_center": desc.q_center.tolist(),
        "action_range": desc.q_range.tolist(),
        "kp": desc.kp,
        "kd": desc.kd,
        "control_hz": desc.control_hz,
        "physics_hz": desc.physics_hz,
    }
    return {f"unilegs.{k}": json.dumps(v) for k, v in entries.items()}


def parse_metadata(meta: dict[str, str]) -> dict:
    """Decode ``unilegs.*`` entries; raises ContractError when the file carries no UniLegs contract."""
    out = {}
    for key, value in meta.items():
        if key.startswith("unilegs."):
            try:
                out[key[len("unilegs.") :]] = json.loads(value)
            except json.JSONDecodeError as e:
                raise ContractError(f"metadata entry {key} is not valid JSON: {e}") from e
    if "contract_version" not in out:
        raise ContractError("the policy carries no UniLegs contract metadata (export it with unilegs-export)")
    return out


def _numbers(value: object) -> np.ndarray | None:
    """A metadata value as a float array, or None where it is not numbers (a string, a ragged list)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def check_policy_metadata(meta: dict, desc: RobotDescription, atol: float = 1e-6) -> None:
    """Refuse a policy that was not made for this robot: every mismatch is listed in one error."""
    if meta.get("contract_version") != CONTRACT_VERSION:
        raise ContractError(f"policy contract version {meta.get('contract_version')} != runtime's {CONTRACT_VERSION}")
    expected = parse_metadata(contract_metadata(desc))
    problems = []
    for key in ("robot", "joint_names", "obs_terms", "history", "history_order", "obs_size"):
        if meta.get(key) != expected[key]:
            problems.append(f"{key}: policy has {meta.get(key)!r}, robot {desc.name!r} needs {expected[key]!r}")
    for key in ("default_pose", "action_center", "action_range", "kp", "kd", "control_hz", "obs_clip"):
        got, want = _numbers(meta.get(key, np.nan)), np.asarray(expected[key], dtype=float)
        if got is None or got.shape != want.shape or not np.allclose(got, want, atol=atol):
            problems.append(f"{key}: policy has {meta.get(key)!r}, robot {desc.name!r} needs {expected[key]!r}")
    got_scales = meta.get("obs_scales", {})
    if not isinstance(got_scales, dict):
        problems.append(f"obs_scales: policy has {got_scales!r}, not a table of term -> scale")
        got_scales = {}
    for name, scale in expected["obs_scales"].items():
        got = _numbers(got_scales.get(name, np.nan))
        if got is None or got.shape != np.shape(scale) or not np.allclose(got, np.asarray(scale, dtype=float)):
            problems.append(f"obs_scales.{name}: policy has {got_scales.get(name)!r}, runtime uses {scale!r}")
    if problems:
        raise ContractError(f"policy does not match robot {desc.name!r}:\n  - " + "\n  - ".join(problems))


def initial_action(desc: RobotDescription) -> np.ndarray:
    """The 'previous action' at the start of an episode or of WALK: the action that holds the default pose."""
    return ActionMapping.from_robot(desc).to_action(desc.default_pose)
