"""One helper for this folder's probes: a robot description with its joints changed (descriptions are frozen)."""

import dataclasses
from collections.abc import Callable

from unilegs.robot import JointSpec, RobotDescription


def map_joints(desc: RobotDescription, change: Callable[[int, int, JointSpec], dict]) -> RobotDescription:
    """``desc`` with every joint's fields updated by ``change(leg index, joint index in the leg, joint)``."""
    legs = tuple(
        dataclasses.replace(
            leg, joints=tuple(dataclasses.replace(j, **change(i, k, j)) for k, j in enumerate(leg.joints))
        )
        for i, leg in enumerate(desc.legs)
    )
    return dataclasses.replace(desc, legs=legs)
