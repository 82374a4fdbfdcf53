"""``LocomotionEnv``: N envs of one robot on a ``mujoco.batch.Batch``, behind rsl-rl-lib 5.5.1's ``VecEnv``.

One policy step (50 Hz), top to bottom:

1. clip the actions to [-1, 1], map them to joint targets with the contract's ``ActionMapping`` and limit them
   with the contract's ``TargetLimits`` (step, torque band, joint range: the runtime's safety filter, same code);
2. ``decimation`` (4) physics steps at 200 Hz, each with our PD (``unilegs.contract.pd_torque``; kp / kd / motor
   strength randomised per env and joint, the encoder reading offset per joint) evaluated on the current joint
   state, exactly as a motor driver (and the sim HAL) does; MuJoCo only integrates torque motors. With action
   latency d (physics steps, per env) the first d substeps still track the previous target;
3. read the state, compute the reward terms (``unilegs.training.rewards``) and the terminations (tilt, trunk height,
   non-finite state) and time-outs;
4. advance commands and pushes, auto-reset the finished envs (curriculum, new physical parameters, new state; with
   ``[family] enabled`` a new morphology variant, ``unilegs.training.variants``);
5. build the observations: ``policy`` = the contract's frame (``observation_frame`` from the ``imu_gyro`` /
   ``imu_quat`` sensors, as ``unilegs.hal.sim.SimRobot`` reads them; with observation latency L, the readings of L
   physics steps ago) stacked by ``ObservationHistory`` (H = 5, oldest first, a reset fills every slot), and
   ``critic`` = the newest ``[env] critic_frames`` frames of ``policy`` (0: all H) + privileged state + the
   randomised parameters.

Sensor timing is the HAL's: after ``mj_step`` MuJoCo's sensors describe the state before the last physics step, and
both the HAL and this env read them right after stepping. After ``set_state`` or a reset, ``mj_forward`` makes them
describe the state just written (again as the HAL's ``reset``).

Everything is vectorised numpy over envs (no per-env Python loops); the only per-physics-step Python work is the PD.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from unilegs.binding import RobotBinding, as_index
from unilegs.contract import (
    ActionMapping,
    ObservationHistory,
    ObservationLayout,
    TargetLimits,
    initial_action,
    observation_frame,
    pd_torque,
    projected_gravity,
)
from unilegs.mjcf import home_qpos, load_model
from unilegs.robot import RobotDescription
from unilegs.training.commands import CommandSampler
from unilegs.training.families import family_config, training_variants
from unilegs.training.randomization import DomainRandomizer
from unilegs.training.rewards import RewardFunction, RewardState, reward_params
from unilegs.training.sim import Simulator, make_simulator
from unilegs.training.terrain import Curriculum, build_terrain
from unilegs.training.variants import VariantSlots

LIN_VEL_SCALE = 2.0  # critic: body linear velocity scale (legged_gym's)
SPAWN_CLEARANCE = 0.01  # m between the lowest foot and the ground at a reset


def quat_rotate_inverse(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(quat)^T v for (N, 4) quaternions (w, x, y, z) and (N, 3) vectors: world -> body frame."""
    w, u = quat[:, :1], quat[:, 1:]
    return v * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, v) + 2.0 * u * np.sum(u * v, axis=1, keepdims=True)


class LocomotionEnv(VecEnv):
    """Vectorised locomotion env of one robot; see the module docstring for the step.

    Args:
        desc: the robot description.
        cfg: a resolved training config (``unilegs.training.presets.load_config``).
        num_envs: overrides ``cfg["env"]["num_envs"]``.
        seed: seeds every random draw of the env (same seed, same config: identical rollouts).
    """

    def __init__(
        self,
        desc: RobotDescription,
        cfg: dict,
        num_envs: int | None = None,
        seed: int = 0,
        device: str = "cpu",
        model: str = "builtin",
    ) -> None:
        env_cfg = cfg["env"]
        self.desc, self.cfg = desc, cfg
        self.num_envs = int(num_envs or env_cfg["num_envs"])
        self.num_actions = desc.num_joints
        self.device = device
        self.rng = np.random.default_rng(seed)
        self.dt = 1.0 / desc.control_hz
        self.decimation = desc.control_decimation
        self.episode_length_s = float(env_cfg["episode_length_s"])
        # the newest actor frames the critic sees (0: all H); it has the true state, so history mostly adds FLOPs
        self.critic_frames = int(env_cfg.get("critic_frames", 0))  # a config written before this key: all
        self.max_episode_length = int(round(self.episode_length_s / self.dt))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)

        # ---- model and batch ---------------------------------------------------------------------------------------
        self.terrain = build_terrain(cfg["terrain"], desc.leg_length, self.rng)
        knees = bool(env_cfg["knee_collision"])
        self.model, joint_names = load_model(desc, model, self.terrain.field, knees)  # a file: its own dynamics
        self.batch: Simulator = make_simulator(self.model, self.num_envs, env_cfg)  # [env] engine / device / nthread
        m = self.model
        self.binding = b = RobotBinding.of(m, desc, joint_names)
        if b.feet is None:  # rewards, contacts and spawn heights need them
            raise ValueError(f"model {model!r} has no foot sites named {', '.join(desc.foot_names)}")
        self._qidx, self._vidx, self._aidx = as_index(b.qpos), as_index(b.dof), as_index(b.actuator)
        self._quat_s, self._gyro_s = b.sensors["imu_quat"], b.sensors["imu_gyro"]
        self._feet = b.feet
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.ctrl, self.sensordata = self.batch.bind("ctrl"), self.batch.bind("sensordata")
        self.site_xpos = self.batch.bind("site_xpos")
        self.home = home_qpos(desc, m, joint_names)  # the robot's own; an env's is its variant's (self.morph.home)

        # ---- morphology: the robot itself, or (``[family] enabled``) a variant per env, redrawn at its resets -------
        self.family = family_config(cfg.get("family"))  # a config written before families has none: off
        variants = [v.desc for v in training_variants(desc, self.family)] if self.family.enabled else [desc]
        on = self.batch if self.family.enabled else None
        if self.family.enabled and model != "builtin":
            raise ValueError(f"model {model!r}: morphology families vary the builtin model only")
        self.morph = VariantSlots(variants, desc, m, on, knee_collision=knees, joint_names=joint_names)
        self.variant = np.zeros(self.num_envs, dtype=np.int64)  # each env's index into self.morph.variants
        v0 = self.variant
        # what the env computes from a description, per env (rows: envs)
        self.foot_radius, self.leg_length = self.morph.foot_radius[v0], self.morph.leg_length[v0]
        self.base_height = self.morph.base_height[v0]

        # ---- the contract ------------------------------------------------------------------------------------------
        self.layout = ObservationLayout(desc.num_joints)
        self.obs_scale = self.layout.scale_vector()
        self.history = ObservationHistory(self.num_envs, self.layout)
        self.mapping = ActionMapping.from_robot(desc)  # the robot's own; each env's variant's: env_mapping
        self.env_mapping = ActionMapping(self.morph.q_center[v0], self.morph.q_range[v0])  # rows written at resets
        self.default_pose = self.morph.default_pose[v0]
        self.init_action = initial_action(desc)  # the robot's own; each env's variant's: env_init_action
        self.env_init_action = self.morph.init_action[v0]

        # ---- components --------------------------------------------------------------------------------------------
        self.randomizer = DomainRandomizer(cfg["randomization"], self.batch, desc, self.rng, self.dt, dofs=self._vidx)
        self.commands = CommandSampler(desc, cfg["commands"], self.num_envs, self.dt, self.rng)
        self.curriculum = Curriculum(self.terrain, cfg["terrain"], self.num_envs, self.rng)
        self.reward_fn = RewardFunction(cfg["rewards"])
        self._reward_params = reward_params(cfg["rewards"], 1.0)
        self._clearance = self._reward_params.pop("clearance_height")  # x each env's leg length
        tc = cfg["termination"]
        self.min_up_z, self._min_height_frac = float(tc["min_up_z"]), float(tc["min_height_frac"])
        init = cfg["randomization"]["init"]
        self.init_joint_noise = float(init["joint_pos"])
        self.init_base_vel = float(init["base_vel"])
        self.init_yaw = float(init["yaw"])
        k, sp = int(cfg["terrain"]["scan_size"]), float(cfg["terrain"]["scan_spacing"])
        g = (np.arange(k) - (k - 1) / 2) * sp
        self._scan = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)  # (k*k, 2) body-yaw-frame offsets
        near = np.abs(self._scan).max(axis=1) <= sp + 1e-9
        self._scan_near = np.flatnonzero(near)  # the 3x3 centre: ground under the trunk

        # ---- per-env buffers ---------------------------------------------------------------------------------------
        N, n, nf = self.num_envs, desc.num_joints, desc.num_legs
        self.kp, self.kd, self.torque_limit = self.morph.kp[v0, None], self.morph.kd[v0, None], desc.torque_limit
        self.action = self.env_init_action.copy()  # a_{t-1} after a step: the frame's prev_action
        self.action_prev = self.action.copy()  # a_{t-2}
        self.limits = TargetLimits.from_robot(desc)  # the runtime's defaults: the deployed limits, nothing to tune
        self.prev_targets = self.env_mapping.to_targets(self.env_init_action)
        # raw sensor readings after each substep of the last policy step (slot 0: before it), for observation latency
        self._readings = np.zeros((self.decimation + 1, N, 7 + 2 * n))
        self.tau = np.zeros((N, n))
        self.dq_prev = np.zeros((N, n))
        self.air_time = np.zeros((N, nf))
        self.last_contact = np.zeros((N, nf), dtype=bool)
        self.foot_pos_prev = np.zeros((N, nf, 3))
        self.spawn = np.zeros((N, 3))
        self.episode_progress = np.zeros(N)  # m walked along the commands this episode (the curriculum's measure)
        self.episode_commanded = np.zeros(N)  # m of commanded path this episode
        self._unstable = np.zeros(N, dtype=bool)
        self.extras: dict = {}
        self._reset_envs(np.arange(N), initial=True)
        self._observe(np.arange(N))

    # ---- VecEnv ------------------------------------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a = np.clip(
            np.asarray(
                actions.detach().cpu().numpy() if isinstance(actions, torch.Tensor) else actions, dtype=np.float64
            ),
            -1.0,
            1.0,
        )
        # the runtime's limiter (step, torque band with the nominal kp, joint range), applied to the measured q
        r = self.randomizer
        q_meas = self.qpos[:, self._qidx] + r.joint_offset
        targets = self.limits.apply(self.env_mapping.to_targets(a), self.prev_targets, q_meas, self.kp)
        held = self.prev_targets  # what the motors track until the latency has passed
        self.prev_targets = targets
        kp, kd, lim, strength = self.kp * r.kp_scale, self.kd * r.kd_scale, self.torque_limit, r.strength
        late = r.action_latency[:, None] if r.action_latency.any() else None  # decided once per policy step
        record = bool(r.obs_latency.any())
        if record:
            self._readings[0] = self._readings[self.decimation]
        for j in range(self.decimation):
            target_j = targets if late is None else np.where(late > j, held, targets)
            q = q_meas if j == 0 else self.qpos[:, self._qidx] + r.joint_offset
            tau = strength * pd_torque(target_j, q, self.qvel[:, self._vidx], kp, kd, lim)
            self.ctrl[:, self._aidx] = tau
            try:
                self.batch.step()
            except mujoco.batch.SimulationError as e:  # those sims kept their state: end their episodes
                self._unstable[e.ids] = True
            if record and j + 1 < self.decimation:  # the last substep's are read after resets
                self._readings[j + 1] = self._raw_readings()
        self.tau = tau
        action_prev2, action_prev = self.action_prev, self.action
        self.action_prev, self.action = action_prev, a

        elb = self.episode_length_buf
        elb += 1
        st = self._state()
        self.last_state = st  # the post-physics state of this step (before resets), for evaluation metrics
        # feet: contacts, swing times, horizontal speeds
        contact = st["contact"]
        first_contact = (self.air_time > 0) & contact & ~self.last_contact
        self.air_time += self.dt
        air_time = self.air_time.copy()
        self.air_time[contact] = 0.0
        self.last_contact = contact
        foot_vel = np.linalg.norm((st["foot_pos"][..., :2] - self.foot_pos_prev[..., :2]) / self.dt, axis=-1)
        self.foot_pos_prev = st["foot_pos"]

        rs = RewardState(
            dt=self.dt,
            command=self.commands.commands,
            lin_vel=st["lin_vel"],
            ang_vel=st["ang_vel"],
            gravity=st["gravity"],
            q=st["q"],
            dq=st["dq"],
            dq_prev=self.dq_prev,
            tau=self.tau,
            default_pose=self.default_pose,
            base_height=st["base_height"],
            height_target=self.base_height,
            foot_height=st["foot_height"],
            foot_vel_xy=foot_vel,
            contact=contact,
            first_contact=first_contact,
            air_time=air_time,
            action=a,
            action_prev=action_prev,
            action_prev2=action_prev2,
            clearance_height=self._clearance * self.leg_length[:, None],
            **self._reward_params,
        )
        reward, terms = self.reward_fn(rs)
        cmd_xy = self.commands.commands[:, :2]
        speed = np.linalg.norm(cmd_xy, axis=1)
        along = np.sum(st["lin_vel"][:, :2] * cmd_xy, axis=1) / np.maximum(speed, 1e-9)  # 0 without a command
        self.episode_progress += along * self.dt
        self.episode_commanded += speed * self.dt
        self.dq_prev = st["dq"]

        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        terminated = self.terminated(st) | self._unstable | ~finite
        reward[~finite] = 0.0
        time_out = (elb.numpy() >= self.max_episode_length) & ~terminated  # a fall on the last step is a fall
        done = terminated | time_out
        self._unstable[:] = False
        self.extras = {
            "time_outs": torch.from_numpy(time_out.astype(np.float32)),
            "log": self._log(terms, rs, terminated),
        }

        self.commands.tick()
        self.randomizer.push(self.qvel)
        ids = np.flatnonzero(done)
        if len(ids):
            self._reset_envs(ids, fell=terminated[ids])
        self._observe(ids)
        return (
            self._obs,
            torch.from_numpy(reward.astype(np.float32)),
            torch.from_numpy(done.astype(np.float32)),
            self.extras,
        )

    # ---- public helpers (tests, evaluation) -------------------------------------------------------------------------
    def actor_frame(self) -> np.ndarray:
        """(N, F) the newest actor frame (before history stacking), built from the current MuJoCo state."""
        return self._frame()

    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put MuJoCo states into envs: qpos (k, nq), qvel (k, nv) in the model's layout, then ``mj_forward``.

        Their sensors then describe this state (as ``SimRobot`` after ``mj_forward``), and their observation history
        restarts from it, as at a reset.
        """
        ids = np.sort(np.atleast_1d(np.asarray(env_ids, dtype=np.int64)))
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids)
        self.dq_prev[ids] = self.qvel[ids][:, self._vidx]
        self.foot_pos_prev[ids] = self.site_xpos[ids][:, self._feet]
        self._observe(ids, refresh_only=True)

    def set_commands(self, env_ids: np.ndarray, cmd: np.ndarray) -> None:
        """Command (vx, vy, wz) for envs; held until their next scheduled redraw (never, in evaluation)."""
        ids = np.atleast_1d(np.asarray(env_ids, dtype=np.int64))
        self.commands.set(ids, cmd)
        self._observe(ids, refresh_only=True)

    def set_prev_action(self, env_ids: np.ndarray, a: np.ndarray) -> None:
        """The 'previous action' the next frame of these envs reports (and action_rate/smoothness compare with)."""
        ids = np.atleast_1d(np.asarray(env_ids, dtype=np.int64))
        self.action[ids] = a
        self.action_prev[ids] = a
        self._observe(ids, refresh_only=True)

    def terminated(self, st: dict) -> np.ndarray:
        """Fall detection: trunk tilted past ``min_up_z`` or trunk lower than ``min_height_frac`` x stand height."""
        up_z = -st["gravity"][:, 2]
        return (up_z < self.min_up_z) | (st["base_height"] < self._min_height_frac * self.base_height)

    @property
    def obs_dims(self) -> dict[str, int]:
        return {k: int(v.shape[1]) for k, v in self._obs.items()}

    # ---- internals --------------------------------------------------------------------------------------------------
    def _state(self, ids: np.ndarray | slice = slice(None)) -> dict:
        """Privileged state of envs: trunk velocities (body frame), gravity, joints, feet, heights above ground."""
        qpos, qvel = self.qpos[ids], self.qvel[ids]
        quat = qpos[:, 3:7]
        foot_pos = self.site_xpos[ids][:, self._feet]
        base = qpos[:, :3]
        if self.terrain.field is None:
            ground_base = np.zeros(len(base))
            foot_ground = np.zeros(foot_pos.shape[:2])
        else:
            near = self._scan_points(quat, base, self._scan_near)
            ground_base = self.terrain.height_at(near[..., 0], near[..., 1]).mean(axis=1)
            foot_ground = self.terrain.height_at(foot_pos[..., 0], foot_pos[..., 1])
        return {
            "lin_vel": quat_rotate_inverse(quat, qvel[:, 0:3]),
            "ang_vel": qvel[:, 3:6],  # a free joint's angular velocity is already in the body frame
            "gravity": projected_gravity(quat),
            "q": qpos[:, self._qidx],
            "dq": qvel[:, self._vidx],
            "foot_pos": foot_pos,
            "foot_height": foot_pos[..., 2] - self.foot_radius[ids] - foot_ground,
            "contact": self.binding.contact(self.sensordata[ids]),
            "base_height": base[:, 2] - ground_base,
            "base_pos": base.copy(),  # world frame; a copy: the batch's qpos moves on
        }

    def _scan_points(self, quat: np.ndarray, base: np.ndarray, which: np.ndarray | slice = slice(None)) -> np.ndarray:
        """World x/y (N, k, 2) of height-scan points, rotated by the trunk's yaw only."""
        w, x, y, z = quat.T
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        off = self._scan[which]
        px = base[:, 0:1] + c * off[None, :, 0] - s * off[None, :, 1]
        py = base[:, 1:2] + s * off[None, :, 0] + c * off[None, :, 1]
        return np.stack([px, py], axis=-1)

    def _raw_readings(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(k, 7 + 2n) what the robot reports now: gyro, IMU quaternion, encoder q (with its offset), dq."""
        sd = self.sensordata[ids]
        q = self.qpos[ids][:, self._qidx] + self.randomizer.joint_offset[ids]
        return np.concatenate([sd[:, self._gyro_s], sd[:, self._quat_s], q, self.qvel[ids][:, self._vidx]], axis=1)

    def _frame(
        self, ids: np.ndarray | slice = slice(None), delayed: bool = False, fresh: np.ndarray | None = None
    ) -> np.ndarray:
        """The contract's frame from the IMU sensors and joint state (latency and noise applied when configured).

        ``delayed`` (all envs, right after a policy step): each env reads the substep its observation latency points
        at, except the envs in ``fresh`` (just reset: their older readings belong to the previous episode)."""
        r, n = self.randomizer, self.num_actions
        raw = self._raw_readings(ids)
        if not delayed:
            self._readings[:, ids] = raw[None]  # a state written from outside: no older readings of it exist
        else:
            self._readings[self.decimation] = raw  # now; slot 0 of the next step
            if r.obs_latency.any():
                raw = self._readings[self.decimation - r.obs_latency, np.arange(self.num_envs)]
                if fresh is not None and len(fresh):
                    raw[fresh] = self._readings[self.decimation, fresh]
        gyro, quat, q, dq = raw[:, :3], raw[:, 3:7], raw[:, 7 : 7 + n], raw[:, 7 + n :]
        gyro, quat, q, dq = r.perturb(gyro, quat, q, dq)
        return observation_frame(
            gyro, quat, self.commands.commands[ids], q, dq, self.action[ids], self.default_pose[ids], self.obs_scale
        )

    def _privileged(self) -> np.ndarray:
        st = self._state()
        if self.terrain.field is None:
            scan = np.zeros((self.num_envs, len(self._scan)))
        else:
            pts = self._scan_points(self.qpos[:, 3:7], self.qpos[:, :3])
            ground = self.terrain.height_at(pts[..., 0], pts[..., 1])
            scan = np.clip(ground - self.qpos[:, 2:3] + self.base_height[:, None], -1.0, 1.0)
        parts = [
            st["lin_vel"] * LIN_VEL_SCALE,
            scan,
            st["contact"].astype(np.float64),
            np.clip(st["foot_height"], -1.0, 1.0) * 5.0,
            (st["base_height"] - self.base_height)[:, None] * 5.0,
            self.randomizer.privileged(),
        ]
        if self.family.enabled:  # the critic knows each env's morphology (the actor does not: it is the contract's)
            base, joints = self.variant_descriptors()
            parts += [base, joints.reshape(self.num_envs, -1)]
        return np.concatenate(parts, axis=1)

    def _observe(self, reset_ids: np.ndarray, refresh_only: bool = False) -> None:
        """Push the newest frame (all envs) or, with ``refresh_only``, only restart the histories of ``reset_ids``."""
        if refresh_only:
            self.history.reset(self._frame(reset_ids), reset_ids)
        else:
            frame = self._frame(delayed=True, fresh=reset_ids)
            self.history.push(frame)
            if len(reset_ids):
                self.history.reset(frame[reset_ids], reset_ids)
        policy = self.history.flat().copy()  # storage keeps references: never hand out a buffer we overwrite
        seen = policy if self.critic_frames <= 0 else policy[:, -self.critic_frames * self.layout.frame_size :]
        critic = np.concatenate([seen, self._privileged().astype(np.float32)], axis=1)
        self._obs = TensorDict(
            {"policy": torch.from_numpy(policy), "critic": torch.from_numpy(critic)}, batch_size=[self.num_envs]
        )

    def _reset_envs(self, ids: np.ndarray, initial: bool = False, fell: np.ndarray | None = None) -> None:
        """New episodes for ``ids``: curriculum step, parameters, pose on the spawn tile, command, buffers."""
        k = len(ids)
        if self.curriculum.enabled and not initial:
            self.curriculum.update(ids, self.episode_progress[ids], self.episode_commanded[ids], fell)
        self.episode_progress[ids] = 0.0
        self.episode_commanded[ids] = 0.0
        if initial or self.randomizer.resample_on_reset:
            if self.family.enabled:
                self._assign_variants(ids)
            self.randomizer.sample(ids)
        spawn = self.curriculum.spawn(ids)
        self.spawn[ids] = spawn
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos = self.morph.home[self.variant[ids]]
        qpos[:, :3] = spawn + np.column_stack([np.zeros((k, 2)), self.base_height[ids]])  # height: _drop_onto_ground
        yaw = self.rng.uniform(-self.init_yaw, self.init_yaw, size=k)
        qpos[:, 3:7] = np.column_stack([np.cos(yaw / 2), np.zeros(k), np.zeros(k), np.sin(yaw / 2)])
        noise = self.rng.uniform(-self.init_joint_noise, self.init_joint_noise, size=(k, self.num_actions))
        qj = qpos[:, self._qidx] + noise
        qpos[:, self._qidx] = np.clip(qj, self.desc.joint_lower, self.desc.joint_upper)
        qvel = np.zeros((k, self.model.nv))
        qvel[:, :6] = self.rng.uniform(-self.init_base_vel, self.init_base_vel, size=(k, 6))
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self._drop_onto_ground(ids)
        self.commands.resample(ids)
        self.action[ids] = self.env_init_action[ids]
        self.action_prev[ids] = self.env_init_action[ids]
        em = self.env_mapping
        self.prev_targets[ids] = ActionMapping(em.q_center[ids], em.q_range[ids]).to_targets(self.env_init_action[ids])
        self.dq_prev[ids] = qvel[:, self._vidx]
        self.air_time[ids] = 0.0
        self.last_contact[ids] = False
        self.foot_pos_prev[ids] = self.site_xpos[ids][:, self._feet]
        self.episode_length_buf[torch.from_numpy(ids)] = 0

    def _drop_onto_ground(self, ids: np.ndarray) -> None:
        """Raise or lower new episodes' trunks so the lowest foot starts ``SPAWN_CLEARANCE`` above the ground under it.

        Why not the description's stand height: it is measured under load (legs sag), the reset pose is not, and with
        joint noise ANYmal's and Aliengo's feet started 1-3 cm inside the ground. On a plane MuJoCo pushes them out;
        in a height field a foot that starts below the surface meets its prisms' side faces and stays trapped.
        """
        self.batch.forward(ids)
        feet = self.site_xpos[ids][:, self._feet]  # (k, feet, 3)
        ground = 0.0 if self.terrain.field is None else self.terrain.height_at(feet[..., 0], feet[..., 1])
        gap = (feet[..., 2] - self.foot_radius[ids] - ground).min(axis=1)
        self.qpos[ids, 2] = self.qpos[ids, 2] + SPAWN_CLEARANCE - gap
        self.batch.forward(ids)

    def _assign_variants(self, ids: np.ndarray) -> None:
        """Draw a training variant for each env in ``ids``: its model fields, then its per-env description arrays.
        Before ``randomizer.sample``: the randomiser scales from the variant's masses, inertias and CoM."""
        which = self.rng.integers(len(self.morph), size=len(ids))
        self.variant[ids] = which
        self.morph.write(ids, which)
        self.randomizer.set_nominal(ids, *self.morph.nominal_inertial(which, self.randomizer.trunk))
        mo = self.morph
        self.default_pose[ids], self.env_init_action[ids] = mo.default_pose[which], mo.init_action[which]
        self.env_mapping.q_center[ids], self.env_mapping.q_range[ids] = mo.q_center[which], mo.q_range[which]
        self.base_height[ids] = mo.base_height[which]
        self.kp[ids, 0], self.kd[ids, 0] = mo.kp[which], mo.kd[which]
        self.foot_radius[ids], self.leg_length[ids] = mo.foot_radius[which], mo.leg_length[which]

    def variant_descriptors(self, ids: np.ndarray | slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """(base (k, 6), joints (k, n, 17)): ``students.base_descriptor`` / ``joint_descriptor`` of each env's variant
        (the robot's own when the family is off): what a student would be given for these envs now."""
        which = self.variant[ids]
        return self.morph.base_desc[which], self.morph.joint_desc[which]

    def _log(self, terms: np.ndarray, rs: RewardState, terminated: np.ndarray) -> dict:
        """Per-step means, averaged by rsl_rl's logger over an iteration: reward/<term>, metrics/*, terrain/*."""
        lin_err = np.linalg.norm(rs.command[:, :2] - rs.lin_vel[:, :2], axis=1)
        yaw_err = np.abs(rs.command[:, 2] - rs.ang_vel[:, 2])
        values = list(terms.mean(axis=1)) + [
            float(lin_err.mean()),
            float(yaw_err.mean()),
            float(np.exp(-rs.tracking_coef * lin_err**2).mean()),
            float(terminated.mean()),
            self.curriculum.mean_level,
        ]
        keys = [f"reward/{k}" for k in self.reward_fn.names] + [
            "metrics/lin_vel_error",
            "metrics/yaw_rate_error",
            "metrics/tracking_ratio",
            "metrics/terminations",
            "terrain/level",
        ]
        if self.curriculum.enabled:
            by_type = self.curriculum.mean_level_by_type()
            keys += [f"terrain/level_{k}" for k in by_type]
            values += list(by_type.values())
        t = torch.tensor(values, dtype=torch.float32)
        return {k: t[i] for i, k in enumerate(keys)}
