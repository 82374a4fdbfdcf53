"""``unilegs.stand``: does a robot hold its default pose? Explicit PD towards it at every physics step, measured.

The procedure of ``configs/robots/README.md`` ("Measure stand.base_height"): start from ``unilegs.mjcf.home_qpos``
(the trunk at the standing height plus 2 cm, joints at the default pose), PD with the given gains at every physics
step for a few seconds, read the trunk height. Used by ``unilegs-robot import`` (the base height it writes) and
``unilegs-robot check`` (stand stability at the stand and at the policy gains).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from unilegs.binding import RobotBinding
from unilegs.contract import pd_torque, projected_gravity
from unilegs.mjcf import home_qpos
from unilegs.robot import RobotDescription


@dataclass(frozen=True)
class StandResult:
    height: float  # trunk height at the end (m)
    lowest: float  # lowest trunk height during the last half (m)
    highest: float  # highest trunk height during the last half (m)
    tilt_deg: float  # largest trunk tilt during the last half
    seconds: float

    @property
    def upright(self) -> bool:
        return self.tilt_deg < 30.0


def stand(
    model: mujoco.MjModel,
    desc: RobotDescription,
    joint_names=None,
    kp: float | None = None,
    kd: float | None = None,
    seconds: float = 5.0,
    height: float | None = None,
) -> StandResult:
    """PD towards the default pose (``kp``/``kd`` default: the description's stand gains) for ``seconds``."""
    kp = desc.stand_kp if kp is None else kp
    kd = desc.stand_kd if kd is None else kd
    b = RobotBinding.of(model, desc, joint_names)
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(desc, model, joint_names, height)
    mujoco.mj_forward(model, data)
    target, limit = desc.default_pose, desc.torque_limit
    steps = int(round(seconds / model.opt.timestep))
    heights, tilts = [], []
    for i in range(steps):
        data.ctrl[b.actuator] = pd_torque(target, data.qpos[b.qpos], data.qvel[b.dof], kp, kd, limit)
        mujoco.mj_step(model, data)
        if i >= steps // 2:
            heights.append(float(data.qpos[2]))
            g = projected_gravity(data.qpos[3:7].copy())
            tilts.append(math.degrees(math.acos(float(np.clip(-g[2], -1.0, 1.0)))))
    return StandResult(
        height=float(data.qpos[2]), lowest=min(heights), highest=max(heights), tilt_deg=max(tilts), seconds=seconds
    )
