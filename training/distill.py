"""Stage 2 of the paper: distil the per-robot teachers into one student, by MSE on teacher actions (eq. 6).

Read top to bottom, one run is:

1. ``collect``: for each training robot, roll its teacher out in the training env (randomised physics, terrains,
   commands and initial states, as in training) and store (student observation, teacher action) pairs. The executed
   action gets a little Gaussian noise so the data covers states slightly off the teacher's own path; the label is
   always the teacher's clean action mean. Each sample keeps its own morphology descriptor
   (``students.joint_descriptor`` / ``base_descriptor`` of the variant its env ran: with ``[family] enabled`` a
   teacher's envs run hundreds of variants of its robot), stored once per variant with a per-sample index; files of
   format 1 (before families) have none and get the robot's own, rebuilt from its description as before.
2. ``distill``: offline supervised learning of a ``TransformerStudent`` or ``MLPStudent``: every step takes a minibatch
   from every robot and averages the per-robot MSE (the paper's 1/N sum over morphologies), AdamW with a cosine
   learning-rate schedule, gradient clipping, early stopping on a held-out validation split.
3. ``dagger`` (beyond the paper): the student drives, the teachers label the states it visits, the labels are added to
   the data, the student is trained again; it fixes the drift of pure behaviour cloning. The student drives each env
   with that env's own variant's descriptor (``VariantStudent``), the one its samples are stored with.
4. ``normalized_rewards``: each student's evaluation return divided by the return of the teacher of that row's robot
   on the same robot, model, seeds, commands and terrain (the paper's Table III): the training robots, Go2 as the
   zero-shot test robot, and on request (``TableRow``) held-out variants of the training families and robots on a
   model file (Menagerie's Go2).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from unilegs.robot import RobotDescription, load_robot
from unilegs.training.calibration import calibrate as calibrate_labels
from unilegs.training.calibration import label
from unilegs.training.presets import env_config_of
from unilegs.training.students import (
    BASE_DESC_SIZE,
    JOINT_DESC_SIZE,
    STUDENT_FORMAT,
    RobotPolicy,
    augment_descriptors,
    base_descriptor,
    joint_descriptor,
    make_student,
    parameter_count,
    split_observation,
)

TRAIN_ROBOTS = ("a1", "aliengo", "anymal", "hexapod", "octopod")
TEST_ROBOT = "go2"


@dataclass(frozen=True)
class DistillPreset:
    """Sizes of one distillation run (``unilegs-train collect|student --preset``)."""

    pairs: int  # (obs, teacher action) pairs collected per training robot
    epochs: int
    batch_size: int
    lr: float
    patience: int  # epochs without a better validation loss before early stopping
    collect_envs: int
    dagger_rounds: int
    dagger_pairs: int  # pairs per robot and DAgger round
    descriptor_noise: float  # the strength of ``students.augment_descriptors`` on training batches (0 = off)
    students: dict  # kind -> ``make_student`` hyperparameters ({} = the paper's size)


DISTILL_PRESETS = {
    # paper: 1M pairs per robot, 500 epochs at batch 2048, the paper's students (2.95M / 3.02M parameters)
    "paper": DistillPreset(
        pairs=1_000_000,
        epochs=500,
        batch_size=2048,
        lr=3e-4,
        patience=30,
        collect_envs=1024,
        dagger_rounds=3,
        dagger_pairs=200_000,
        descriptor_noise=0.4,
        students={"transformer": {}, "mlp": {}},
    ),
    # cpu: what fits a 2-core machine in minutes (benchmarks/bench_students.py has the paper size's training rate).
    # The cpu Transformer has half the width (d 128, 4 heads of 32) and 2 layers; the MLP keeps the paper's 3:4:4:2
    # shape; they stay near parameter parity. 64 envs x 625 steps: 12.5 s per env (two to three commands each), not
    # 128 x 6 s of mostly stand-up transients.
    "cpu": DistillPreset(
        pairs=40_000,
        epochs=12,
        batch_size=1024,
        lr=1e-3,
        patience=4,
        collect_envs=64,
        dagger_rounds=1,
        dagger_pairs=20_000,
        descriptor_noise=0.4,
        students={
            "transformer": {"d_model": 128, "heads": 4, "layers": 2, "ff": 512},
            "mlp": {"hidden": (240, 320, 320, 160)},
        },
    ),
    # tiny: tests
    "tiny": DistillPreset(
        pairs=256,
        epochs=2,
        batch_size=64,
        lr=1e-3,
        patience=2,
        collect_envs=8,
        dagger_rounds=1,
        dagger_pairs=128,
        descriptor_noise=0.4,
        students={"transformer": {"d_model": 32, "heads": 2, "layers": 1, "ff": 64}, "mlp": {"hidden": (64, 64)}},
    ),
}


DATA_FORMAT = 2  # 1: robot, obs, actions; 2: + each sample's variant index and the variants' descriptors


@dataclass
class RobotData:
    """Observation/label pairs of one robot (family), and the morphology descriptor of each sample.

    ``variant`` (S,) indexes ``base_desc`` (V, 6) and ``joint_desc`` (V, n, 17): sample i was taken on a robot whose
    descriptors are ``base_desc[variant[i]]`` / ``joint_desc[variant[i]]``. None: the robot's own for every sample
    (``descriptors`` rebuilds them from its description)."""

    robot: str
    obs: np.ndarray
    actions: np.ndarray
    variant: np.ndarray | None = None
    base_desc: np.ndarray | None = None
    joint_desc: np.ndarray | None = None

    def descriptors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(variant (S,), base (V, 6), joints (V, n, 17)), the robot's own description's where none were stored."""
        if self.variant is None or self.base_desc is None or self.joint_desc is None:
            desc = load_robot(self.robot)
            return np.zeros(len(self.obs), np.int64), base_descriptor(desc)[None], joint_descriptor(desc)[None]
        return self.variant, self.base_desc, self.joint_desc

    def save(self, path: str | Path) -> None:
        variant, base, joints = self.descriptors()
        np.savez_compressed(
            path,
            format=DATA_FORMAT,
            robot=self.robot,
            obs=self.obs,
            actions=self.actions,
            variant=variant.astype(np.int32),
            base_desc=base.astype(np.float32),
            joint_desc=joints.astype(np.float32),
        )

    @classmethod
    def load(cls, path: str | Path) -> RobotData:
        with np.load(path) as z:
            fmt = int(z["format"]) if "format" in z.files else 1
            if fmt > DATA_FORMAT:
                raise ValueError(
                    f"{path}: pairs file format {fmt} is newer than this UniLegs reads (1-{DATA_FORMAT}); update it"
                )
            data = cls(str(z["robot"]), z["obs"].astype(np.float32), z["actions"].astype(np.float32))
            if fmt >= 2:
                data.variant = z["variant"].astype(np.int64)
                data.base_desc = z["base_desc"].astype(np.float32)
                data.joint_desc = z["joint_desc"].astype(np.float32)
        data.check(str(path))
        return data

    def check(self, where: str) -> None:
        """One-line ``ValueError`` when the descriptors do not fit the samples (or this UniLegs' descriptor layout)."""
        if self.variant is None or self.base_desc is None or self.joint_desc is None:
            return
        v, b, j = self.variant, self.base_desc, self.joint_desc
        n = self.actions.shape[1]
        if v.shape != (len(self.obs),) or (len(v) and not 0 <= v.min() <= v.max() < len(b)):
            raise ValueError(f"{where}: variant indices do not fit {len(self.obs)} samples and {len(b)} variants")
        if b.shape[1:] != (BASE_DESC_SIZE,) or j.shape != (len(b), n, JOINT_DESC_SIZE):
            raise ValueError(
                f"{where}: descriptors of shape {b.shape} / {j.shape}, this UniLegs builds (V, {BASE_DESC_SIZE}) / "
                f"(V, {n}, {JOINT_DESC_SIZE}): collect the pairs again"
            )

    def extend(self, other: RobotData) -> RobotData:
        (va, ba, ja), (vb, bb, jb) = self.descriptors(), other.descriptors()
        return RobotData(
            self.robot,
            np.concatenate([self.obs, other.obs]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([va, vb + len(ba)]),
            np.concatenate([ba, bb]),
            np.concatenate([ja, jb]),
        )


# ---- 1. collection ---------------------------------------------------------------------------------------------------
def rollout_pairs(
    desc: RobotDescription,
    driver,
    labeller,
    pairs: int,
    num_envs: int,
    seed: int,
    cfg: dict | None = None,
    action_noise: float = 0.1,
) -> RobotData:
    """Run ``driver`` (obs -> action) in the training env; label every visited observation with ``labeller``."""
    from unilegs.training.env import LocomotionEnv
    from unilegs.training.presets import load_config

    env = LocomotionEnv(desc, cfg or load_config("cpu"), num_envs=num_envs, seed=seed)
    rng = np.random.default_rng(seed)
    obs_buf, act_buf, var_buf, have = [], [], [], 0
    obs = env.get_observations()["policy"].numpy()
    bar = tqdm(total=pairs, desc=f"pairs {desc.name}", unit="pair", leave=False, disable=None)  # terminals only
    with torch.inference_mode():
        while have < pairs:
            label = np.asarray(_label(labeller, obs, env), dtype=np.float32)
            drive = label if driver is labeller else np.asarray(_drive(driver, obs, env), dtype=np.float32)
            obs_buf.append(obs.copy())
            act_buf.append(np.clip(label, -1.0, 1.0))
            var_buf.append(env.variant.copy())  # the variant each env ran when this observation was taken
            have += len(obs)
            bar.update(len(obs))
            noisy = drive + rng.normal(0.0, action_noise, drive.shape).astype(np.float32)
            out, _, _, _ = env.step(torch.from_numpy(np.clip(noisy, -1.0, 1.0)))
            obs = out["policy"].numpy()
    bar.close()
    return RobotData(
        desc.name,
        np.concatenate(obs_buf)[:pairs],
        np.concatenate(act_buf)[:pairs],
        np.concatenate(var_buf)[:pairs],
        env.morph.base_desc.astype(np.float32),
        env.morph.joint_desc.astype(np.float32),
    )


class DampingSplitTeacher:
    """Two teachers of one robot, chosen per env by the env's leg-joint damping: ``damped`` labels the envs whose
    mean joint damping is >= ``above`` N m s/rad, ``light`` the rest. Why: one teacher trained across 0.1-2.5
    compromises (it overshoots on lightly damped joints and is slow on damped ones); two teachers, each good in its
    band, give labels that differ with the damping, which the student can only tell from the observation history."""

    needs_damping = True  # ``calibration.label`` passes each env's damping

    def __init__(self, light, damped, above: float) -> None:
        self.light, self.damped, self.above = light, damped, float(above)

    def __call__(self, obs: np.ndarray, damping: np.ndarray) -> np.ndarray:
        heavy = np.asarray(damping) >= self.above
        light = np.asarray(self.light(obs), dtype=np.float32)
        if not heavy.any():
            return light
        return np.where(heavy[:, None], np.asarray(self.damped(obs), dtype=np.float32), light)


def _label(labeller, obs: np.ndarray, env) -> np.ndarray:
    """The labeller's actions for ``obs``; a ``DampingSplitTeacher`` or ``CalibratedTeacher`` also gets each env's
    mean leg-joint damping."""
    return label(labeller, obs, env.randomizer.damping.mean(axis=1))


def load_labeller(
    checkpoint: str | Path,
    damped: tuple[str, float] | None = None,
    env_overrides: dict | None = None,
    calibrate: str | None = None,
    log=print,
):
    """(description, labeller, env config) of a teacher checkpoint; with ``damped`` = (checkpoint, D), a
    ``DampingSplitTeacher`` of the two whose rollouts run in the damped teacher's training env (with
    ``env_overrides`` laid over it, as DAgger's rollouts are): it must draw joint damping across D, or one of the two
    would label nothing. ``calibrate``: a ``calibration.REFERENCES`` entry, the labeller's commands calibrated over
    the damping its rollouts draw (``calibration.calibrate``, the measured table to ``log``). A one-line
    ``ValueError`` when they do not fit."""
    from unilegs.training.evaluate import load_robot_teacher, load_teacher
    from unilegs.training.presets import deep_merge

    desc, labeller, cfg = load_teacher(checkpoint)
    if damped is not None:
        path, above = damped
        try:
            _, dact, cfg = load_robot_teacher(desc.name, path)
        except ValueError as e:
            raise ValueError(f"--damped-teacher {desc.name}={path}: {e}") from None
        _check_split(path, above, deep_merge(cfg, env_overrides or {}))
        labeller = DampingSplitTeacher(labeller, dact, above)
    if calibrate is not None:
        env = deep_merge(env_config_of(cfg), env_overrides or {})
        try:
            labeller = calibrate_labels(desc, labeller, env, calibrate, log=log) or labeller
        except ValueError as e:
            raise ValueError(f"--calibrate-commands: teacher of {desc.name} ({checkpoint}): {e}") from None
    return desc, labeller, cfg


def _check_split(path: str, above: float, cfg: dict) -> None:
    jd = cfg.get("randomization", {}).get("joint_damping", {})
    lo, hi = jd.get("range", (0.0, 0.0))
    if not (jd.get("enabled") and lo < above < hi):
        raise ValueError(
            f"--damped-teacher {path}: its rollouts must draw joint damping on both sides of {above:g} "
            f"([randomization.joint_damping] with any --dagger-set: enabled {jd.get('enabled')}, range {[lo, hi]})"
        )


def _drive(driver, obs: np.ndarray, env) -> np.ndarray:
    """The driver's actions for ``obs``; a ``VariantStudent`` also gets each env's own variant's descriptors."""
    if isinstance(driver, VariantStudent):
        return driver(obs, *env.variant_descriptors())
    return driver(obs)


def with_engine(cfg: dict, engine: str | None = None, device: str | None = None) -> dict:
    """A teacher's env config with its simulator switched (``[env] engine`` / ``device``); None keeps the config's."""
    over = {k: v for k, v in (("engine", engine), ("device", device)) if v}
    return {**cfg, "env": {**cfg["env"], **over}} if over else cfg


def collect(
    teacher_checkpoint: str | Path,
    pairs: int,
    num_envs: int,
    seed: int = 0,
    engine: str | None = None,
    device: str | None = None,
    damped: tuple[str, float] | None = None,
    calibrate: str | None = None,
    log=print,
) -> RobotData:
    """(obs, teacher action) pairs from a teacher checkpoint written by ``unilegs-train teacher``; ``engine`` /
    ``device`` run the rollouts on another simulator (``--engine warp --device cuda``), the teacher acts on the CPU;
    ``damped`` = (checkpoint, D): that teacher labels and drives the envs at joint damping >= D; ``calibrate``: its
    commands calibrated across damping (both ``load_labeller``)."""
    desc, act, cfg = load_labeller(teacher_checkpoint, damped, calibrate=calibrate, log=log)
    return rollout_pairs(desc, act, act, pairs, num_envs, seed, with_engine(env_config_of(cfg), engine, device))


# ---- 2. offline distillation ----------------------------------------------------------------------------------------
@dataclass
class _Split:
    desc: RobotDescription
    obs: torch.Tensor
    actions: torch.Tensor
    variant: torch.Tensor  # (S,) each sample's row of base_desc / joint_desc
    base_desc: torch.Tensor  # (V, 6)
    joint_desc: torch.Tensor  # (V, n, 17)


def _split(data: RobotData, val_frac: float, rng: np.random.Generator, device: str = "cpu") -> tuple[_Split, _Split]:
    desc = load_robot(data.robot)
    idx = rng.permutation(len(data.obs))
    n_val = max(1, int(len(idx) * val_frac))
    variant, base, joints = data.descriptors()
    bd = torch.from_numpy(np.asarray(base, np.float32)).to(device)
    jd = torch.from_numpy(np.asarray(joints, np.float32)).to(device)
    var = torch.from_numpy(np.asarray(variant, np.int64)).to(device)

    def part(ix):
        obs, actions = torch.from_numpy(data.obs[ix]).to(device), torch.from_numpy(data.actions[ix]).to(device)
        return _Split(desc, obs, actions, var[ix], bd, jd)

    return part(idx[n_val:]), part(idx[:n_val])


def _loss(model: nn.Module, s: _Split, ix: torch.Tensor | slice, descriptor_noise: float = 0.0) -> torch.Tensor:
    obs = s.obs[ix]
    base, joints = split_observation(obs, s.desc.num_joints)
    which = s.variant[ix]  # each sample its own variant's descriptors
    bd, jd = augment_descriptors(s.base_desc[which], s.joint_desc[which], descriptor_noise)
    pred = model(base, joints, bd, jd)
    return torch.mean((pred - s.actions[ix]) ** 2)


@dataclass
class DistillResult:
    model: nn.Module
    history: list[dict] = field(default_factory=list)
    best_val: float = math.inf
    seconds: float = 0.0


def distill(
    datasets: list[RobotData],
    kind: str = "transformer",
    epochs: int = 40,
    batch_size: int = 1024,
    lr: float = 5e-4,
    patience: int = 6,
    val_frac: float = 0.1,
    seed: int = 0,
    model: nn.Module | None = None,
    hparams: dict | None = None,
    descriptor_noise: float = 0.0,
    log=print,
    device: str = "cpu",
) -> DistillResult:
    """Train (or fine-tune ``model``) on all robots' pairs; returns the best-validation model (on the CPU, whatever
    ``device`` it trained on: "cpu", "cuda" or "cuda:<i>").

    A new student is ``make_student(kind, **hparams)`` (the paper's sizes when ``hparams`` is empty).
    ``descriptor_noise`` jitters the morphology descriptors of training batches (``augment_descriptors``);
    validation always uses the exact descriptors.
    """
    if any(d.robot == TEST_ROBOT for d in datasets):
        raise ValueError(f"{TEST_ROBOT} is the held-out test robot: it never enters distillation")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    splits = [_split(d, val_frac, rng, device) for d in datasets]
    train, val = [s[0] for s in splits], [s[1] for s in splits]
    model = (model if model is not None else make_student(kind, **(hparams or {}))).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    per_robot = max(1, batch_size // len(train))
    steps_per_epoch = max(1, max(len(s.obs) for s in train) // per_robot)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch, eta_min=lr * 0.05)
    result, best_state, bad, t0 = DistillResult(model), None, 0, time.perf_counter()
    for epoch in range(epochs):
        model.train()
        total = 0.0
        for _ in tqdm(range(steps_per_epoch), desc=f"epoch {epoch}", unit="batch", leave=False, disable=None):
            loss = torch.stack(
                [
                    _loss(model, s, torch.randint(len(s.obs), (per_robot,), device=device), descriptor_noise)
                    for s in train
                ]
            ).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            sched.step()
            total += loss.item()
        model.eval()
        with torch.inference_mode():
            per = {s.desc.name: float(_loss(model, s, slice(None))) for s in val}
        v = sum(per.values()) / len(per)
        result.history.append({"epoch": epoch, "train_mse": total / steps_per_epoch, "val_mse": v, "per_robot": per})
        log(
            f"epoch {epoch:3d}  train mse {total / steps_per_epoch:.5f}  val mse {v:.5f}  "
            + " ".join(f"{k} {x:.4f}" for k, x in per.items())
        )
        if v < result.best_val - 1e-6:
            result.best_val, bad = v, 0
            best_state = {k: t.detach().clone() for k, t in model.state_dict().items()}
        else:
            bad += 1
            if bad >= patience:
                log(f"early stop after epoch {epoch} (no val improvement for {patience} epochs)")
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    result.model = model.to("cpu")  # rollouts, export and checkpoints use the CPU model
    result.seconds = time.perf_counter() - t0
    return result


def save_student(model: nn.Module, path: str | Path, train_robots: list[str], extra: dict | None = None) -> None:
    torch.save(
        {
            "format": STUDENT_FORMAT,
            "student": model.kind,
            "hparams": model.hparams,
            "state_dict": model.state_dict(),
            "train_robots": list(train_robots),
            "parameters": parameter_count(model),
            **(extra or {}),
        },
        path,
    )


# ---- 3. DAgger ------------------------------------------------------------------------------------------------------
def numpy_act_fn(policy: nn.Module):
    """obs array -> action array through a torch policy (obs (B, obs_size) -> actions (B, n)), no gradients."""

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return policy(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    return act


def student_act_fn(model: nn.Module, desc: RobotDescription):
    return numpy_act_fn(RobotPolicy(model, desc).eval())


class VariantStudent:
    """A student driving a training env (DAgger's rollouts): each env's observation goes in with the descriptors of
    the robot that env runs now (``env.variant_descriptors()``, which ``rollout_pairs`` passes). Why not
    ``student_act_fn``: with ``[family] enabled`` a teacher's envs run many variants of its robot, and one baked-in
    descriptor would steer every variant as if it were the robot itself, unlike the labels' descriptors."""

    def __init__(self, model: nn.Module, num_joints: int) -> None:
        self.model, self.num_joints = model.eval(), num_joints

    def __call__(self, obs: np.ndarray, base_desc: np.ndarray, joint_desc: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            base, joints = split_observation(torch.as_tensor(obs, dtype=torch.float32), self.num_joints)
            bd = torch.as_tensor(base_desc, dtype=torch.float32)
            jd = torch.as_tensor(joint_desc, dtype=torch.float32)
            return self.model(base, joints, bd, jd).numpy()


def dagger(
    model: nn.Module,
    datasets: list[RobotData],
    teachers: dict[str, str],
    rounds: int,
    pairs: int,
    num_envs: int,
    epochs: int,
    batch_size: int,
    lr: float,
    seed: int = 0,
    descriptor_noise: float = 0.0,
    log=print,
    device: str = "cpu",
    engine: str | None = None,
    sim_device: str | None = None,
    env_overrides: dict | None = None,
    damped: dict[str, tuple[str, float]] | None = None,
    calibrate: dict[str, str] | None = None,
    history: list[dict] | None = None,
) -> tuple[nn.Module, list[RobotData]]:
    """Student acts, teachers label, aggregate, retrain; ``rounds`` times. Retraining runs on ``device``; the
    rollouts on ``engine`` / ``sim_device`` (None: each teacher's config), student and teachers acting on the CPU;
    ``env_overrides`` is laid over every teacher's env config for the rollouts (e.g. a damping range); ``damped``:
    {robot: (checkpoint, D)}, a second teacher for that robot's states at joint damping >= D; ``calibrate``:
    {robot: reference}, those teachers' commands calibrated across the damping their rollouts draw (both
    ``load_labeller``); ``history``: each retraining epoch's record is appended to it, with its ``dagger_round``."""
    from unilegs.training.presets import deep_merge

    data = {d.robot: d for d in datasets}
    for r in range(rounds):
        for robot, ckpt in teachers.items():
            split, ref = (damped or {}).get(robot), (calibrate or {}).get(robot)
            desc, teacher, cfg = load_labeller(ckpt, split, env_overrides, ref, log)
            new = rollout_pairs(
                desc,
                VariantStudent(model, desc.num_joints),  # each env's own variant's descriptors
                teacher,
                pairs,
                num_envs,
                seed + 100 * (r + 1),
                deep_merge(with_engine(env_config_of(cfg), engine, sim_device), env_overrides or {}),
                action_noise=0.0,
            )
            data[robot] = data[robot].extend(new)
        log(f"dagger round {r + 1}: {sum(len(d.obs) for d in data.values())} pairs")
        res = distill(
            list(data.values()),
            model=model,
            epochs=epochs,
            batch_size=batch_size,
            lr=lr,
            seed=seed + r,
            descriptor_noise=descriptor_noise,
            log=log,
            device=device,
        )
        model = res.model
        if history is not None:
            history.extend({**h, "dagger_round": r + 1} for h in res.history)
    return model, list(data.values())


# ---- 4. Table III ---------------------------------------------------------------------------------------------------
ROW_KINDS = ("train", "held_out", "test", "model")  # the table's sections, in order
ROBOT_NAMES = {
    "a1": "A1",
    "aliengo": "Aliengo",
    "anymal": "ANYmal",
    "hexapod": "6-legged",
    "octopod": "8-legged",
    "go2": "Go2 (test)",
}


@dataclass(frozen=True)
class TableRow:
    """One row of Table III: ``desc`` on ``model``, students and the teacher of ``robot`` scored alike on it.

    ``kind``: "train" (a training robot), "test" (the zero-shot test robot), "held_out" (held-out variant ``variant``
    of a training robot's family: ``desc`` is the variant) or "model" (``robot`` on a model file, ``model``
    "menagerie" or an MJCF path). The normaliser is always ``robot``'s teacher run on the same ``desc`` and ``model``,
    so a row measures what the student loses against the teacher there, not what the model gap costs both."""

    key: str
    robot: str
    kind: str
    desc: RobotDescription
    model: str = "builtin"
    variant: int | None = None


def robot_row(robot: str, desc: RobotDescription) -> TableRow:
    return TableRow(robot, robot, "test" if robot == TEST_ROBOT else "train", desc)


def held_out_rows(robot: str, desc: RobotDescription, family_table: dict | None, where: str) -> list[TableRow]:
    """The rows of the held-out variants of the family ``family_table`` (the ``[family]`` of ``robot``'s teacher,
    read from ``where``) describes; one-line ``ValueError`` when that teacher trained on no family."""
    from unilegs.training.families import family_config, held_out_variants
    from unilegs.training.presets import ConfigError

    try:
        fc = family_config(family_table)
    except ConfigError as e:  # it names the key, not the file
        raise ValueError(f"{robot}: {where}: {e}") from None
    if not fc.enabled:
        raise ValueError(
            f"{robot}: its teacher did not train on a morphology family ([family] enabled is not true in {where}), "
            "so it has no held-out variants"
        )
    if fc.held_out_count == 0:
        raise ValueError(
            f"{robot}: its teacher's family has no held-out variants ([family] held_out_count = 0 in {where})"
        )
    return [
        TableRow(f"{robot}#held_out{v.index}", robot, "held_out", v.desc, variant=v.index)
        for v in held_out_variants(desc, fc)
    ]


def model_row(
    robot: str, desc: RobotDescription, model: str, terrain: str = "flat", difficulty: str = "medium"
) -> TableRow:
    """The row of ``robot`` on a model file, checked now (one env built on it, on the table's terrain): a missing or
    foreign file, joints or feet it lacks give their one-line ``ValueError`` before any evaluation runs."""
    from unilegs.training.env import LocomotionEnv
    from unilegs.training.evaluate import eval_config

    cfg = eval_config(terrain, difficulty=difficulty, leg_length=desc.leg_length)
    LocomotionEnv(desc, cfg, num_envs=1, model=model)
    return TableRow(f"{robot}@{model}", robot, "model", desc, model)


def normalized_rewards(
    students: dict[str, nn.Module],
    teachers: dict,
    rows: list[TableRow],
    episodes: int = 2,
    seed: int = 0,
    terrain: str = "flat",
    difficulty: str = "medium",
    reward: str = "training",
) -> dict:
    """{row key: {"teacher_return": .., "<student>": normalized, "<student>_return": .., ...}}: every student and the
    row's teacher (``teachers[row.robot]``, an act_fn) on the row's description and model, with the same seeds,
    commands, initial states, terrain, ``difficulty`` and ``reward`` (``evaluate.evaluate_policy``)."""
    from unilegs.training.evaluate import evaluate_policy

    conditions = {"terrain": terrain, "difficulty": difficulty, "episodes": episodes, "seed": seed, "reward": reward}
    table: dict[str, dict] = {}
    for row in rows:
        t = evaluate_policy(row.desc, teachers[row.robot], model=row.model, **conditions)
        out = {"robot": row.robot, "kind": row.kind, "model": row.model, "variant": row.variant, **conditions}
        out |= {"teacher_return": t["return"], "teacher_fall_rate": t["fall_rate"]}
        out["teacher_per_command"] = per_command(t)
        out["teacher_episode_returns"] = _rounded(t["episode_returns"])
        for name, model in students.items():
            act = student_act_fn(model, row.desc)  # the row's own descriptor: a variant's for a variant
            s = evaluate_policy(row.desc, act, model=row.model, **conditions)
            out[name] = s["return"] / t["return"] if t["return"] > 0 else float("nan")
            out[f"{name}_se"] = ratio_se(s["episode_returns"], t["episode_returns"], episodes)
            out[f"{name}_return"] = s["return"]
            out[f"{name}_episode_returns"] = _rounded(s["episode_returns"])
            out[f"{name}_fall_rate"] = s["fall_rate"]
            out[f"{name}_per_command"] = per_command(s)
        table[row.key] = out
    return table


def _rounded(returns: list[float]) -> list[float]:
    """Episode returns for a table's JSON: 4 decimals are far below any standard error and halve the file."""
    return [round(float(r), 4) for r in returns]


def ratio_se(num: list[float] | np.ndarray, den: list[float] | np.ndarray, episodes: int) -> float:
    """Standard error of mean(num) / mean(den) over a row's paired episodes (the same seed, command, start and
    terrain for both), stratified by command (``episodes`` a command, in command order): the delta method on
    d = num - ratio x den. A normalized reward is a student's returns over the teacher's; the difference of two
    students is their return differences over the teacher's. NaN below 2 episodes a command or for a non-positive
    ``den``."""
    if episodes < 2 or np.mean(den) <= 0:
        return float("nan")
    n, t = (np.asarray(x, dtype=np.float64).reshape(-1, episodes) for x in (num, den))
    d = n - n.mean() / t.mean() * t
    return float(np.sqrt(d.var(axis=1, ddof=1).sum() / episodes) / n.shape[0] / t.mean())


def difference_se(row: dict, a: str, b: str) -> float:
    """Standard error of student ``a``'s normalized reward minus ``b``'s on a row (``ratio_se`` of their paired
    return differences over the teacher's returns); NaN for a table written without episode returns."""
    sa, sb, t = (row.get(f"{k}_episode_returns") for k in (a, b, "teacher"))
    if sa is None or sb is None or t is None:
        return float("nan")
    return ratio_se(np.subtract(sa, sb), t, int(row.get("episodes", 0)))


def per_command(result: dict) -> list[dict]:
    """Where a row's return comes from: per command, its return, errors and falls (an ``evaluate_policy`` result)."""
    keys = ("return", "lin_vel_error", "yaw_rate_error", "fall")
    return [{"command": c["command"], **{k: c[k] for k in keys}} for c in result["per_command"]]


def row_kind(key: str, row: dict) -> str:
    """A row's section; tables written before the row kinds have robots only."""
    return row.get("kind") or ("test" if key == TEST_ROBOT else "train")


def row_label(key: str, row: dict) -> str:
    """The Morphology column: "A1", "A1 held-out 3", "Go2 (test), Menagerie model", "A1, a1.xml model"."""
    robot = row.get("robot", key)
    name, kind = ROBOT_NAMES.get(robot, robot), row_kind(key, row)
    if kind == "held_out":
        return f"{name} held-out {row['variant']}"
    if kind == "model":
        return f"{name}, {'Menagerie' if row['model'] == 'menagerie' else Path(row['model']).name} model"
    return name


def table_sections(table: dict) -> dict[str, list[str]]:
    """The table's row keys by section (``ROW_KINDS``), in table order."""
    return {k: [key for key in table if row_kind(key, table[key]) == k] for k in ROW_KINDS}


def format_table(table: dict, students: list[str]) -> str:
    """The paper's Table III as Markdown: training robots and their average, held-out variants and theirs, then the
    zero-shot test robot and the robots on model files. Rows that carry episode returns show each value's standard
    error (``ratio_se``) and, for two or more students, a column of the first minus the second with the standard
    error of that paired difference, starred where it is more than twice its error."""
    cols = [f"STU ({s})" for s in students]
    pair = students[:2] if len(students) >= 2 else None
    if pair:
        cols.append(f"{pair[0]} - {pair[1]}")
    lines = ["| Morphology | Teacher | " + " | ".join(cols) + " |", "|---" * (2 + len(cols)) + "|"]

    def cell(value: float, se: float, star: bool = False) -> str:
        text = f"{value:.4f}" if math.isnan(se) else f"{value:.4f} ± {se:.4f}"
        return text + (" *" if star and not math.isnan(se) and abs(value) > 2 * se else "")

    def mean_cell(values: list[float], errors: list[float], star: bool = False) -> str:
        """One row's cell, or the mean of rows with sqrt(sum se^2) / k (the rows taken as independent)."""
        return cell(float(np.mean(values)), float(np.sqrt(np.sum(np.square(errors)))) / len(values), star)

    def line(label: str, keys: list[str]) -> str:
        cells = [
            mean_cell([table[k][s] for k in keys], [table[k].get(f"{s}_se", float("nan")) for k in keys])
            for s in students
        ]
        if pair:
            diffs = [table[k][pair[0]] - table[k][pair[1]] for k in keys]
            cells.append(mean_cell(diffs, [difference_se(table[k], *pair) for k in keys], star=True))
        return f"| {label} | 1.0000 | " + " | ".join(cells) + " |"

    section = table_sections(table)
    for kind, average in (("train", "*Average (training)*"), ("held_out", "*Average (held-out variants)*")):
        for key in section[kind]:
            lines.append(line(row_label(key, table[key]), [key]))
        if section[kind]:
            lines.append(line(average, section[kind]))
    for key in section["test"] + section["model"]:
        lines.append(line(row_label(key, table[key]), [key]))
    return "\n".join(lines)
