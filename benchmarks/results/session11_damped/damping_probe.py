"""Session 11 probe: can a student keep A1's two damping bands apart, and is the damping in what it observes?

    python benchmarks/results/session11_damped/damping_probe.py STUDENT.pt [STUDENT.pt ...]
    (output: damping_probe.txt)

A student drives A1 in a1-agile's training env (joint damping uniform over 0.1-2.5 N m s/rad, A1's family, mixed
terrain, the DAgger rollouts' env), deterministic actions, 256 envs x 200 steps (the first 25 dropped). At every step:
the observation, each env's mean leg-joint damping, a1-agile's and a1-family's actions, and each student's.

1. Blend: the mean squared difference of each student's actions to each teacher's, per band (damping < 1.0 /
   >= 1.0), and the lambda minimising |a_student - (lambda a_agile + (1 - lambda) a_family)|^2; a student that
   keeps the bands apart has lambda ~0 below and ~1 above (candidate 4's labels).
2. Identifiability: a small MLP classifier (heavy band or not) and regressor (damping) from the observation, trained
   on 80 % of the envs and scored on the other 20 %: with the contract's 5 frames (0.1 s) and with 25 frames (0.5 s,
   the newest frames of consecutive steps of the same episode).
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from torch import nn

from unilegs.training.distill import VariantStudent, env_config_of, load_labeller
from unilegs.training.env import LocomotionEnv
from unilegs.training.students import load_student

ENVS, STEPS, WARMUP, ABOVE, SEED = 256, 200, 25, 1.0, 7


def rollout(students):
    desc, agile, cfg = load_labeller("models/teachers/a1-agile/model_1216.pt")
    _, family, _ = load_labeller("models/teachers/a1-family/model_3108.pt")
    env = LocomotionEnv(desc, env_config_of(cfg), num_envs=ENVS, seed=SEED)
    drivers = [VariantStudent(load_student(s)[0], desc.num_joints) for s in students]
    rec: dict[str, list] = {"obs": [], "damping": [], "agile": [], "family": [], "done": []}
    for i in range(len(drivers)):
        rec[f"s{i}"] = []
    obs = env.get_observations()["policy"].numpy()
    with torch.inference_mode():
        for _ in range(STEPS):
            acts = [d(obs, *env.variant_descriptors()) for d in drivers]
            rec["obs"].append(obs.copy())
            rec["damping"].append(env.randomizer.damping.mean(axis=1).copy())
            # clipped as the env applies them and as the pairs store the labels
            rec["agile"].append(np.clip(agile(obs), -1.0, 1.0))
            rec["family"].append(np.clip(family(obs), -1.0, 1.0))
            for i, a in enumerate(acts):
                rec[f"s{i}"].append(np.clip(a, -1.0, 1.0))
            out, _, dones, _ = env.step(torch.from_numpy(np.clip(acts[0], -1.0, 1.0)))  # the first student drives
            rec["done"].append(dones.numpy().astype(bool))
            obs = out["policy"].numpy()
    return {k: np.stack(v) for k, v in rec.items()}, desc  # (T, N, ...)


def blend(a_s, a_agile, a_family) -> float:
    d = (a_agile - a_family).reshape(-1)
    return float(np.dot((a_s - a_family).reshape(-1), d) / np.dot(d, d))


def windows(rec, frames: int, frame_size: int):
    """(X, damping, env) for every (t, env) whose last `frames` steps are one episode."""
    newest = rec["obs"][:, :, -frame_size:]  # (T, N, F): the newest frame of each step
    done = rec["done"]
    xs, ys, envs = [], [], []
    for t in range(max(WARMUP, frames - 1), len(newest)):
        lo = t - frames + 1
        ok = ~done[lo:t].any(axis=0) if frames > 1 else np.ones(done.shape[1], bool)
        if frames <= 5:
            x = rec["obs"][t][:, -frames * frame_size :]
        else:
            x = newest[lo : t + 1].transpose(1, 0, 2).reshape(done.shape[1], -1)
        xs.append(x[ok])
        ys.append(rec["damping"][t][ok])
        envs.append(np.nonzero(ok)[0])
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(envs)


def probe(x, y, env_ids) -> tuple[float, float, float]:
    """Held-out (by env) accuracy of heavy-vs-light, chance level, and R^2 of the damping regression."""
    torch.manual_seed(0)
    test = env_ids % 5 == 0
    xm, xs = x[~test].mean(0), x[~test].std(0) + 1e-6
    xt = torch.tensor((x - xm) / xs, dtype=torch.float32)
    heavy = torch.tensor(y >= ABOVE, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.float32)
    net = nn.Sequential(nn.Linear(x.shape[1], 256), nn.ELU(), nn.Linear(256, 256), nn.ELU(), nn.Linear(256, 2))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    tr = torch.nonzero(torch.tensor(~test)).squeeze(1)
    for _ in range(15):
        for idx in tr[torch.randperm(len(tr))].split(512):
            out = net(xt[idx])
            loss = nn.functional.binary_cross_entropy_with_logits(out[:, 0], heavy[idx]) + nn.functional.mse_loss(
                out[:, 1], yt[idx]
            )
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        out = net(xt[torch.tensor(test)])
    acc = float(((out[:, 0] > 0).float() == heavy[torch.tensor(test)]).float().mean())
    chance = float(max(heavy[torch.tensor(test)].mean(), 1 - heavy[torch.tensor(test)].mean()))
    yte = yt[torch.tensor(test)]
    r2 = float(1 - ((out[:, 1] - yte) ** 2).mean() / yte.var())
    return acc, chance, r2


def main() -> None:
    students = sys.argv[1:]
    rec, desc = rollout(students)
    keep = slice(WARMUP, None)
    damping = rec["damping"][keep]
    print(f"A1 in a1-agile's env, {ENVS} envs x {STEPS - WARMUP} steps, driven by {students[0]}")
    heavy = damping >= ABOVE
    bands = (("light", ~heavy), ("heavy", heavy))
    agile, family = rec["agile"][keep], rec["family"][keep]
    gap = {b: float(np.mean((agile[m] - family[m]) ** 2)) for b, m in bands}
    print(f"teachers' disagreement, mean squared action difference: light {gap['light']:.4f}, heavy {gap['heavy']:.4f}")
    for i, s in enumerate(students):
        a = rec[f"s{i}"][keep]
        lam = {b: blend(a[m], agile[m], family[m]) for b, m in bands}
        err = {b: (float(np.mean((a[m] - agile[m]) ** 2)), float(np.mean((a[m] - family[m]) ** 2))) for b, m in bands}
        print(
            f"{s}: mean squared difference to a1-agile / a1-family: light {err['light'][0]:.4f} / "
            f"{err['light'][1]:.4f}, heavy {err['heavy'][0]:.4f} / {err['heavy'][1]:.4f}"
        )
        print(f"{s}: lambda (0 a1-family, 1 a1-agile) light {lam['light']:.2f}, heavy {lam['heavy']:.2f}")
    frame = rec["obs"].shape[-1] // 5
    for frames in (5, 25):
        x, y, envs = windows(rec, frames, frame)
        acc, chance, r2 = probe(x, y, envs)
        print(
            f"damping from {frames} frames ({frames / desc.control_hz:.2f} s), held-out envs: heavy-band accuracy "
            f"{acc:.3f} (chance {chance:.3f}), damping R^2 {r2:.3f} ({len(y)} samples)"
        )


if __name__ == "__main__":
    main()
