"""The loop's collaborators as typed interfaces (``typing.Protocol``): what a policy, an operator input and a clock
must offer. Any object with these methods fits; nothing needs to inherit from them."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from unilegs.layout import PolicyLayout
from unilegs.runtime.operator import OperatorInput


class Policy(Protocol):
    """Runs in WALK: the assembled observation (size,) float32 -> one action per policy joint."""

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Rehearsable(Protocol):
    """A policy that promises to hold no state between calls, so the loop may rehearse a tick
    (``LoopConfig.warm_s``)."""

    def warm(self, obs: np.ndarray) -> None: ...


@runtime_checkable
class SelfDescribing(Protocol):
    """A policy that carries its own observation / action layout (every ``OnnxPolicy``)."""

    layout: PolicyLayout


class Operator(Protocol):
    """Velocity commands and mode events (keyboard, zenoh, the Go2 remote, a fixed command)."""

    def poll(self, now: float) -> OperatorInput: ...

    def close(self) -> None: ...


class Clock(Protocol):
    """Real time, or a simulator's lockstep time (``simulated``: time moves only when the loop sleeps)."""

    simulated: bool

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class LinVelSource(Protocol):
    """Base linear velocity (body frame) from an estimator, where the HAL measures none (``runtime/estimate.py``)."""

    def latest(self, now: float) -> np.ndarray | None: ...

    def close(self) -> None: ...
