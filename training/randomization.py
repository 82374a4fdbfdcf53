"""Domain randomisation per env, through ``mujoco.batch.Batch`` per-simulation model fields.

Why per simulation: a Batch shares one model, but ``batch.expand(field)`` gives any model field its own value in each
simulation, so ground friction, link masses, joint friction and contact softness differ per env without a model per
env. Motor strength, kp / kd scales and encoder offsets are not MuJoCo parameters here: our PD runs in Python, so
they are per-env, per-joint arrays the env applies in its PD; latencies are per-env counts of physics steps. Pushes
are velocity kicks on the trunk; observation noise perturbs the raw sensor values before ``observation_frame`` builds
the frame (so the frame itself is always the contract's).

Sim-to-real items (the reference models of these robots use joint damping 2 and armature 0.01, real motors differ
from their nominal gains, encoders are calibrated to a few hundredths of a radian, links add 0-20 ms of latency):
joint damping, armature and frictionloss as absolute ranges, kp / kd scale and motor strength per joint, trunk CoM
offset, encoder (default joint) offset, action latency and observation latency in physics steps per env.

Every item has ``enabled`` and ranges in the ``[randomization]`` config table (see configs/training/base.toml), uniform
unless the item says ``distribution = "log_uniform"``;
``privileged()`` hands the drawn values to the critic (asymmetric critic: the actor never sees them).
"""

from __future__ import annotations

import mujoco
import numpy as np

from unilegs.robot import RobotDescription
from unilegs.training.sim import Simulator

DISTRIBUTIONS = ("uniform", "log_uniform")


def floor_geom(model: mujoco.MjModel) -> int:
    """The ground: the geom named "floor" (ours), else a model file's first plane or height field in the world."""
    ground = (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
    named = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if named >= 0:
        return named
    found = [g for g in range(model.ngeom) if model.geom_bodyid[g] == 0 and model.geom_type[g] in ground]
    if not found:
        raise ValueError("the model has no floor (a plane or height field in the world body)")
    return found[0]


def _on(cfg: dict, key: str) -> bool:
    return bool(cfg.get(key, {}).get("enabled", False))


class DomainRandomizer:
    """Draws and writes the physical parameters of envs; keeps the per-env values the critic and PD need."""

    def __init__(
        self,
        cfg: dict,
        batch: Simulator,
        desc: RobotDescription,
        rng: np.random.Generator,
        control_dt: float,
        dofs: np.ndarray | slice | None = None,
    ) -> None:
        self.cfg, self.batch, self.rng, self.dt = cfg, batch, rng, control_dt
        for item, value in cfg.items():
            how = value.get("distribution", "uniform") if isinstance(value, dict) else "uniform"
            if how not in DISTRIBUTIONS:
                raise ValueError(
                    f"[randomization.{item}] distribution = {how!r}: choose one of {', '.join(DISTRIBUTIONS)}"
                )
            if how == "log_uniform" and min(value["range"]) <= 0:
                raise ValueError(f"[randomization.{item}] a log_uniform range must be positive, got {value['range']}")
        model = batch.model
        n, nsim = desc.num_joints, batch.nsim
        self.floor = floor_geom(model)
        self.trunk = int(model.jnt_bodyid[0])  # the free joint's body (every model here has it first)
        self.dofs = np.arange(6, 6 + n) if dofs is None else dofs  # the leg joints' dof addresses
        self.physics_dt = 1.0 / desc.physics_hz
        self.decimation = desc.control_decimation
        self.resample_on_reset = bool(cfg["resample_on_reset"])
        # per-env values (nominal when an item is off)
        self.friction = np.full(nsim, float(model.geom_friction[self.floor, 0]))
        self.mass_scale = np.ones(nsim)
        self.trunk_added = np.zeros(nsim)
        self.strength = np.ones((nsim, n))
        self.kp_scale = np.ones((nsim, n))
        self.kd_scale = np.ones((nsim, n))
        self.damping = np.tile(model.dof_damping[self.dofs], (nsim, 1))
        self.armature = np.tile(model.dof_armature[self.dofs], (nsim, 1))
        self.frictionloss = np.tile(model.dof_frictionloss[self.dofs], (nsim, 1))
        self.com_offset = np.zeros((nsim, 3))
        self.joint_offset = np.zeros((nsim, n))
        self.action_latency = np.zeros(nsim, dtype=np.int64)  # physics steps before a new target applies
        self.obs_latency = np.zeros(nsim, dtype=np.int64)  # physics steps the observed state lags
        self.push_timer = np.zeros(nsim, dtype=np.int64)
        # per-env nominal values the scalings are relative to: the robot's, or each env's morphology variant's
        self._mass0, self._inertia0 = np.tile(model.body_mass, (nsim, 1)), np.tile(model.body_inertia, (nsim, 1, 1))
        self._ipos0 = np.tile(model.body_ipos[self.trunk], (nsim, 1))
        # expanded model fields, only for the items that are on (an expanded field costs a little per step)
        if _on(cfg, "ground_friction"):
            self._friction = batch.expand("geom_friction")
        if _on(cfg, "link_mass"):
            self._mass, self._inertia = batch.expand("body_mass"), batch.expand("body_inertia")
        if _on(cfg, "joint_friction"):
            self._frictionloss = batch.expand("dof_frictionloss")
        if _on(cfg, "joint_damping"):
            self._damping = batch.expand("dof_damping")
        if _on(cfg, "armature"):
            self._armature = batch.expand("dof_armature")
        if _on(cfg, "com_offset"):
            self._ipos = batch.expand("body_ipos")
        if _on(cfg, "contact"):
            self._solref = batch.expand("geom_solref")

    def _draw(self, item: str, key: str, size: int | tuple[int, ...]) -> np.ndarray:
        """Draws in the config's ``[randomization.<item>] <key> = [lo, hi]``: uniform, or log-uniform where the item
        says ``distribution = "log_uniform"`` (a range spanning orders of magnitude: as many draws per factor)."""
        lo, hi = (float(v) for v in self.cfg[item][key])
        if self.cfg[item].get("distribution", "uniform") == "log_uniform":
            return np.exp(self.rng.uniform(np.log(lo), np.log(hi), size=size))
        return self.rng.uniform(lo, hi, size=size)

    def _latency_steps(self, item: str, k: int) -> np.ndarray:
        """Per-env latency of ``item`` in whole physics steps, uniform over the steps inside ``range_ms``."""
        lo, hi = (round(v * 1e-3 / self.physics_dt) for v in self.cfg[item]["range_ms"])
        return self.rng.integers(lo, hi + 1, size=k)

    def sample(self, ids: np.ndarray) -> None:
        """Draw new parameters for envs ``ids`` and write them into their simulations."""
        if len(ids) == 0:
            return
        c, rng, k = self.cfg, self.rng, len(ids)
        if _on(c, "ground_friction"):
            self.friction[ids] = self._draw("ground_friction", "range", k)
            self._friction[ids, self.floor, 0] = self.friction[ids]
        if _on(c, "link_mass"):
            s = self._draw("link_mass", "scale", (k, 1))
            added = self._draw("link_mass", "trunk_added", k)
            mass = self._mass0[ids] * s
            inertia = self._inertia0[ids] * s[:, :, None]
            base = self._mass0[ids, self.trunk] * s[:, 0]
            mass[:, self.trunk] = base + added
            inertia[:, self.trunk] *= ((base + added) / base)[:, None]
            self._mass[ids], self._inertia[ids] = mass, inertia
            self.mass_scale[ids], self.trunk_added[ids] = s[:, 0], added
        if _on(c, "joint_friction"):
            self.frictionloss[ids] = self._draw("joint_friction", "range", (k, 1))
            self._frictionloss[np.ix_(ids, self._dof_list())] = self.frictionloss[ids]
        if _on(c, "joint_damping"):
            self.damping[ids] = self._draw("joint_damping", "range", (k, 1))
            self._damping[np.ix_(ids, self._dof_list())] = self.damping[ids]
        setconst = _on(c, "link_mass")
        if _on(c, "armature"):
            self.armature[ids] = self._draw("armature", "range", (k, 1))
            self._armature[np.ix_(ids, self._dof_list())] = self.armature[ids]
            setconst = True
        if _on(c, "com_offset"):
            self.com_offset[ids] = rng.uniform(-1.0, 1.0, size=(k, 3)) * np.asarray(c["com_offset"]["max"])
            self._ipos[ids, self.trunk] = self._ipos0[ids] + self.com_offset[ids]
            setconst = True
        if setconst:
            self.batch.set_const(np.sort(ids))  # masses, armature and CoM feed mj_setConst's derived constants
        if _on(c, "actuator_strength"):
            self.strength[ids] = self._draw("actuator_strength", "scale", (k, self.strength.shape[1]))
        if _on(c, "pd_gains"):
            self.kp_scale[ids] = self._draw("pd_gains", "kp_scale", (k, self.kp_scale.shape[1]))
            self.kd_scale[ids] = self._draw("pd_gains", "kd_scale", (k, self.kd_scale.shape[1]))
        if _on(c, "joint_offset"):
            m = float(c["joint_offset"]["max"])
            self.joint_offset[ids] = rng.uniform(-m, m, size=(k, self.joint_offset.shape[1]))
        if _on(c, "action_latency"):
            self.action_latency[ids] = self._latency_steps("action_latency", k)
        if _on(c, "obs_latency"):
            self.obs_latency[ids] = self._latency_steps("obs_latency", k)
        if _on(c, "contact"):
            self._solref[ids, self.floor, 0] = self._draw("contact", "timeconst", k)
            self._solref[ids, self.floor, 1] = self._draw("contact", "dampratio", k)
        self.schedule_push(ids)

    def set_nominal(self, ids: np.ndarray, mass: np.ndarray, inertia: np.ndarray, trunk_ipos: np.ndarray) -> None:
        """Envs ``ids`` now run another morphology variant: its masses, inertias and trunk CoM are what ``sample``
        scales and offsets from (call before ``sample``)."""
        self._mass0[ids], self._inertia0[ids], self._ipos0[ids] = mass, inertia, trunk_ipos

    def _dof_list(self) -> np.ndarray:
        d = self.dofs
        return np.arange(d.start, d.stop) if isinstance(d, slice) else np.asarray(d)

    def privileged(self) -> np.ndarray:
        """(N, 11 + 4n) the drawn parameters, roughly unit-scaled, for the critic."""
        return np.concatenate(
            [
                self.friction[:, None],
                (self.mass_scale - 1.0)[:, None] * 10.0,
                self.trunk_added[:, None],
                self.strength - 1.0,
                (self.kp_scale - 1.0) * 5.0,
                (self.kd_scale - 1.0) * 5.0,
                self.damping[:, :1],
                self.armature[:, :1] * 50.0,
                self.frictionloss[:, :1] * 5.0,
                self.com_offset * 25.0,
                self.joint_offset * 25.0,
                self.action_latency[:, None] / self.decimation,
                self.obs_latency[:, None] / self.decimation,
            ],
            axis=1,
        )

    # ---- pushes -----------------------------------------------------------------------------------------------------
    def schedule_push(self, ids: np.ndarray) -> None:
        if _on(self.cfg, "push"):
            lo, hi = self.cfg["push"]["interval_s"]
            self.push_timer[ids] = np.round(self.rng.uniform(lo, hi, size=len(ids)) / self.dt).astype(np.int64)

    def push(self, qvel: np.ndarray) -> np.ndarray:
        """One policy step of the push clock: kick the trunks whose time is up (qvel is the batch's live view)."""
        if not _on(self.cfg, "push"):
            return np.zeros(0, dtype=np.int64)
        self.push_timer -= 1
        ids = np.flatnonzero(self.push_timer <= 0)
        if len(ids):
            v = float(self.cfg["push"]["max_vel"])
            qvel[ids, 0:2] += self.rng.uniform(-v, v, size=(len(ids), 2))
            self.schedule_push(ids)
        return ids

    # ---- observation noise -------------------------------------------------------------------------------------------
    @property
    def noisy(self) -> bool:
        return _on(self.cfg, "obs_noise")

    def perturb(
        self, gyro: np.ndarray, quat: np.ndarray, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Noisy copies of the raw sensor values (the inputs of ``observation_frame``); identity when noise is off."""
        if not self.noisy:
            return gyro, quat, q, dq
        c, rng = self.cfg["obs_noise"], self.rng
        gyro = gyro + rng.uniform(-1, 1, gyro.shape) * c["gyro"]
        q = q + rng.uniform(-1, 1, q.shape) * c["joint_pos"]
        dq = dq + rng.uniform(-1, 1, dq.shape) * c["joint_vel"]
        # tilt the IMU quaternion by a small random rotation (half-angle form, then renormalise)
        half = 0.5 * rng.uniform(-1, 1, (quat.shape[0], 3)) * c["orientation"]
        dqt = np.column_stack([np.ones(len(half)), half])
        quat = quat_mul(quat, dqt)
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        return gyro, quat, q, dq


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (N, 4) quaternions in (w, x, y, z) order."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.column_stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )
