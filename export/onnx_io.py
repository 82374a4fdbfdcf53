"""Write a policy as one self-describing ONNX file, and check it against torch.

Recipe (torch's ``torch.onnx.export(..., dynamo=True)`` documentation; rsl_rl and Isaac Lab export the same way): the
dynamo exporter, opset 18, an
example batch of 2 (a batch-1 example silently specialises attention to batch 1), a dynamic batch dimension, weights
inside the file (``external_data=False``: one file to deploy), input ``obs`` and output ``actions``. The contract
(``unilegs.contract.contract_metadata``) and provenance go into ``metadata_props`` as JSON strings. Parity is checked
with onnxruntime at batch 1 and batch 5 on random observations drawn at the contract's scale, and on recorded ones when
given.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch

from unilegs.contract import ContractError, ObservationLayout, contract_metadata
from unilegs.robot import RobotDescription

OPSET = 18
PARITY_ATOL = 1e-5


@dataclass
class ExportReport:
    path: str
    seconds: float
    max_abs_err_random: float
    max_abs_err_recorded: float | None
    size_bytes: int

    def __str__(self) -> str:
        rec = "n/a" if self.max_abs_err_recorded is None else f"{self.max_abs_err_recorded:.2e}"
        return (
            f"{self.path}: {self.size_bytes / 1e6:.2f} MB, exported in {self.seconds:.1f} s, parity max abs err "
            f"{self.max_abs_err_random:.2e} (random), {rec} (recorded)"
        )


def random_observations(desc: RobotDescription, count: int, seed: int = 0) -> np.ndarray:
    """Observations at a realistic scale (not zeros, which can hide a wrong graph)."""
    layout = ObservationLayout(desc.num_joints)
    rng = np.random.default_rng(seed)
    obs = rng.normal(0.0, 0.5, size=(count, layout.history, layout.frame_size))
    g = layout.slices()["projected_gravity"]
    obs[:, :, g] = np.array([0.0, 0.0, -1.0]) + rng.normal(0.0, 0.1, size=(count, layout.history, 3))
    return obs.reshape(count, -1).astype(np.float32)


@contextlib.contextmanager
def _quiet_logger(name: str):
    """Hide a logger's warnings for a while: torch's exporter logs one line per torchvision op it skips, which says
    nothing about a locomotion policy (torchvision is not a dependency)."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def export_policy(
    policy: torch.nn.Module,
    desc: RobotDescription,
    path: str | Path,
    extra_metadata: dict | None = None,
    recorded_obs: np.ndarray | None = None,
) -> ExportReport:
    """Export ``policy`` (obs (B, obs_size) -> actions (B, n)) for ``desc``; raises ContractError on parity failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    layout = ObservationLayout(desc.num_joints)
    policy = policy.eval()
    example = torch.from_numpy(random_observations(desc, 2, seed=1))
    with torch.no_grad():
        out = policy(example)
    if out.shape != (2, desc.num_joints):
        raise ContractError(
            f"policy maps obs {tuple(example.shape)} to {tuple(out.shape)}, "
            f"expected (2, {desc.num_joints}) for robot {desc.name}"
        )
    t0 = time.perf_counter()
    batch = torch.export.Dim("batch", min=1, max=65536)
    with warnings.catch_warnings(), _quiet_logger("torch.onnx._internal.exporter._registration"):
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            policy,
            (example,),
            dynamo=True,
            opset_version=OPSET,
            input_names=["obs"],
            output_names=["actions"],
            dynamic_shapes=({0: batch},),
            optimize=True,
            verbose=False,
        )
    # written beside the target and moved over it only once parity holds: a failed export leaves no file behind and
    # never replaces a good one
    tmp = path.with_name(path.name + ".partial")
    if program is None:  # torch returns None only for the TorchScript exporter, which this never asks for
        raise RuntimeError("torch.onnx.export returned no program")
    try:
        program.save(str(tmp), external_data=False)
        model = onnx.load(str(tmp))
        meta = contract_metadata(desc, layout)
        meta["unilegs.provenance"] = json.dumps(
            {"torch": torch.__version__, "exported_unix": time.time(), **(extra_metadata or {})}
        )
        onnx.helper.set_model_props(model, {**{p.key: p.value for p in model.metadata_props}, **meta})
        model.producer_name = "unilegs"
        onnx.checker.check_model(model)
        onnx.save(model, str(tmp))
        seconds = time.perf_counter() - t0
        err_random = parity(policy, tmp, random_observations(desc, 50, seed=2))
        err_recorded = None if recorded_obs is None else parity(policy, tmp, recorded_obs.astype(np.float32))
        worst = max(err_random, err_recorded or 0.0)
        if worst > PARITY_ATOL:
            raise ContractError(
                f"{path}: ONNX output differs from torch by {worst:.2e} (> {PARITY_ATOL:.0e}); nothing written"
            )
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return ExportReport(str(path), seconds, err_random, err_recorded, path.stat().st_size)


def parity(policy: torch.nn.Module, path: str | Path, obs: np.ndarray) -> float:
    """Max abs difference between torch and onnxruntime, at batch 1 and at batch 5 (dynamic batch works)."""
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    worst = 0.0
    with torch.inference_mode():
        for b in (1, 5):
            for i in range(0, len(obs) - b + 1, b):
                x = obs[i : i + b]
                ref = policy(torch.from_numpy(x)).numpy()
                got = sess.run(["actions"], {"obs": x})[0]
                diff = np.abs(ref - got)
                if not np.all(np.isfinite(diff)):  # NaN/Inf on either side is never parity
                    return float("inf")
                worst = max(worst, float(np.max(diff)))
    return worst
