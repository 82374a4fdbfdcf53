"""Evaluation of any policy (teacher or student) on fixed seeds and a fixed command set.

``evaluate_policy(desc, act_fn)`` takes any callable ``obs (N, H*F) float32 -> actions (N, n)``: the contract's actor
observation in, actions in [-1, 1] out, so teachers and (later) distilled students are scored by the same code. The
env runs with every randomisation, noise and push off, commands held fixed, one 20 s episode per env (envs =
commands x episodes), and the metrics are means over envs of per-episode values:

* ``return``: the reward summed over the episode (until a fall or the 20 s): the training reward (``reward``
  "training", the cpu preset's [rewards.scales]) or the paper's Table II terms alone ("paper": the CPU-scale shaping
  extras feet_air_time, swing_height and stand_still weigh 0);
* ``lin_vel_error`` |v_xy^cmd - v_xy| (m/s) and ``yaw_rate_error`` |w_z^cmd - w_z| (rad/s), per step;
* ``tracking``: the lin-vel tracking reward exp(-4 err^2) as a fraction of its maximum (1 = perfect);
* ``fall_rate``: the fraction of episodes that ended by a fall before 20 s.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from unilegs.robot import RobotDescription, load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import deep_merge, load_config, read_config
from unilegs.training.rewards import PAPER_TERMS
from unilegs.training.terrain import fixed_difficulty

ActFn = Callable[[np.ndarray], np.ndarray]

# vx, vy, wz; clipped to each robot's command ranges
DEFAULT_COMMANDS: tuple[tuple[float, float, float], ...] = (
    (0.5, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (-0.5, 0.0, 0.0),
    (0.0, 0.3, 0.0),
    (0.0, 0.0, 0.8),
    (0.0, 0.0, -0.8),
    (0.5, 0.0, 0.5),
    (0.0, 0.0, 0.0),
)


# ``--dynamics``: joint dynamics to score a policy outside its nominal model (absolute values on every leg joint)
DYNAMICS = {
    "nominal": {},
    "menagerie-like": {"joint_damping": 2.0, "armature": 0.01, "joint_friction": 0.2},  # Menagerie's Go2 / A1
}
REWARDS = ("training", "paper")  # ``--reward``: the return scored (module docstring)


def eval_config(
    terrain: str = "flat",
    base: dict | None = None,
    level: int = 4,
    difficulty: str = "medium",
    latency_ms: float = 0.0,
    dynamics: str = "nominal",
    leg_length: float = 0.4,
    reward: str = "training",
) -> dict:
    """A reproducible evaluation config: no physics randomisation, noise or pushes; fixed commands; every terrain
    tile at one fixed ``difficulty`` (``unilegs.training.terrain.DIFFICULTY``). Episodes differ only in their initial
    state (joints +-0.05 rad, trunk velocity +-0.1, any heading), drawn from the env's seed, so two policies evaluated
    with the same seed start from the same states. (With no spread at all, the repeats of a command were identical
    copies and ``episodes`` added nothing.)

    ``latency_ms``: every env's action latency (whole physics steps); ``dynamics``: a ``DYNAMICS`` entry;
    ``reward``: a ``REWARDS`` entry."""
    if dynamics not in DYNAMICS:
        raise ValueError(f"unknown dynamics {dynamics!r}; choose one of {', '.join(DYNAMICS)}")
    if reward not in REWARDS:
        raise ValueError(f"unknown reward {reward!r}; choose one of {', '.join(REWARDS)}")
    if not (math.isfinite(latency_ms) and 0.0 <= latency_ms <= 100.0):
        raise ValueError(f"latency_ms must be in [0, 100], got {latency_ms}")
    cfg = deep_merge(base or load_config("cpu"), {})
    rnd = cfg["randomization"]
    for value in rnd.values():
        if isinstance(value, dict) and "enabled" in value:
            value["enabled"] = False
    rnd["init"] = {"joint_pos": 0.05, "base_vel": 0.1, "yaw": math.pi}
    rnd["resample_on_reset"] = False
    cfg["family"] = {**cfg.get("family", {}), "enabled": False}  # the robot it is given (a variant: pass its desc)
    for item, value in DYNAMICS[dynamics].items():
        rnd[item] = {"enabled": True, "range": [value, value]}
    if latency_ms > 0:
        rnd["action_latency"] = {"enabled": True, "range_ms": [latency_ms, latency_ms]}
    t = cfg["terrain"]
    if terrain != "flat":
        t = cfg["terrain"] = fixed_difficulty(t, difficulty, leg_length)
    t["kind"], t["curriculum"], t["spawn_jitter"] = terrain, False, 0.0
    t["max_init_level"] = level
    cfg["env"]["episode_length_s"] = 20.0
    if reward == "paper":
        scales = cfg["rewards"]["scales"]
        cfg["rewards"]["scales"] = {k: (v if k in PAPER_TERMS else 0.0) for k, v in scales.items()}
    return cfg


def fixed_command_env(
    desc: RobotDescription,
    cfg: dict,
    cmds: np.ndarray,
    seed: int = 0,
    model: str = "builtin",
    level: int | None = None,
) -> LocomotionEnv:
    """One env per row of ``cmds`` (N, 3), each holding its command for the whole episode (``cfg["commands"]`` is
    overwritten: no resampling, no standing draws). ``level``: every env on that terrain level (re-spawned there),
    before the commands are set, since a reset draws new ones."""
    n = len(cmds)
    cfg["commands"] = {"resample_s": [1e9, 1e9], "standing_prob": 0.0, "min_speed": 0.0}
    env = LocomotionEnv(desc, cfg, num_envs=n, seed=seed, model=model)
    env.commands.resampling = False
    if level is not None and env.curriculum.grid.field is not None:  # one difficulty for every env
        env.curriculum.levels[:] = min(level, env.curriculum.grid.num_levels - 1)
        env._reset_envs(np.arange(n), initial=True)
        env._observe(np.arange(n), refresh_only=True)
    env.set_commands(np.arange(n), cmds)
    return env


def evaluate_policy(
    desc: RobotDescription,
    act_fn: ActFn,
    terrain: str = "flat",
    episodes: int = 2,
    commands: tuple[tuple[float, float, float], ...] | None = None,
    seed: int = 0,
    cfg: dict | None = None,
    level: int = 4,
    difficulty: str = "medium",
    latency_ms: float = 0.0,
    dynamics: str = "nominal",
    model: str = "builtin",
    reward: str = "training",
) -> dict:
    """Score ``act_fn`` on ``desc``; returns the metric means and a per-command breakdown.

    ``commands`` defaults to ``DEFAULT_COMMANDS``; each is run ``episodes`` times (one env each, seeds fixed by
    ``seed``).
    ``terrain`` / ``difficulty`` / ``latency_ms`` / ``dynamics``: see ``eval_config``. ``model``: ``"builtin"``,
    ``"menagerie"`` or an MJCF path (``unilegs.mjcf.load_model``: its own floor, or ``terrain`` in its place; its
    own joint dynamics unless ``dynamics`` sets them). ``reward``: which return (module docstring).
    """
    commands = DEFAULT_COMMANDS if commands is None else commands
    cfg = eval_config(terrain, cfg, level, difficulty, latency_ms, dynamics, desc.leg_length, reward)
    cmds = np.repeat(np.asarray(commands, dtype=np.float64), episodes, axis=0)
    cmds = np.clip(cmds, *desc.command_bounds)
    n = len(cmds)
    env = fixed_command_env(desc, cfg, cmds, seed=seed, model=model, level=level)
    active = np.ones(n, dtype=bool)
    fell = np.zeros(n, dtype=bool)
    fell_on = np.full(n, "", dtype=object)
    ret, steps = np.zeros(n), np.zeros(n)
    lin_err, yaw_err, track = np.zeros(n), np.zeros(n), np.zeros(n)
    obs = env.get_observations()["policy"].numpy()
    with torch.inference_mode():
        for _ in tqdm(
            range(env.max_episode_length), desc=f"eval {desc.name} {terrain}", unit="step", leave=False, disable=None
        ):  # None: a bar on a terminal only
            a = np.asarray(act_fn(obs), dtype=np.float32)
            out, r, done, extras = env.step(torch.from_numpy(a))
            st = env.last_state
            e = np.linalg.norm(cmds[:, :2] - st["lin_vel"][:, :2], axis=1)
            w = active.astype(np.float64)
            ret += r.numpy() * w
            lin_err += e * w
            yaw_err += np.abs(cmds[:, 2] - st["ang_vel"][:, 2]) * w
            track += np.exp(-4.0 * e**2) * w
            steps += w
            d = done.numpy() > 0
            now = d & active & ~(extras["time_outs"].numpy() > 0)
            if now.any():  # where it fell (the tile under the trunk), not where it started
                fell_on[now] = env.terrain.type_at(st["base_pos"][now, 0], st["base_pos"][now, 1])
            fell |= now
            active &= ~d
            obs = out["policy"].numpy()
            if not active.any():
                break
    steps = np.maximum(steps, 1)
    per_env = {
        "return": ret,
        "lin_vel_error": lin_err / steps,
        "yaw_rate_error": yaw_err / steps,
        "tracking": track / steps,
        "fall": fell.astype(np.float64),
        "seconds": steps * env.dt,
    }
    result: dict[str, Any] = {k: float(v.mean()) for k, v in per_env.items() if k != "fall"}
    result["fall_rate"] = float(fell.mean())
    result["episodes"] = n
    result["episode_returns"] = ret.tolist()  # in command order, ``episodes`` a command (Table III's errors)
    result["falls_by_terrain"] = {t: int(np.sum(fell_on == t)) for t in sorted(set(fell_on[fell]))}
    result["per_command"] = [
        {
            "command": list(map(float, c)),
            **{k: float(per_env[k][i * episodes : (i + 1) * episodes].mean()) for k in per_env},
        }
        for i, c in enumerate(np.clip(np.asarray(commands, dtype=np.float64), *desc.command_bounds))
    ]
    return result


def load_teacher_actor(
    checkpoint: str | Path, robot: str | None = None
) -> tuple[RobotDescription, torch.nn.Module, dict]:
    """(description, rsl_rl actor in eval mode, run config) of a teacher checkpoint."""
    from rsl_rl.utils import resolve_class

    from unilegs.contract import ObservationLayout

    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise FileNotFoundError(f"teacher checkpoint not found: {checkpoint}")
    cfg_path = checkpoint.parent / "config.toml"
    cfg = read_config(cfg_path) if cfg_path.is_file() else load_config("cpu")
    if (robot or cfg.get("robot")) is None:  # the preset names no robot: only the run's own config.toml does
        raise ValueError(
            f"{checkpoint}: no config.toml beside it naming its robot (a teacher folder from unilegs-train)"
        )
    desc = load_robot(robot or cfg.get("robot"))
    obs_dim = ObservationLayout(desc.num_joints).size
    dummy = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    cls, kw = resolve_class(cfg["actor"])
    actor = cls(dummy, {"actor": ["policy"]}, "actor", desc.num_joints, **kw)
    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:  # weights_only refused an object: callers say why (export names the global)
        raise
    except Exception as e:  # torch raises struct.error, KeyError, RuntimeError, ... for truncated or foreign files
        from unilegs.training.students import load_error_line

        raise ValueError(f"{checkpoint}: not a readable teacher checkpoint ({load_error_line(e)})") from e
    if not isinstance(state, dict) or "actor_state_dict" not in state:
        raise KeyError(
            f"{checkpoint} is not a teacher checkpoint (no actor_state_dict; a student? use unilegs-eval student)"
        )
    actor.load_state_dict(state["actor_state_dict"])
    return desc, actor.eval(), cfg


def load_teacher(checkpoint: str | Path, robot: str | None = None) -> tuple[RobotDescription, ActFn, dict]:
    """(description, deterministic act_fn, run config) of a teacher checkpoint written by ``unilegs-train``.

    The actor is rebuilt from the ``config.toml`` saved beside the checkpoint; the act_fn returns the action mean.
    """
    desc, actor, cfg = load_teacher_actor(checkpoint, robot)

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            td = TensorDict({"policy": torch.as_tensor(obs, dtype=torch.float32)}, batch_size=[len(obs)])
            return actor(td).numpy()

    return desc, act, cfg


def load_robot_teacher(robot: str, path: str | Path) -> tuple[RobotDescription, ActFn, dict]:
    """``load_teacher`` for a command line: one-line ``ValueError`` for a checkpoint that is missing, unreadable, not
    a teacher's, another robot's (checked before an actor is built for its weights) or of another actor shape."""
    from unilegs.training.students import load_error_line

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"teacher of {robot}: teacher checkpoint not found: {path}")
    cfg_path = path.parent / "config.toml"
    try:
        trained_for = read_config(cfg_path).get("robot") if cfg_path.is_file() else None
    except ValueError as e:  # TOMLDecodeError is one
        raise ValueError(f"teacher of {robot}: {cfg_path}: {e}") from None
    if trained_for not in (None, robot):
        raise ValueError(f"teacher of {robot}: {path} was trained for {trained_for!r}, not {robot!r}")
    try:
        return load_teacher(path, robot)
    except (KeyError, ValueError) as e:  # not a teacher's, or not readable: its text says which
        raise ValueError(f"teacher of {robot}: {e.args[0]}") from None
    except pickle.UnpicklingError as e:  # weights_only refused an object
        raise ValueError(f"teacher of {robot}: {path}: not a readable teacher checkpoint ({load_error_line(e)})") from e
    except RuntimeError as e:  # load_state_dict: another actor's shapes
        raise ValueError(f"teacher of {robot}: {path}: does not fit {robot}'s actor ({load_error_line(e)})") from e


def format_result(name: str, res: dict) -> str:
    lines = [
        f"{name}: {res['episodes']} episodes of up to 20 s",
        f"  mean episode return   {res['return']:.3f}",
        f"  lin-vel error         {res['lin_vel_error']:.3f} m/s",
        f"  yaw-rate error        {res['yaw_rate_error']:.3f} rad/s",
        f"  lin-vel tracking      {res['tracking']:.3f} of its maximum",
        f"  fall rate             {res['fall_rate']:.3f}",
    ]
    if res.get("falls_by_terrain"):
        where = ", ".join(f"{t} {k}" for t, k in res["falls_by_terrain"].items())
        lines.append(f"  falls, by the tile under the trunk: {where}")
    lines.append("  per command (vx, vy, wz): return / lin err / yaw err / tracking / falls")
    for c in res["per_command"]:
        v = ", ".join(f"{x:+.2f}" for x in c["command"])
        lines.append(
            f"    ({v}): {c['return']:7.3f} / {c['lin_vel_error']:.3f} / {c['yaw_rate_error']:.3f} / "
            f"{c['tracking']:.3f} / {c['fall']:.2f}"
        )
    return "\n".join(lines)
