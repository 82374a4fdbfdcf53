"""The morphology descriptor and its training-time jitter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from unilegs.robot import load_robot
from unilegs.training.students import (
    BASE_SCALE_COLUMNS,
    JOINT_DESC_SIZE,
    JOINT_OFFSET_COLUMNS,
    JOINT_SCALE_COLUMNS,
    augment_descriptors,
    base_descriptor,
    joint_descriptor,
)


def _with_joint_types(desc, **changes):
    """The description with every joint's fields changed (e.g. torque_limit=...)."""
    legs = [
        dataclasses.replace(leg, joints=tuple(dataclasses.replace(j, **changes) for j in leg.joints))
        for leg in desc.legs
    ]
    return dataclasses.replace(desc, legs=tuple(legs))


def test_descriptor_ignores_motor_limits_but_sees_geometry():
    a1 = load_robot("a1")
    weaker = _with_joint_types(a1, torque_limit=10.0, velocity_limit=5.0)
    assert np.array_equal(joint_descriptor(a1), joint_descriptor(weaker))
    wider = _with_joint_types(a1, lower=-2.5, upper=2.5)
    assert not np.array_equal(joint_descriptor(a1), joint_descriptor(wider))
    assert joint_descriptor(a1).shape == (12, JOINT_DESC_SIZE)


def test_go2_descriptor_differs_from_every_training_robot():
    go2 = joint_descriptor(load_robot("go2"))
    for robot in ("a1", "aliengo", "anymal", "hexapod", "octopod"):
        other = joint_descriptor(load_robot(robot))
        assert other.shape[0] != go2.shape[0] or not np.allclose(other, go2), robot


def _batch(robot: str, b: int):
    d = load_robot(robot)
    bd = torch.from_numpy(base_descriptor(d)).expand(b, -1)
    jd = torch.from_numpy(joint_descriptor(d)).expand(b, -1, -1)
    return bd, jd


def test_zero_strength_is_identity():
    bd, jd = _batch("a1", 4)
    bd2, jd2 = augment_descriptors(bd, jd, 0.0)
    assert torch.equal(bd, bd2) and torch.equal(jd, jd2)


def test_jitter_bounds_and_exact_columns():
    s = 0.4
    bd, jd = _batch("hexapod", 512)
    bd2, jd2 = augment_descriptors(bd, jd, s, torch.Generator().manual_seed(0))
    exact = [c for c in range(JOINT_DESC_SIZE) if c not in JOINT_SCALE_COLUMNS + JOINT_OFFSET_COLUMNS]
    assert torch.equal(jd2[..., exact], jd[..., exact])  # axis and place one-hots, hip z
    assert torch.equal(bd2[:, 4], bd[:, 4])  # leg count
    for cols, x, y in ((JOINT_SCALE_COLUMNS, jd, jd2), (BASE_SCALE_COLUMNS, bd, bd2)):
        ratio = (y[..., cols] / x[..., cols]).flatten()
        assert ratio.min() >= np.exp(-s) - 1e-6 and ratio.max() <= np.exp(s) + 1e-6
        assert ratio.std() > 0.1  # it does move
    offset = (jd2[..., JOINT_OFFSET_COLUMNS] - jd[..., JOINT_OFFSET_COLUMNS]).flatten()
    assert offset.std().item() == pytest.approx(s / 10, rel=0.1)
    assert not torch.equal(jd2[0], jd2[1])  # per sample, not one draw for the batch
    assert torch.equal(jd, _batch("hexapod", 512)[1])  # the inputs are not modified
