"""Writes rollout.npz: a short training-env rollout recorded before morphology families existed.

``tests/training/test_families.py::test_family_off_rollout_is_unchanged`` replays it with ``[family] enabled = false``
and requires every observation, reward and done to be bit-for-bit the same. Run it again only on purpose (it
redefines "before"): ``python tests/data/family_off/make_reference.py``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch

from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config

HERE = Path(__file__).resolve().parent


def rollout(robot: str = "a1", steps: int = 40, seed: int = 3) -> dict[str, np.ndarray]:
    """cpu preset (every randomisation item on), flat, 8 envs, 0.3 s episodes (time-outs reset every env twice)."""
    # critic_frames 0: the critic saw the whole actor history when this was recorded (the preset's default since is 1)
    env_cfg = {"num_envs": 8, "nthread": 1, "critic_frames": 0}
    cfg = load_config("cpu", {"env": env_cfg, "terrain": {"kind": "flat"}})
    cfg["env"]["episode_length_s"] = 0.3
    env = LocomotionEnv(load_robot(robot), cfg, seed=seed)
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    rewards, dones = [], []
    for _ in range(steps):
        a = torch.from_numpy(rng.normal(0, 0.5, (env.num_envs, env.num_actions)).astype(np.float32))
        obs, r, d, _ = env.step(a)
        h.update(obs["policy"].numpy().tobytes())
        h.update(obs["critic"].numpy().tobytes())
        rewards.append(r.numpy().copy())
        dones.append(d.numpy().copy())
    return {
        "rewards": np.stack(rewards),
        "dones": np.stack(dones),
        "policy": obs["policy"].numpy().copy(),
        "critic": obs["critic"].numpy().copy(),
        "obs_sha256": np.array(h.hexdigest()),
    }


if __name__ == "__main__":
    np.savez_compressed(HERE / "rollout.npz", **rollout())
    print(f"wrote {HERE / 'rollout.npz'}")
