"""Teacher training: a ``LocomotionEnv`` + rsl-rl-lib 5.5.1's ``OnPolicyRunner`` (PPO, asymmetric critic).

A run directory holds ``config.toml`` (the resolved config, written before the first iteration), TensorBoard event
files, and ``model_<it>.pt`` checkpoints every ``runner.save_interval`` iterations (plus the last one). ``--resume``
continues from the newest checkpoint of the directory with the config saved there.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import pickle
import re
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from unilegs.checks import number
from unilegs.contract import ObservationLayout
from unilegs.robot import RobotDescription, load_robot
from unilegs.training import distributed
from unilegs.training.env import LocomotionEnv
from unilegs.training.models import init_action_mean
from unilegs.training.presets import load_config, read_config, runner_config, save_config, validate
from unilegs.training.sim import check_engine, resolve_device
from unilegs.training.stance import standing_action
from unilegs.training.students import is_unsafe_pickle, load_error_line, unsafe_pickle_reason


class TimeBudgetReached(Exception):
    """Raised by ``ProgressLogger`` after the iteration that used up ``--max-minutes``; ``train`` saves and stops."""


class ProgressLogger(Logger):
    """rsl_rl's logger (TensorBoard, episode statistics), printing one line per iteration instead of a block.

    It also keeps the run's training time (collection + learning, summed over iterations) and ends the run once it
    passes ``max_minutes``: rsl_rl's loop has no time limit, and the logger is the hook it calls every iteration.
    """

    elapsed_s: float = 0.0
    max_minutes: float | None = None

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float, **kw) -> None:
        if self.writer is None:
            return
        steps = self.cfg["num_steps_per_env"] * self.num_envs
        err = [float(e["metrics/lin_vel_error"]) for e in self.ep_extras if "metrics/lin_vel_error" in e]
        ratio = [float(e["metrics/tracking_ratio"]) for e in self.ep_extras if "metrics/tracking_ratio" in e]
        with contextlib.redirect_stdout(io.StringIO()):
            super().log(
                it=it, start_it=start_it, total_it=total_it, collect_time=collect_time, learn_time=learn_time, **kw
            )
        rew = statistics.mean(self.rewbuffer) if self.rewbuffer else float("nan")
        length = statistics.mean(self.lenbuffer) if self.lenbuffer else float("nan")
        self.elapsed_s += collect_time + learn_time
        print(
            f"it {it:5d}/{total_it} | {steps / (collect_time + learn_time):7.0f} steps/s "
            f"(collect {collect_time:.2f}s, learn {learn_time:.2f}s) | reward {rew:7.3f} | ep len {length:6.1f} | "
            f"lin-vel err {np.mean(err) if err else float('nan'):.3f} m/s | "
            f"tracking {np.mean(ratio) if ratio else float('nan'):.3f} | "
            f"std {kw['action_std'].mean().item():.3f} | {self.elapsed_s / 60:6.2f} min",
            flush=True,
        )
        if self.max_minutes is not None and self.elapsed_s >= 60.0 * self.max_minutes:
            raise TimeBudgetReached(it)


def set_threads(cfg: dict) -> None:
    n = int(cfg["env"]["torch_threads"]) or os.cpu_count() or 1
    torch.set_num_threads(n)


def make_runner(
    desc: RobotDescription, cfg: dict, log_dir: str | None, seed: int = 0, num_envs: int | None = None
) -> tuple[LocomotionEnv, OnPolicyRunner]:
    """The env and the PPO runner of a config; a fresh actor starts at the standing action (``runner.stand_init``)."""
    set_threads(cfg)
    torch.manual_seed(seed)
    env = LocomotionEnv(desc, cfg, num_envs=num_envs, seed=seed + distributed.rank())  # each GPU its own episodes
    device = resolve_device(str(cfg["env"].get("device", "cpu")))  # under torchrun: cuda:<LOCAL_RANK>
    rcfg = runner_config(cfg)
    ref = cfg["runner"]["entropy_reference_joints"]
    if ref:  # the Gaussian's entropy sums over actions: keep the bonus per action, not per robot, constant
        rcfg["algorithm"]["entropy_coef"] *= float(ref) / desc.num_joints
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints both networks; the config file has them
        runner = OnPolicyRunner(env, rcfg, log_dir=log_dir, device=device)
    old = runner.logger
    runner.logger = ProgressLogger(
        log_dir=log_dir,
        cfg=rcfg,
        env_cfg=cfg,
        num_envs=env.num_envs,
        is_distributed=runner.is_distributed,  # rank 0 logs and saves; the others only train
        gpu_world_size=runner.gpu_world_size,
        gpu_global_rank=runner.gpu_global_rank,
        device=device,
    )
    runner.logger.git_status_repos = []  # rsl_rl would diff its own site-packages install; nothing to record there
    del old
    if cfg["runner"]["fused_adam"] and rcfg["algorithm"].get("optimizer", "adam") == "adam":
        # torch's CPU Adam defaults to a per-tensor Python loop; the fused kernel does the same update in one call
        alg = runner.alg
        params = itertools.chain(alg.actor.parameters(), alg.critic.parameters())
        alg.optimizer = torch.optim.Adam(params, lr=alg.learning_rate, fused=True)
    if cfg["runner"]["stand_init"]:
        init_action_mean(runner.alg.actor, standing_action(desc))
    return env, runner


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    ckpts = [
        (int(m.group(1)), p)
        for p in Path(run_dir).glob("model_*.pt")
        if (m := re.fullmatch(r"model_(\d+)\.pt", p.name))
    ]
    return max(ckpts)[1] if ckpts else None


def _read_init(init: str | Path) -> dict:
    """The checkpoint ``--init`` names, as plain data; one-line ``ValueError`` for anything that is not a teacher's."""
    try:
        state = torch.load(init, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:  # junk, or objects that could run code: refused in one line
        why = unsafe_pickle_reason(e) if is_unsafe_pickle(e) else load_error_line(e)
        raise ValueError(f"--init {init}: not a readable teacher checkpoint ({why})") from e
    except Exception as e:  # missing, a folder, empty (EOFError), truncated: torch raises many kinds
        raise ValueError(f"--init {init}: not a readable teacher checkpoint ({load_error_line(e)})") from e
    if not isinstance(state, dict) or "actor_state_dict" not in state:
        raise ValueError(f"--init {init}: not a teacher checkpoint (no actor_state_dict)")
    return state


def _check_init_fits(state: dict, desc: RobotDescription, cfg: dict, init: str | Path) -> None:
    """One-line ``ValueError`` when ``--init``'s actor is not the one this run builds (another robot's joint count,
    another network size), found from the shapes alone, before the run folder and the env exist."""
    if cfg["actor"].get("class_name") != "MLPModel":
        return  # another actor class: its load_state_dict after the env is built says whether it fits
    obs = ObservationLayout(desc.num_joints).size
    dims = [obs, *(int(h) for h in cfg["actor"]["hidden_dims"]), desc.num_joints]
    want = list(zip(dims[1:], dims[:-1], strict=True))  # (out, in) per layer, as torch stores Linear weights
    weights = sorted(
        (k for k in state["actor_state_dict"] if re.fullmatch(r"mlp\.\d+\.weight", k)),
        key=lambda k: int(k.split(".")[1]),
    )
    have = [tuple(state["actor_state_dict"][k].shape) for k in weights]
    if have != want:

        def sizes(shapes: list) -> str:  # (out, in) per layer -> "225 -> 256 -> ... -> 12"
            return " -> ".join(str(n) for n in [shapes[0][1], *(o for o, _ in shapes)]) if shapes else "none"

        raise ValueError(
            f"--init {init}: does not fit this actor (its layers {sizes(have)}; {desc.name} with hidden_dims "
            f"{dims[1:-1]} needs {sizes(want)})"
        )


def train(
    robot: str,
    preset: str = "cpu",
    iterations: int | None = None,
    resume: bool = False,
    terrain: str | None = None,
    out: str | Path | None = None,
    seed: int = 0,
    overrides: dict | None = None,
    max_minutes: float | None = None,
    init: str | Path | None = None,
) -> Path:
    """Train a teacher; returns the run directory. ``max_minutes`` ends it earlier, by training time; ``init``
    starts the actor (weights, observation normaliser, action std) from another teacher's checkpoint of the same
    robot, e.g. a flat-ground teacher fine-tuned on terrain and randomised dynamics (the critic starts fresh)."""
    if max_minutes is not None:
        number("--max-minutes", max_minutes, 0.0, 1e5, lo_open=True, unit="min")
        if distributed.world_size() > 1:  # only rank 0 keeps the clock: the other ranks would wait for it forever
            raise ValueError("--max-minutes is not supported under torchrun; pass --iterations")
    run_dir = Path(out) if out else Path("runs") / "teacher" / f"{robot}-{preset}"
    if resume:
        if not (run_dir / "config.toml").is_file():
            raise FileNotFoundError(f"--resume: no config.toml in {run_dir}")
        cfg = read_config(run_dir / "config.toml")
        validate(cfg, load_config("cpu"), where=str(run_dir / "config.toml"))  # a run of an older schema: say so
        seed = int(cfg.get("seed", seed)) + 1  # a resumed run must not replay the same random stream
    else:
        old = latest_checkpoint(run_dir)
        if old is not None:  # a new run would interleave its model_N.pt with the old run's, and pack the wrong one
            raise FileExistsError(
                f"{run_dir} already holds checkpoints of an earlier run (newest {old.name}); pass "
                "--resume to continue it, or --out a new directory"
            )
        over = dict(overrides or {})
        if terrain:
            over.setdefault("terrain", {})["kind"] = terrain
        cfg = load_config(preset, over)
        cfg["robot"], cfg["seed"] = robot, seed
        cfg["run_name"] = f"{robot}-{preset}-{cfg['terrain']['kind']}"
    check_engine(str(cfg["env"].get("engine", "batch")), str(cfg["env"].get("device", "cpu")))  # before anything
    desc = load_robot(cfg.get("robot", robot))
    init_state = None
    if init is not None and not resume:  # before the run folder and env: unreadable, or another actor's shapes
        init_state = _read_init(init)
        _check_init_fits(init_state, desc, cfg, init)
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    env, runner = make_runner(desc, cfg, str(run_dir), seed)
    if resume:
        ckpt = latest_checkpoint(run_dir)
        if ckpt is None:
            raise FileNotFoundError(f"--resume: no model_*.pt in {run_dir}")
        # rsl_rl's runner.load unpickles with weights_only=False: load the file as plain data first, so a crafted
        # one is refused (pickle.UnpicklingError) before it can run anything
        torch.load(ckpt, map_location="cpu", weights_only=True)
        runner.load(str(ckpt))
        runner.current_learning_iteration += 1  # rsl_rl stores the last finished iteration; continue after it
        print(f"resumed from {ckpt} (iteration {runner.current_learning_iteration})")
    if init_state is not None:
        try:
            runner.alg.actor.load_state_dict(init_state["actor_state_dict"])
        except RuntimeError as e:  # another robot's or another network size's actor
            raise ValueError(f"--init {init}: does not fit this actor ({str(e).splitlines()[0]})") from e
        cfg["init"] = str(init)
        print(f"actor initialised from {init}", flush=True)
    if distributed.is_main():
        save_config(cfg, run_dir / "config.toml")
    n = int(iterations if iterations is not None else cfg["runner"]["max_iterations"])
    print(
        f"unilegs-train: {desc.name}, preset {cfg['preset']}, terrain {cfg['terrain']['kind']}, "
        f"{env.num_envs} envs, obs {env.obs_dims}, {n} iterations -> {run_dir} (setup {time.time() - t0:.1f}s)",
        flush=True,
    )
    runner.logger.max_minutes = max_minutes
    try:
        runner.learn(n, init_at_random_ep_len=not resume)
    except TimeBudgetReached:  # raised from the logger, before rsl_rl saved this iteration: save and close as it would
        runner.save(str(run_dir / f"model_{runner.current_learning_iteration}.pt"))
        runner.logger.stop_logging_writer()
        print(
            f"unilegs-train: --max-minutes {max_minutes:g} reached after iteration {runner.current_learning_iteration}",
            flush=True,
        )
    return run_dir


def pack_teacher(run_dir: str | Path, out_dir: str | Path) -> Path:
    """A small, committable copy of a run's newest teacher: the actor weights (no optimizer, no critic) and config.

    ``load_teacher`` reads the result like a full checkpoint (it only needs ``actor_state_dict`` and the config).
    """
    import shutil

    run, out = Path(run_dir), Path(out_dir)
    # every check before the first byte changes: a pack replaces the destination's model_*.pt
    if not run.is_dir():
        raise FileNotFoundError(f"--run {run_dir}: no such run directory")
    ckpt = latest_checkpoint(run)
    if ckpt is None:
        raise FileNotFoundError(f"--run {run_dir}: no model_*.pt checkpoint in it")
    if not (run / "config.toml").is_file():
        raise FileNotFoundError(f"--run {run_dir}: no config.toml beside {ckpt.name}")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out_dir} is a file; give a folder such as models/teachers/<robot>")
    if out.resolve() == run.resolve():
        raise ValueError(f"--out {out_dir} is the run itself; a pack goes to its own folder")
    try:
        state = torch.load(ckpt, map_location="cpu", weights_only=True)
        actor = state["actor_state_dict"]
    except Exception as e:  # not a torch pickle, a refused object, or not an rsl_rl checkpoint
        raise ValueError(f"{ckpt}: not a teacher checkpoint ({load_error_line(e)})") from None
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("model_*.pt"):
        old.unlink()
    dest = out / ckpt.name  # keeps the model_<iteration>.pt name, so latest_checkpoint finds it
    torch.save({"actor_state_dict": actor, "iter": state.get("iter"), "source": str(ckpt)}, dest)
    shutil.copy(run / "config.toml", out / "config.toml")
    return dest
