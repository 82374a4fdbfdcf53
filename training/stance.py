"""The action that holds a robot standing at the policy's PD gains: the actor's starting mean.

Why: at the paper's Kp = 20 the heavy quadrupeds (Aliengo, ANYmal) cannot hold the default pose against gravity with
the default-pose target: they sink onto their knees. Standing needs targets offset by tau_gravity / kp. We measure that
offset once per robot: stand it with the stiff [stand] gains, read the joint angles q_s and the torques tau_s it
settles at, and take q* = q_s + tau_s / kp, which gives the same torques at the policy gains (PD: tau = kp (q* - q)).
The actor's output bias starts at this action, so a fresh policy stands instead of kneeling, and PPO's exploration
starts from a posture worth exploring around. The contract's ``initial_action`` (the 'previous action' at reset) is
unchanged.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from unilegs.binding import RobotBinding
from unilegs.contract import ActionMapping, pd_torque
from unilegs.mjcf import build_model, home_qpos
from unilegs.robot import RobotDescription


def _settle(
    desc: RobotDescription, target: np.ndarray, kp: float, kd: float, seconds: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """PD towards ``target`` from the home pose; mean (q, tau) over the last quarter, final trunk height."""
    model = build_model(desc)
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(desc, model)
    mujoco.mj_forward(model, data)
    b = RobotBinding.of(model, desc)
    qadr, vadr, act = b.qpos, b.dof, b.actuator
    steps = int(seconds / model.opt.timestep)
    qs, taus = [], []
    for i in range(steps):
        q, dq = data.qpos[qadr], data.qvel[vadr]
        tau = pd_torque(target, q, dq, kp, kd, desc.torque_limit)
        data.ctrl[act] = tau
        mujoco.mj_step(model, data)
        if i >= 3 * steps // 4:
            qs.append(q.copy())
            taus.append(tau)
    return np.mean(qs, axis=0), np.mean(taus, axis=0), float(data.qpos[2])


@functools.lru_cache(maxsize=16)
def _standing_action_cached(path: str, name: str) -> tuple[float, ...]:
    from unilegs.robot import load_robot

    desc = load_robot(path) if path.endswith(".toml") else load_robot(name)
    q_s, tau_s, _ = _settle(desc, desc.default_pose, desc.stand_kp, desc.stand_kd, 2.0)
    target = q_s + tau_s / desc.kp
    return tuple(ActionMapping.from_robot(desc).to_action(target).tolist())


def standing_action(desc: RobotDescription) -> np.ndarray:
    """a in [-1, 1]^n whose targets hold the trunk near its stand height at the policy gains (cached per robot)."""
    return np.array(_standing_action_cached(desc.path, desc.name))


def standing_height(desc: RobotDescription, action: np.ndarray, seconds: float = 3.0) -> float:
    """Trunk height reached holding ``action`` at the policy gains (a check of ``standing_action``)."""
    target = ActionMapping.from_robot(desc).to_targets(action)
    return _settle(desc, target, desc.kp, desc.kd, seconds)[2]
