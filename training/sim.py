"""The training env's simulator: one small interface, two engines, chosen by ``[env] engine`` / ``--engine``.

* ``batch`` (the default): ``mujoco.batch.Batch``, MuJoCo C on CPU threads, float64. It satisfies ``Simulator`` as
  it is; nothing wraps it, so the default path is the code it always was.
* ``warp``: MuJoCo Warp (``unilegs.training.sim_warp.WarpSim``, float32) on Warp's ``cpu`` device or on a CUDA GPU.
  It needs the optional extra (``pip install -e '.[warp]'``); importing UniLegs never does.

Why a Protocol and not a base class: ``mujoco.batch.Batch`` is a foreign class that already has these calls; the env,
the randomiser and the benchmarks use only them, so a second engine only has to offer the same calls.
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any, Protocol

import mujoco
import mujoco.batch
import numpy as np

ENGINES = ("batch", "warp")
DEVICES = ("cpu", "cuda")
WARP_INSTALL = "pip install -e '.[warp]'"

# Both engines report diverged simulations with this exception (``.ids``: the simulations that kept their state).
SimulationError = mujoco.batch.SimulationError


class Simulator(Protocol):
    """N simulations of one model: what ``LocomotionEnv`` and ``DomainRandomizer`` call."""

    @property
    def model(self) -> mujoco.MjModel: ...

    @property
    def nsim(self) -> int: ...

    def bind(self, name: str) -> np.ndarray:
        """A live (nsim, ...) array over a data field: state fields writable, outputs read-only."""
        ...

    def step(self, ids: Any = None, nstep: int = 1, stage: int = 0) -> None: ...

    def reset(self, ids: Any = None, keyframe: Any = -1, stage: int = 3) -> None: ...

    def forward(self, ids: Any = None, stage: int = 3) -> None: ...

    def expand(self, name: str) -> np.ndarray:
        """Give a model field per-simulation values; returns the live (nsim, ...) array of them."""
        ...

    def set_const(self, ids: Any = None) -> None: ...


class EngineError(ValueError):
    """A bad ``--engine`` / ``--device`` choice, or one this installation cannot run: one line, for exit code 2."""


def resolve_device(device: str) -> str:
    """``cpu`` or ``cuda`` -> the device string of this process: under torchrun, ``cuda:<LOCAL_RANK>``."""
    if device == "cuda":
        return f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}"
    return device


def check_engine(engine: str, device: str) -> None:
    """Refuse, in one line, an engine/device pair this installation cannot run (before anything is built)."""
    if engine not in ENGINES:
        raise EngineError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if device not in DEVICES:
        raise EngineError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    if engine == "batch" and device != "cpu":
        raise EngineError("--engine batch runs MuJoCo on CPU threads: use --device cpu, or --engine warp for a GPU")
    if engine == "warp" and any(importlib.util.find_spec(m) is None for m in ("mujoco_warp", "warp")):
        raise EngineError(f"--engine warp needs MuJoCo Warp, which is not installed: {WARP_INSTALL}")
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise EngineError(f"--device cuda: this torch ({torch.__version__}) sees no CUDA device")
        from unilegs.training.sim_warp import cuda_device_count

        if cuda_device_count() == 0:
            raise EngineError("--device cuda: Warp sees no CUDA device (driver or toolkit missing)")


def make_simulator(model: mujoco.MjModel, nsim: int, env_cfg: dict) -> Simulator:
    """The engine ``env_cfg`` asks for (``engine``, ``device``, ``nthread``), with ``nsim`` simulations of ``model``.

    Configs written before the engine switch have neither key: they get ``batch`` on the CPU, as they always did."""
    engine, device = str(env_cfg.get("engine", "batch")), str(env_cfg.get("device", "cpu"))
    check_engine(engine, device)
    if engine == "batch":
        return mujoco.batch.Batch(model, nsim, nthread=int(env_cfg.get("nthread", 0)))
    from unilegs.training.sim_warp import WarpSim

    return WarpSim(model, nsim, device=resolve_device(device))
