"""Velocity commands (vx, vy, wz) per env, redrawn at random times within an episode.

Why resample inside an episode: a teacher must learn to change speed while walking, not only to start from rest.
Ranges come from the robot description's [commands] table; the training config can only narrow them (a policy is
never trained on commands the runtime would refuse).
"""

from __future__ import annotations

import numpy as np

from unilegs.robot import COMMAND_AXES as AXES
from unilegs.robot import RobotDescription


def command_ranges(desc: RobotDescription, cfg: dict) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) per axis: the description's range, intersected with the config's where it gives one."""
    lo, hi = desc.command_bounds
    for i, k in enumerate(AXES):
        if k in cfg:
            a, b = cfg[k]
            lo[i], hi[i] = max(lo[i], a), min(hi[i], b)
            if lo[i] > hi[i]:
                raise ValueError(
                    f"commands.{k} = {[a, b]} does not overlap the robot's range {list(desc.command_ranges[k])}"
                )
    return lo, hi


class CommandSampler:
    """Holds ``commands`` (N, 3) and redraws each env's command after a random interval (in policy steps)."""

    def __init__(
        self,
        desc: RobotDescription,
        cfg: dict,
        num_envs: int,
        dt: float,
        rng: np.random.Generator,
    ) -> None:
        self.lo, self.hi = command_ranges(desc, cfg)
        self.resample_s = (float(cfg["resample_s"][0]), float(cfg["resample_s"][1]))
        self.standing_prob = float(cfg["standing_prob"])
        self.min_speed = float(cfg["min_speed"])
        self.dt, self.rng = dt, rng
        self.commands = np.zeros((num_envs, 3))
        self.timer = np.zeros(num_envs, dtype=np.int64)
        self.resampling = True  # evaluation switches it off to hold a fixed command set

    def resample(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        n = len(ids)
        cmd = self.rng.uniform(self.lo, self.hi, size=(n, 3))
        slow = np.linalg.norm(cmd[:, :2], axis=1) < self.min_speed
        cmd[slow, :2] = 0.0
        cmd[self.rng.random(n) < self.standing_prob] = 0.0
        self.commands[ids] = cmd
        lo, hi = self.resample_s
        self.timer[ids] = np.round(self.rng.uniform(lo, hi, size=n) / self.dt).astype(np.int64)

    def tick(self) -> None:
        """One policy step: redraw the commands whose time is up."""
        if not self.resampling:
            return
        self.timer -= 1
        self.resample(np.flatnonzero(self.timer <= 0))

    def set(self, ids: np.ndarray, cmd: np.ndarray) -> None:
        """Force commands (tests, evaluation); they hold until the env's next scheduled redraw."""
        self.commands[ids] = cmd
