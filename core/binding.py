"""``unilegs.binding``: how a MuJoCo model of a robot is addressed, written once.

Joints by name -> qpos / dof addresses (description order), actuators by joint name, the IMU sensors, the foot touch
sensors and the contact threshold, the foot sites. Used by the sim HAL (``SimRobot``, and through it both
emulators), the training env and the stance check, so they cannot disagree on which number is which joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from unilegs.robot import RobotDescription

TOUCH_THRESHOLD_N = 1.0
"""A foot is in contact when its touch sensor reads more than this (N)."""
IMU_SENSORS = ("imu_quat", "imu_gyro", "imu_acc")


def has_sensor(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name) >= 0


def sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    """Where sensor ``name`` sits in ``sensordata``."""
    s = model.sensor(name)
    return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))


def as_index(addrs: np.ndarray) -> slice | np.ndarray:
    """A slice when the addresses are consecutive (numpy then returns a view, no copy), else the index array."""
    if len(addrs) > 1 and np.all(np.diff(addrs) == 1):
        return slice(int(addrs[0]), int(addrs[-1]) + 1)
    return addrs


@dataclass(frozen=True)
class RobotBinding:
    """Indices of one robot's joints, actuators and sensors in a MuJoCo model, in the description's joint order."""

    qpos: np.ndarray  # (n,) qpos addresses
    dof: np.ndarray  # (n,) dof (qvel / qfrc) addresses
    actuator: np.ndarray  # (n,) actuator ids (torque motors named like the joints)
    sensors: dict[str, slice]  # the IMU sensors the model has
    touch: np.ndarray | None  # (legs,) sensordata address of each foot's touch sensor; None without them
    feet: np.ndarray | None  # (legs,) site ids of the foot sites; None without them

    @classmethod
    def of(
        cls, model: mujoco.MjModel, desc: RobotDescription, joint_names: Sequence[str] | None = None
    ) -> RobotBinding:
        """``joint_names``: the model's names for the description's joints (another model's naming), default the
        description's own."""
        names = list(joint_names or desc.joint_names)
        touch_names = [f"{leg.name}_foot_touch" for leg in desc.legs]
        touch = (
            np.array([model.sensor(t).adr[0] for t in touch_names])
            if all(has_sensor(model, t) for t in touch_names)
            else None
        )
        sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f) for f in desc.foot_names]
        return cls(
            qpos=np.array([model.joint(n).qposadr[0] for n in names]),
            dof=np.array([model.joint(n).dofadr[0] for n in names]),
            actuator=np.array([model.actuator(n).id for n in desc.joint_names]),
            sensors={s: sensor_slice(model, s) for s in IMU_SENSORS if has_sensor(model, s)},
            touch=touch,
            feet=np.array(sites) if all(s >= 0 for s in sites) else None,
        )

    def contact(self, sensordata: np.ndarray) -> np.ndarray | None:
        """Foot contacts from ``sensordata`` (nsensordata,) or (N, nsensordata); None without touch sensors."""
        if self.touch is None:
            return None
        return sensordata[..., self.touch] > TOUCH_THRESHOLD_N
