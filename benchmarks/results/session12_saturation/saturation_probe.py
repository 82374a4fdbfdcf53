"""Session 12 probe: on damped joints, what stops a policy from turning (or stepping sideways) faster?

    python benchmarks/results/session12_saturation/saturation_probe.py ROBOT CHECKPOINT [--model menagerie]
    (teacher checkpoints; outputs in this folder: saturation_probe_*.txt)

One policy in the evaluation env (``unilegs.training.evaluate.eval_config``: no randomisation, flat), 8 envs per
command, 10 s, the first 2 s dropped, deterministic actions, at the nominal joint dynamics and at menagerie-like
(damping 2, armature 0.01, frictionloss 0.2). Per joint kind (hip / thigh / calf), the share of joint-ticks where
- the policy's action is at the low / high end of its range (a <= -0.98 / >= 0.98: q_center -+ q_range),
- a target limit acted (target_step, torque_estimate, joint_range; ``unilegs.contract.TargetLimits``),
- the PD torque of the last substep is saturated (|tau| >= 0.98 x the torque limit),
the mean |joint velocity| and each reward term per second (weight x term, the env's reward/<name>), beside the
achieved velocity (trunk frame). A limit that acts on many ticks at damping 2 and few at 0.1 is a candidate for what
holds the damped gait back. ``--range-scale`` (a diagnostic) widens the action mapping at evaluation.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from unilegs.contract import ActionMapping
from unilegs.training.evaluate import eval_config, fixed_command_env, load_teacher

COMMANDS = ((1.0, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.8))
ENVS, STEPS, WARMUP = 8, 500, 100


def kinds(names: list[str]) -> dict[str, np.ndarray]:
    out = {}
    for k in ("hip", "thigh", "calf"):
        out[k] = np.array([k in n for n in names])
    return out


def probe(desc, act, cfg_base, dynamics: str, cmd, model: str, range_scale: float = 1.0) -> str:
    cfg = eval_config("flat", cfg_base, dynamics=dynamics)
    env = fixed_command_env(desc, cfg, np.tile(np.asarray(cmd, float), (ENVS, 1)), seed=3, model=model)
    if range_scale != 1.0:  # a diagnostic only: the same actions mean larger targets (the limiter still applies)
        env.env_mapping = ActionMapping(env.env_mapping.q_center, env.env_mapping.q_range * range_scale)
    names = list(desc.joint_names)
    kind = kinds(names)
    keys = ("a_lo", "a_hi", "target_step", "torque_estimate", "joint_range", "tau_sat", "qd")
    acc = {k: np.zeros(len(names)) for k in keys}
    vel = []
    rew: dict[str, float] = {}
    n = 0
    obs = env.get_observations()["policy"].numpy()
    with torch.inference_mode():
        for t in range(STEPS):
            a = np.clip(np.asarray(act(obs), dtype=np.float64), -1.0, 1.0)
            r = env.randomizer
            q_meas = env.qpos[:, env._qidx] + r.joint_offset
            raw = env.env_mapping.to_targets(a)
            prev = env.prev_targets.copy()
            out, _, done, extras = env.step(torch.from_numpy(a.astype(np.float32)))
            if t < WARMUP:
                obs = out["policy"].numpy()
                continue
            x = raw
            for name, (lo, hi) in zip(env.limits.NAMES, env.limits.bounds(prev, q_meas, env.kp), strict=True):
                y = np.minimum(np.maximum(x, lo), hi)
                acc[name] += (np.abs(y - x) > 1e-9).sum(0)
                x = y
            acc["a_lo"] += (a <= -0.98).sum(0)
            acc["a_hi"] += (a >= 0.98).sum(0)
            lim = env.torque_limit * r.strength
            acc["tau_sat"] += (np.abs(env.tau) >= 0.98 * lim).sum(0)
            st = env.last_state
            for k, v in extras["log"].items():
                if k.startswith("reward/"):
                    rew[k[7:]] = rew.get(k[7:], 0.0) + float(v) / env.dt
            acc["qd"] += np.abs(st["dq"]).sum(0)
            vel.append(np.c_[st["lin_vel"][:, :2], st["ang_vel"][:, 2]])
            n += ENVS
            assert not done.numpy().any(), "a fall or time-out inside the probe window"
            obs = out["policy"].numpy()
    v = np.concatenate(vel).mean(0)
    parts = [f"{dynamics:14s} cmd {cmd}: vx {v[0]:+.3f} vy {v[1]:+.3f} wz {v[2]:+.3f} |"]
    for k, m in kind.items():
        share = {key: acc[key][m].sum() / (n * m.sum()) for key in acc}
        parts.append(
            f" {k}: a_lo/hi {share['a_lo']:.2f}/{share['a_hi']:.2f} step {share['target_step']:.2f}"
            f" torque {share['torque_estimate']:.2f}"
            f" range {share['joint_range']:.2f} tau_sat {share['tau_sat']:.2f} |qd| {share['qd']:.1f}"
        )
    steps = n / ENVS
    parts.append(" | reward per s: " + " ".join(f"{k} {v / steps:+.3f}" for k, v in rew.items()))
    return "".join(parts)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("robot")
    p.add_argument("checkpoint")
    p.add_argument("--model", default="builtin")
    p.add_argument("--range-scale", type=float, default=1.0, help="diagnostic: q_range x this at evaluation")
    p.add_argument("--dynamics", nargs="+", default=["nominal", "menagerie-like"])
    args = p.parse_args()
    desc, act, cfg = load_teacher(args.checkpoint, args.robot)
    seconds = (STEPS - WARMUP) / desc.control_hz
    print(
        f"{args.checkpoint} on {args.robot} ({args.model}), action range x {args.range_scale}, flat, "
        f"{ENVS} envs x {seconds:.0f} s"
    )
    for cmd in COMMANDS:
        for dyn in args.dynamics:
            print(probe(desc, act, cfg, dyn, cmd, args.model, args.range_scale), flush=True)


if __name__ == "__main__":
    main()
