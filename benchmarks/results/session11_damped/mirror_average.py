"""Session 11 experiment (negative result, not package code): the shipped student averaged with its mirror image.

    python benchmarks/results/session11_damped/mirror_average.py STUDENT.pt OUT.onnx   (exports for go2; then
    python benchmarks/runtime_rollout.py OUT.onnx --model menagerie|builtin ...; output in mirror_average.txt)

Left-right mirror symmetry of a robot, and a policy made symmetric by construction.

A legged robot that is symmetric about its sagittal (x-z) plane has a mirror map: reflect the world in that plane and
the robot lands on itself with its left and right legs swapped. A policy that answers a mirrored state with the
mirrored action turns left exactly as fast as it turns right and cannot drift in yaw on a straight command. Students
distilled from five robots' teachers are not: measured on Menagerie's Go2 they yaw -0.05 to -0.07 rad/s on forward and
zero commands. ``SymmetricPolicy`` averages a policy with its own mirror image,

    pi_sym(o) = (pi(o) + M_a pi(M_o o)) / 2,

which is exactly mirror-equivariant for any ``pi`` (the averaging used for symmetric locomotion policies, e.g. Mittal
et al., "Symmetry Considerations for Learning Task Symmetric Robot Policies", ICRA 2024).

How each quantity mirrors (reflection R = diag(1, -1, 1) in the trunk frame):
* vectors (projected gravity, the (vx, vy) command) flip their y component;
* angular velocities are pseudo-vectors, so x and z flip (the yaw command too);
* joint j takes the value of its mirror joint p(j) times a sign: a rotation about axis a by angle q reflects to a
  rotation by q about -R a, so the sign is a(p(j)) . (-R a(j)): -1 for abduction (axis x), +1 for pitch (axis y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from unilegs.contract import ObservationLayout
from unilegs.robot import RobotDescription

REFLECT = np.diag([1.0, -1.0, 1.0])
TOLERANCE = 1e-3
"""m / rad / fraction: how far a robot's left and right sides may differ and still count as mirror images."""
# per observation term: the sign of each base component under the mirror (joint terms use the joint map)
BASE_SIGNS = {
    "base_ang_vel": (-1.0, 1.0, -1.0),
    "projected_gravity": (1.0, -1.0, 1.0),
    "command": (1.0, -1.0, -1.0),
}


class SymmetryError(ValueError):
    """The robot is not left-right symmetric; the message names the first part that is not."""


@dataclass(frozen=True)
class JointMirror:
    """Joint j of the mirrored robot is joint ``perm[j]`` of the original times ``sign[j]``."""

    perm: np.ndarray
    sign: np.ndarray

    def observation_index(self, layout: ObservationLayout) -> tuple[np.ndarray, np.ndarray]:
        """(index, sign) over a whole stacked observation: mirrored_obs = obs[index] * sign."""
        index, sign = [], []
        start = 0
        for name, size in layout.terms:
            if name in BASE_SIGNS:
                index += range(start, start + size)
                sign += BASE_SIGNS[name]
            else:
                index += list(start + self.perm)
                sign += list(self.sign)
            start += size
        frame = layout.frame_size
        full = np.concatenate([np.asarray(index) + k * frame for k in range(layout.history)])
        return full, np.tile(np.asarray(sign, dtype=np.float32), layout.history)


def _close(a, b) -> bool:
    return bool(np.allclose(a, b, atol=TOLERANCE, rtol=TOLERANCE))


def joint_mirror(desc: RobotDescription) -> JointMirror:
    """The mirror map of ``desc``; raises SymmetryError where its left and right sides differ."""
    origins = np.array([leg.origin for leg in desc.legs])
    starts = np.cumsum([0] + [len(leg.joints) for leg in desc.legs])
    perm = np.zeros(desc.num_joints, dtype=np.int64)
    sign = np.zeros(desc.num_joints, dtype=np.float32)
    for i, leg in enumerate(desc.legs):
        dist = np.linalg.norm(origins - REFLECT @ origins[i], axis=1)
        m = int(np.argmin(dist))
        other = desc.legs[m]
        if dist[m] > TOLERANCE:
            raise SymmetryError(f"{desc.name}: no leg sits at the mirror image of leg {leg.name} {leg.origin}")
        same = (
            len(other.joints) == len(leg.joints)
            and _close(REFLECT @ np.asarray(leg.hip_to_thigh), other.hip_to_thigh)
            and _close([leg.thigh_length, leg.calf_length], [other.thigh_length, other.calf_length])
        )
        if not same:
            raise SymmetryError(f"{desc.name}: legs {leg.name} and {other.name} are not mirror images")
        for k, (j, jm) in enumerate(zip(leg.joints, other.joints, strict=True)):
            s = float(np.dot(jm.axis, -REFLECT @ np.asarray(j.axis)))
            if not _close(abs(s), 1.0):
                raise SymmetryError(f"{desc.name}: joint {jm.name}'s axis is not the mirror of {j.name}'s")
            s = float(np.sign(s))
            ranges = sorted([s * j.lower, s * j.upper]), sorted([s * j.action_lower, s * j.action_upper])
            if not (
                _close(ranges[0], [jm.lower, jm.upper])
                and _close(ranges[1], [jm.action_lower, jm.action_upper])
                and _close(s * j.default, jm.default)
            ):
                raise SymmetryError(f"{desc.name}: joint {jm.name}'s range or default is not the mirror of {j.name}'s")
            perm[starts[m] + k] = starts[i] + k
            sign[starts[m] + k] = s
    return JointMirror(perm, sign)


class SymmetricPolicy(nn.Module):
    """obs (B, obs_size) -> actions (B, n): ``policy`` averaged with its mirror image; exactly mirror-equivariant."""

    def __init__(self, policy: nn.Module, desc: RobotDescription) -> None:
        super().__init__()
        self.policy = policy
        mirror = joint_mirror(desc)
        index, sign = mirror.observation_index(ObservationLayout(desc.num_joints))
        self.register_buffer("obs_index", torch.from_numpy(index))
        self.register_buffer("obs_sign", torch.from_numpy(sign))
        self.register_buffer("act_index", torch.from_numpy(mirror.perm))
        self.register_buffer("act_sign", torch.from_numpy(mirror.sign))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        b = obs.shape[0]
        mirrored = obs.index_select(1, self.get_buffer("obs_index")) * self.get_buffer("obs_sign")
        both = self.policy(torch.cat([obs, mirrored], dim=0))  # one batched call: the two halves cost one pass
        back = both[b:].index_select(1, self.get_buffer("act_index")) * self.get_buffer("act_sign")
        return 0.5 * (both[:b] + back)


if __name__ == "__main__":
    import sys

    from unilegs.export.onnx_io import export_policy
    from unilegs.robot import load_robot
    from unilegs.training.students import RobotPolicy, load_student

    model, ckpt = load_student(sys.argv[1])
    go2 = load_robot("go2")
    sym = SymmetricPolicy(RobotPolicy(model, go2), go2).eval()
    print(export_policy(sym, go2, sys.argv[2], {"student": ckpt["student"], "mirror_averaged": True}))
