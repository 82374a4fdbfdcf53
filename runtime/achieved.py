"""Achieved versus commanded velocity over WALK, for a backend that knows the truth (the sim HAL).

``AchievedVelocity`` sits where the loop's recorder goes and passes everything on to the real recorder (if any); on
each WALK tick it also samples the commanded velocity and the backend's ``heading_velocity()`` (trunk velocity
rotated by the yaw only, and the yaw rate). A robot does not measure its own velocity, so only simulation prints it.
"""

from __future__ import annotations

import numpy as np


class AchievedVelocity:
    """A recorder tee: per WALK tick, (commanded vx, vy, wz) and (achieved vx, vy, wz) in the heading frame."""

    def __init__(self, hal, inner=None) -> None:
        self.hal, self.inner = hal, inner
        self.cmd: list[tuple[float, ...]] = []
        self.got: list[tuple[float, ...]] = []

    def tick(self, t: float, record: dict) -> None:
        if self.inner is not None:
            self.inner.tick(t, record)
        if record.get("mode") == "WALK":
            self.cmd.append(tuple(float(v) for v in record["cmd_vel"]))
            self.got.append(self.hal.heading_velocity())

    def __getattr__(self, name):  # event, hal_counters, close: the real recorder's, or nothing without one
        if self.inner is not None:
            return getattr(self.inner, name)
        return lambda *args, **kw: None

    def means(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Mean commanded and mean achieved (vx, vy, wz) over the WALK ticks; None if the robot never walked."""
        if not self.got:
            return None
        return np.mean(self.cmd, axis=0), np.mean(self.got, axis=0)

    def summary(self) -> str:
        m = self.means()
        if m is None:
            return "  velocity        no WALK ticks"
        cmd, got = m
        return (
            f"  velocity        over {len(self.got)} WALK ticks (heading frame, simulator truth): "
            f"commanded vx {cmd[0]:+.2f} vy {cmd[1]:+.2f} m/s wz {cmd[2]:+.2f} rad/s, "
            f"achieved vx {got[0]:+.2f} vy {got[1]:+.2f} m/s wz {got[2]:+.2f} rad/s"
        )
