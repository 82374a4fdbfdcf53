"""Morphology-agnostic students: a Transformer over joint tokens (the paper's) and an MLP baseline.

Both read the contract's flat observation of any robot (H frames of [ang_vel, gravity, command, q - q0, dq, a_prev])
plus a **morphology descriptor derived from the robot description**: per joint its hip position in the trunk frame,
axis, place in the leg, link length, joint and action ranges, default angle, gains; per robot its trunk size, mass,
leg count and standing height. Never a robot ID, so an unseen robot (Go2) still gets a meaningful input. Torque and
velocity limits are left out on purpose: with five training robots they worked as a robot ID (see
``augment_descriptors``).

* ``TransformerStudent``: one token per joint (its 3·H proprioceptive history + its descriptor) and one base token
  (the 9·H base history + the trunk descriptor), embedding 256, 8 heads of 32, 3 encoder layers, a per-joint action
  head; padding masks let one batch mix 12-, 18- and 24-joint robots.
* ``MLPStudent``: [768, 1024, 1024, 512] with ReLU over the observation padded to the largest robot, concatenated with
  the flattened, padded descriptor.

``RobotPolicy`` bakes one robot's descriptor into either student, so the exported ONNX file takes only ``obs``.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import torch
from torch import nn

from unilegs.contract import HISTORY_LENGTH
from unilegs.robot import RobotDescription

MAX_JOINTS = 24
# descriptor layouts, in column order: (field, width); column groups below are derived from them by name
JOINT_DESC_FIELDS = (
    ("hip_xy", 2),
    ("hip_z", 1),
    ("axis", 3),
    ("place_in_leg", 3),
    ("link_length", 1),
    ("joint_range", 2),
    ("action_range", 2),
    ("default", 1),
    ("kp", 1),
    ("kd", 1),
)
BASE_DESC_FIELDS = (("trunk_size", 3), ("mass", 1), ("leg_count", 1), ("base_height", 1))
JOINT_DESC_SIZE = sum(w for _, w in JOINT_DESC_FIELDS)
BASE_DESC_SIZE = sum(w for _, w in BASE_DESC_FIELDS)
JOINT_OBS_SIZE = 3 * HISTORY_LENGTH
BASE_OBS_SIZE = 9 * HISTORY_LENGTH


# ---- morphology descriptors --------------------------------------------------------------------------------------
def joint_descriptor(desc: RobotDescription) -> np.ndarray:
    """(n, JOINT_DESC_SIZE) physical description of every joint, roughly unit-scaled."""
    rows = []
    for leg in desc.legs:
        links = (float(np.linalg.norm(leg.hip_to_thigh)), leg.thigh_length, leg.calf_length)
        for k, j in enumerate(leg.joints):
            place = np.eye(3)[k]
            center, half = 0.5 * (j.action_lower + j.action_upper), 0.5 * (j.action_upper - j.action_lower)
            rows.append(
                np.concatenate(
                    [
                        np.asarray(leg.origin) / 0.3,
                        np.asarray(j.axis),
                        place,
                        [links[k] / 0.3],
                        np.clip([j.lower, j.upper], -math.pi, math.pi) / math.pi,
                        [center, half],
                        [j.default],
                        [desc.kp / 50.0, desc.kd],
                    ]
                )
            )
    out = np.asarray(rows, dtype=np.float32)
    assert out.shape[1] == JOINT_DESC_SIZE
    return out


def base_descriptor(desc: RobotDescription) -> np.ndarray:
    """(BASE_DESC_SIZE,) trunk size, mass, leg count and standing height."""
    return np.concatenate(
        [np.asarray(desc.trunk_size) / 0.5, [desc.total_mass / 30.0, desc.num_legs / 8.0, desc.base_height / 0.4]]
    ).astype(np.float32)


# ---- descriptor augmentation (training only) ------------------------------------------------------------------------
# Five training robots are five points in descriptor space, so a student can key on any column that happens to tell
# them apart. Measured: the Transformer read the torque/velocity limits as a robot ID (Go2's hip and thigh carry the
# hexapod's 23.7 Nm / 30 rad/s): on Go2 it fell in 6 of 8 episodes, and walked (0 falls) with only those two columns
# replaced by A1's. Jittering the descriptor during distillation spreads each robot over a neighbourhood, so the
# student must respond smoothly to it, and an unseen robot lands inside what it has seen. The jitter alone (x0.67-1.49)
# did not stop the limits working as an ID (Go2 still fell in 3 of 8 episodes, none with A1's limits), so the limits
# are not in the descriptor at all: they bound the motors, they do not shape the gait.
def _columns(fields: tuple[tuple[str, int], ...], *names: str) -> list[int]:
    """Column indices of the named fields of a descriptor layout."""
    out: list[int] = []
    start = 0
    for name, width in fields:
        if name in names:
            out += range(start, start + width)
        start += width
    return out


JOINT_SCALE_COLUMNS = _columns(JOINT_DESC_FIELDS, "link_length", "kp", "kd")  # log-uniform factor
JOINT_OFFSET_COLUMNS = _columns(JOINT_DESC_FIELDS, "hip_xy", "joint_range", "action_range", "default")  # + noise
BASE_SCALE_COLUMNS = _columns(BASE_DESC_FIELDS, "trunk_size", "mass", "base_height")  # leg count stays exact


def augment_descriptors(
    base_desc: torch.Tensor, joint_desc: torch.Tensor, strength: float, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample jitter of (B, 6) / (B, J, 17) descriptors: magnitudes times exp(U(-s, s)), positions and angles
    plus N(0, (s/10)^2) in their unit-scaled form (s = 0.4: x0.67..1.49, ~1.2 cm, ~0.1 rad). One-hot columns
    (axis, place in the leg) and the leg count are left exact. ``strength`` 0 returns the inputs."""
    if strength <= 0:
        return base_desc, joint_desc
    b, j, _ = joint_desc.shape

    dev = joint_desc.device

    def uniform(*shape):
        return (torch.rand(*shape, generator=generator, device=dev) * 2 - 1) * strength

    jd = joint_desc.clone()
    jd[:, :, JOINT_SCALE_COLUMNS] *= torch.exp(uniform(b, j, len(JOINT_SCALE_COLUMNS)))
    noise = torch.randn(b, j, len(JOINT_OFFSET_COLUMNS), generator=generator, device=dev)
    jd[:, :, JOINT_OFFSET_COLUMNS] += noise * strength / 10
    bd = base_desc.clone()
    bd[:, BASE_SCALE_COLUMNS] *= torch.exp(uniform(b, len(BASE_SCALE_COLUMNS)))
    return bd, jd


# ---- observation -> tokens (pure tensor ops: exportable) ----------------------------------------------------------
def split_observation(obs: torch.Tensor, num_joints: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat contract obs (B, H*(9+3n)) -> base history (B, 9H) and per-joint history (B, n, 3H)."""
    b = obs.shape[0]
    frames = obs.reshape(b, HISTORY_LENGTH, 9 + 3 * num_joints)
    base = frames[:, :, :9].reshape(b, BASE_OBS_SIZE)
    joints = frames[:, :, 9:].reshape(b, HISTORY_LENGTH, 3, num_joints)  # term-major inside a frame
    joints = joints.permute(0, 3, 1, 2).reshape(b, num_joints, JOINT_OBS_SIZE)
    return base, joints


class TransformerStudent(nn.Module):
    """Joint-token Transformer (d=256, 8 heads, 3 layers, feed-forward 1280 for parameter parity with the MLP)."""

    def __init__(self, d_model: int = 256, heads: int = 8, layers: int = 3, ff: int = 1280) -> None:
        super().__init__()
        self.kind = "transformer"
        self.hparams = {"d_model": d_model, "heads": heads, "layers": layers, "ff": ff}
        self.joint_embed = nn.Sequential(
            nn.Linear(JOINT_OBS_SIZE + JOINT_DESC_SIZE, d_model), nn.GELU(), nn.Linear(d_model, d_model)
        )
        self.base_embed = nn.Sequential(
            nn.Linear(BASE_OBS_SIZE + BASE_DESC_SIZE, d_model), nn.GELU(), nn.Linear(d_model, d_model)
        )
        layer = nn.TransformerEncoderLayer(
            d_model, heads, ff, dropout=0.0, batch_first=True, norm_first=True, activation="gelu"
        )
        # enable_nested_tensor=False: the nested fast path zeroes padded tokens, which ONNX would not reproduce
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d_model)
        self.head = nn.Sequential(nn.Linear(d_model, d_model // 2), nn.GELU(), nn.Linear(d_model // 2, 1))

    def forward(
        self,
        base_obs: torch.Tensor,
        joint_obs: torch.Tensor,
        base_desc: torch.Tensor,
        joint_desc: torch.Tensor,
        pad_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Actions (B, J). ``pad_mask`` (B, J) is True at padded joints (their outputs are meaningless)."""
        joints = self.joint_embed(torch.cat([joint_obs, joint_desc], dim=-1))
        base = self.base_embed(torch.cat([base_obs, base_desc], dim=-1)).unsqueeze(1)
        tokens = torch.cat([base, joints], dim=1)
        mask = None
        if pad_mask is not None:
            mask = torch.cat([torch.zeros_like(pad_mask[:, :1]), pad_mask], dim=1)
        h = self.norm(self.encoder(tokens, src_key_padding_mask=mask))
        return self.head(h[:, 1:]).squeeze(-1)


class MLPStudent(nn.Module):
    """[768, 1024, 1024, 512] ReLU MLP over padded observation + descriptor."""

    def __init__(self, hidden: tuple[int, ...] = (768, 1024, 1024, 512)) -> None:
        super().__init__()
        self.kind = "mlp"
        self.hparams = {"hidden": list(hidden)}
        size = BASE_OBS_SIZE + MAX_JOINTS * JOINT_OBS_SIZE + BASE_DESC_SIZE + MAX_JOINTS * (JOINT_DESC_SIZE + 1)
        layers: list[nn.Module] = []
        for h in hidden:
            layers += [nn.Linear(size, h), nn.ReLU()]
            size = h
        layers.append(nn.Linear(size, MAX_JOINTS))
        self.net = nn.Sequential(*layers)

    def forward(
        self,
        base_obs: torch.Tensor,
        joint_obs: torch.Tensor,
        base_desc: torch.Tensor,
        joint_desc: torch.Tensor,
        pad_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        b, j = joint_obs.shape[:2]
        pad = MAX_JOINTS - j
        valid = torch.ones(b, j, 1, dtype=joint_obs.dtype) if pad_mask is None else (~pad_mask).unsqueeze(-1).float()
        jo = torch.nn.functional.pad(joint_obs * valid, (0, 0, 0, pad))
        jd = torch.nn.functional.pad(torch.cat([joint_desc * valid, valid], dim=-1), (0, 0, 0, pad))
        x = torch.cat([base_obs, jo.reshape(b, -1), base_desc, jd.reshape(b, -1)], dim=-1)
        return self.net(x)[:, :j]


STUDENTS = {"transformer": TransformerStudent, "mlp": MLPStudent}


def make_student(kind: str, **hparams) -> nn.Module:
    if kind not in STUDENTS:
        raise ValueError(f"unknown student kind {kind!r}; choose from {sorted(STUDENTS)}")
    return STUDENTS[kind](**hparams)


STUDENT_FORMAT = "unilegs-student"


class CheckpointError(ValueError):
    """The checkpoint is missing, unreadable, or not a student checkpoint."""


def is_unsafe_pickle(e: Exception) -> bool:
    """``torch.load(weights_only=True)`` refused a global (an object that could run code), rather than bytes that are
    no checkpoint at all ("Unsupported operand")."""
    return isinstance(e, pickle.UnpicklingError) and "GLOBAL" in str(e)


def load_error_line(e: Exception) -> str:
    """torch's load errors in one line (its weights_only text is a paragraph; the cause follows 'error:')."""
    text = str(e)
    if "WeightsUnpickler error:" in text:
        text = text.split("WeightsUnpickler error:", 1)[1]
    line = next((ln.strip() for ln in text.splitlines() if ln.strip()), "")
    return f"{type(e).__name__}: {line}"


def unsafe_pickle_reason(e: Exception) -> str:
    """One line for a checkpoint that ``torch.load(weights_only=True)`` refused (torch's own text is a paragraph that
    suggests loading it unsafely)."""
    detail = next((ln.strip() for ln in str(e).splitlines() if "GLOBAL" in ln), "")
    return "it holds Python objects other than tensors and plain data, which could run code when loaded" + (
        f" ({detail})" if detail else ""
    )


def load_student(path: str | Path) -> tuple[nn.Module, dict]:
    """Rebuild the student network from a checkpoint; returns (model in eval mode, checkpoint dict)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        # weights_only: a checkpoint is data (tensors, dicts, strings); a crafted pickle must not run code on load
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for truncated or foreign files
        if is_unsafe_pickle(e):  # weights_only refused an object: never retry without it
            raise CheckpointError(f"{path}: refused: {unsafe_pickle_reason(e)}") from None
        raise CheckpointError(f"{path}: not a readable torch checkpoint ({load_error_line(e)})") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != STUDENT_FORMAT:
        hint = ""
        if isinstance(ckpt, dict) and ("actor_state_dict" in ckpt or "model_state_dict" in ckpt):
            hint = " (it looks like an rsl_rl teacher checkpoint: export teachers with unilegs-export --teacher)"
        raise CheckpointError(f"{path}: not a UniLegs student checkpoint{hint}")
    try:
        model = make_student(ckpt["student"], **ckpt.get("hparams", {}))
        model.load_state_dict(ckpt["state_dict"])
    except (KeyError, RuntimeError, ValueError, TypeError) as e:
        raise CheckpointError(f"{path}: student checkpoint does not rebuild: {e}") from e
    return model.eval(), ckpt


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class RobotPolicy(nn.Module):
    """A student with one robot's descriptor baked in: obs (B, obs_size) -> actions (B, n). What gets exported."""

    def __init__(self, student: nn.Module, desc: RobotDescription) -> None:
        super().__init__()
        self.student = student
        self.num_joints = desc.num_joints
        self.register_buffer("joint_desc", torch.from_numpy(joint_descriptor(desc)).unsqueeze(0))
        self.register_buffer("base_desc", torch.from_numpy(base_descriptor(desc)).unsqueeze(0))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        base, joints = split_observation(obs, self.num_joints)
        b = obs.shape[0]
        base_desc, joint_desc = self.get_buffer("base_desc"), self.get_buffer("joint_desc")
        return self.student(base, joints, base_desc.expand(b, -1), joint_desc.expand(b, -1, -1))


class MLPTeacherPolicy(nn.Module):
    """Any obs -> action MLP (e.g. a small benchmark policy or a teacher actor) for export."""

    def __init__(self, obs_size: int, num_actions: int, hidden: tuple[int, ...] = (256, 128, 64)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        size = obs_size
        for h in hidden:
            layers += [nn.Linear(size, h), nn.ELU()]
            size = h
        layers.append(nn.Linear(size, num_actions))
        self.net = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)
