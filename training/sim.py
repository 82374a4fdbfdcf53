"""The training env's simulator: one small interface, two engines, chosen by ``[env] engine`` / ``--engine``.

* ``batch`` (the default): ``mujoco.batch.Batch``, MuJoCo C on CPU threads, float64. It satisfies ``Simulator`` as
  it is; nothing wraps it, so the default path is the code it always was.
* ``warp``: MuJoCo Warp (``unilegs.training.sim_warp.WarpSim``, float32) on Warp's ``cpu`` device or on a CUDA GPU.
  It needs the optional extra (``pip install -e '.[warp]'``); importing UniLegs never does.

Why a Protocol and not a base class: ``mujoco.batch.Batch`` is a foreign class that already has these calls; the env,
the randomiser and the benchmarks use only them, so a second engine only has to offer the same calls.
"""

from __future__ import annotations

import copy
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


class RolloutSimulator(Simulator, Protocol):
    """A simulator that also runs several physics steps with a control schedule in one call (``mujoco.batch``'s)."""

    def rollout(
        self,
        nstep: int,
        control: Any = None,
        control_spec: int = ...,
        record: Any = ...,
        ids: Any = None,
        out: dict | None = None,
    ) -> dict[str, np.ndarray]: ...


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


PD_MODES = ("auto", "mujoco", "python")


def pd_mode(env_cfg: dict, model: mujoco.MjModel, actuators: np.ndarray) -> str:
    """Where the env's PD law runs, from ``[env] pd``: ``mujoco`` (servo actuators, the batch engine) or ``python``.

    ``auto`` (and a config written before the key) picks ``mujoco`` where it simulates exactly what the Python PD
    does (``servo_mismatch``) on the batch engine, else ``python``."""
    pd, engine = str(env_cfg.get("pd", "auto")), str(env_cfg.get("engine", "batch"))
    if pd not in PD_MODES:
        raise EngineError(f"[env] pd must be one of {', '.join(PD_MODES)}, got {pd!r}")
    mismatch = "the warp engine has no rollout call" if engine != "batch" else servo_mismatch(model, actuators)
    if pd == "mujoco" and mismatch:
        raise EngineError(f"[env] pd = 'mujoco' cannot run this model: {mismatch}; use pd = 'python'")
    if pd == "auto":
        return "python" if mismatch else "mujoco"
    return pd


def servo_mismatch(model: mujoco.MjModel, actuators: np.ndarray) -> str | None:
    """Why servos would not simulate what our Python PD on torque motors does, or None.

    The servos' -kd qd term is velocity-dependent, so ``implicitfast`` would integrate it implicitly where the Python
    PD's torque is explicit; ``pd_servo_model`` therefore runs Euler, whose implicit damping covers joint damping
    only, and which equals ``implicitfast`` on a model whose other velocity derivatives are all zero (checked here)."""
    a = np.asarray(actuators)
    m = model
    gain, bias = m.actuator_gaintype[a], m.actuator_biastype[a]
    motors = (gain == mujoco.mjtGain.mjGAIN_FIXED) & (bias == mujoco.mjtBias.mjBIAS_NONE)
    motors &= (m.actuator_gainprm[a, 0] == 1.0) & (m.actuator_gear[a, 0] == 1.0)
    integrators = (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    free = np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    childless = [j for j in free if not np.any(m.body_parentid[1:] == m.jnt_bodyid[j])]
    checks = (
        (m.nu == len(a), "it has actuators besides the joint motors"),
        (bool(np.all(motors)), "not torque motors"),
        (m.opt.integrator in integrators, f"integrator {mujoco.mjtIntegrator(m.opt.integrator).name}"),
        (m.opt.density == 0.0 and m.opt.viscosity == 0.0, "fluid forces"),
        (m.ntendon == 0 or not np.any(m.tendon_damping), "tendon damping"),
        (m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER or not childless, "a free body without children"),
    )
    return next((why for ok, why in checks if not ok), None)


def pd_servo_model(model: mujoco.MjModel, actuators: np.ndarray) -> mujoco.MjModel:
    """A copy of ``model`` whose torque motors ``actuators`` are PD servos: force = kp ctrl - kp q - kd qd.

    The gains (``actuator_gainprm[:, 0]``, ``actuator_biasprm[:, 1:3]``) and the force cap (``actuator_forcerange``) are
    the caller's to write per simulation; the control range is lifted (ctrl is now a position) but kept in the model,
    since it is the motor's torque limit; the integrator is Euler (``servo_mismatch`` says why). Why servos: with the
    PD in MuJoCo one ``Batch.rollout`` call runs a policy step's physics steps, where a PD in Python needs one call
    per physics step."""
    why = servo_mismatch(model, actuators)
    if why:
        raise ValueError(f"pd_servo_model: {why}")
    m = copy.copy(model)
    a = np.asarray(actuators)
    m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
    m.actuator_gainprm[a] = 0.0
    m.actuator_forcelimited[a] = 1
    m.actuator_forcerange[a] = m.actuator_ctrlrange[a]
    m.actuator_ctrllimited[a] = 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    return m


def make_simulator(model: mujoco.MjModel, nsim: int, env_cfg: dict) -> Simulator:
    """The engine ``env_cfg`` asks for (``engine``, ``device``, ``nthread``), with ``nsim`` simulations of ``model``.

    Configs written before the engine switch have neither key: they get ``batch`` on the CPU, as they always did."""
    engine, device = str(env_cfg.get("engine", "batch")), str(env_cfg.get("device", "cpu"))
    check_engine(engine, device)
    if engine == "batch":
        return mujoco.batch.Batch(model, nsim, nthread=int(env_cfg.get("nthread", 0)))
    from unilegs.training.sim_warp import WarpSim

    return WarpSim(model, nsim, device=resolve_device(device))
