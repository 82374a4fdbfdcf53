"""Test helpers for the runtime: lockstep loops, stub policies and recorders."""

from __future__ import annotations

import numpy as np

from unilegs.contract import ObservationLayout, contract_metadata, parse_metadata
from unilegs.hal.sim import SimHal
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import FixedCommand


class HeightProbe:
    """A recorder stand-in that samples the simulated trunk height and the mode at every tick."""

    def __init__(self, hal: SimHal) -> None:
        self.hal, self.samples = hal, []
        self.events = []

    def tick(self, t: float, record: dict) -> None:
        self.samples.append((t, record["mode"], self.hal.robot.base_height))

    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append((t, kind, detail))


class StubPolicy:
    """A Python policy with a valid contract: returns ``fn(obs)``; lets tests make the policy misbehave."""

    def __init__(self, desc, fn) -> None:
        self.meta = parse_metadata(contract_metadata(desc))
        self.obs_size = ObservationLayout(desc.num_joints).size
        self.fn, self.calls, self.last_obs = fn, 0, None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        self.last_obs = obs.copy()
        return self.fn(obs, self.calls)


def lockstep_loop(desc, policy=None, duration=3.0, operator=None, model="builtin", **cfg):
    hal = SimHal(desc, model=model, realtime=False)
    hal.open()
    probe = HeightProbe(hal)
    config = LoopConfig(duration_s=duration, **cfg)
    loop = ControlLoop(
        hal, desc, policy, operator or FixedCommand(), hal.clock, config, recorder=probe, log=lambda *_: None
    )
    return hal, loop, probe
