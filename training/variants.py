"""Morphology variants in the slots of one simulator batch: per-env model fields and per-env description arrays.

Why compile every variant: a variant has the robot's topology, so ``unilegs.mjcf.build_model(variant)`` gives arrays
that align with the batch's model element for element; the fields that differ (body positions, masses, inertias,
geom sizes, bounding volumes, ...) are found by comparing the compiled models, expanded once
(``Simulator.expand``) and copied into an env's slot when it is given a variant, followed by ``set_const`` for that
env (MuJoCo's derived constants: subtree masses, inverse weights, ...). Only the entries that differ somewhere in the
family are copied, so the ground (a height field in the batch, a plane in the variants' models) is never touched.

The env reads everything it computes from a description (default pose, action mapping, stand height, gains, feet,
leg length, descriptors) from the per-variant arrays here, indexed by each env's variant.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

from unilegs.contract import initial_action
from unilegs.mjcf import build_model, home_qpos
from unilegs.robot import RobotDescription
from unilegs.training.sim import Simulator
from unilegs.training.students import base_descriptor, joint_descriptor


class VariantSlots:
    """Per-variant arrays (leading axis: variant) and, with a batch, writing a variant into env slots.

    Args:
        variants: the descriptions; ``[desc]`` alone is the robot itself (nothing is written then).
        nominal: the robot's own description (the batch's model was built from it).
        model: the batch's model (its qpos layout gives each variant's home configuration).
        batch: the simulator to write into, or None when every env runs the nominal robot.
        knee_collision: as the batch's model was built.
    """

    def __init__(
        self,
        variants: list[RobotDescription],
        nominal: RobotDescription,
        model: mujoco.MjModel,
        batch: Simulator | None,
        knee_collision: bool = True,
        joint_names: list[str] | None = None,
    ) -> None:
        self.variants, self.batch = list(variants), batch
        v = self.variants
        self.default_pose = np.stack([d.default_pose for d in v])
        self.q_center = np.stack([d.q_center for d in v])
        self.q_range = np.stack([d.q_range for d in v])
        self.init_action = np.stack([initial_action(d) for d in v])
        self.base_height = np.array([d.base_height for d in v])
        self.kp = np.array([d.kp for d in v])
        self.kd = np.array([d.kd for d in v])
        self.foot_radius = np.array([[leg.foot_radius for leg in d.legs] for d in v])
        self.leg_length = np.array([d.leg_length for d in v])
        self.home = np.stack([home_qpos(d, model, joint_names) for d in v])  # joint_names: a model file's
        self.joint_desc = np.stack([joint_descriptor(d) for d in v])
        self.base_desc = np.stack([base_descriptor(d) for d in v])
        self.fields: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # name -> (mask of entries, values (V, ...))
        if batch is not None:
            self._find_fields(nominal, knee_collision)
            for name in self.fields:
                batch.expand(name)

    def __len__(self) -> int:
        return len(self.variants)

    def _find_fields(self, nominal: RobotDescription, knee_collision: bool) -> None:
        ref = build_model(nominal, None, knee_collision)
        models = [build_model(d, None, knee_collision) for d in self.variants]
        for name in mujoco.batch.MODEL_FIELDS:
            if name.startswith("opt."):
                continue
            base = getattr(ref, name, None)
            if not isinstance(base, np.ndarray) or base.size == 0:
                continue
            values = np.stack([getattr(m, name) for m in models])
            if values.shape[1:] != base.shape:  # a variant of another topology: refused, never half-copied
                raise ValueError(f"variant models do not align with the robot's: {name} {values.shape[1:]}")
            mask = (values != base[None]).any(axis=0)
            if mask.any():
                self.fields[name] = (mask, values)

    def write(self, ids: np.ndarray, which: np.ndarray) -> None:
        """Give envs ``ids`` the variants ``which`` (same length): their model fields, then their derived constants."""
        if self.batch is None or len(ids) == 0:
            return
        for name, (mask, values) in self.fields.items():
            live = self.batch.expand(name)  # the same live array every time
            rows = live[ids]
            rows[:, mask] = values[which][:, mask]
            live[ids] = rows
        self.batch.set_const(np.sort(ids))

    def nominal_inertial(self, which: np.ndarray, trunk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(body_mass, body_inertia, trunk body_ipos) of variants ``which``: what randomisation scales from."""
        f = self.fields
        mass, inertia, ipos = (f[k][1][which] if k in f else None for k in ("body_mass", "body_inertia", "body_ipos"))
        assert self.batch is not None
        m = self.batch.model
        return (
            m.body_mass[None].repeat(len(which), 0) if mass is None else mass,
            m.body_inertia[None].repeat(len(which), 0) if inertia is None else inertia,
            (m.body_ipos[None].repeat(len(which), 0) if ipos is None else ipos)[:, trunk],
        )
