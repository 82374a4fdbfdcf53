"""Student benchmark: distillation training throughput per student size, and ONNX inference latency.

    python benchmarks/bench_students.py                                # both presets' students, random weights
    python benchmarks/bench_students.py --onnx models/students/*.onnx  # + latency of exported files

1. Training: samples/s of one distillation step (forward, MSE, backward, AdamW) at batch 1024 on an 18-joint robot
   (the hexapod: between the quadrupeds' 12 and the octopod's 24 joints), for the ``paper`` and ``cpu`` presets'
   Transformer and MLP, with 1 and with all torch threads. This is what sizes the ``cpu`` preset.
2. Inference: single-thread onnxruntime latency p50 / p99 (batch 1, 2,000 runs after 50 warm-ups) of each student
   exported for Go2 exactly as ``unilegs-export`` does, and of any ``--onnx`` files given.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import machine  # benchmarks/machine.py, beside this script
import numpy as np
import onnxruntime as ort
import torch

from unilegs.export.onnx_io import export_policy
from unilegs.robot import load_robot
from unilegs.training.distill import DISTILL_PRESETS
from unilegs.training.students import (
    BASE_DESC_SIZE,
    BASE_OBS_SIZE,
    JOINT_DESC_SIZE,
    JOINT_OBS_SIZE,
    RobotPolicy,
    make_student,
    parameter_count,
)


def train_rate(model: torch.nn.Module, joints: int = 18, batch: int = 1024, steps: int = 4) -> float:
    opt = torch.optim.AdamW(model.parameters(), 1e-3)
    x = (
        torch.randn(batch, BASE_OBS_SIZE),
        torch.randn(batch, joints, JOINT_OBS_SIZE),
        torch.randn(batch, BASE_DESC_SIZE),
        torch.randn(batch, joints, JOINT_DESC_SIZE),
    )
    y = torch.randn(batch, joints)
    for i in range(steps + 1):
        if i == 1:  # the first step allocates
            t0 = time.perf_counter()
        loss = torch.mean((model(*x) - y) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return batch * steps / (time.perf_counter() - t0)


def onnx_latency(path: str, runs: int = 2000) -> tuple[float, float]:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    x = np.random.default_rng(0).normal(size=(1, inp.shape[1])).astype(np.float32)
    for _ in range(50):
        sess.run(None, {inp.name: x})
    t = np.empty(runs)
    for i in range(runs):
        t0 = time.perf_counter()
        sess.run(None, {inp.name: x})
        t[i] = time.perf_counter() - t0
    return float(np.percentile(t, 50) * 1e3), float(np.percentile(t, 99) * 1e3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--onnx", nargs="*", default=[], help="exported policies to time as well")
    args = ap.parse_args()
    go2 = load_robot("go2")
    threads = torch.get_num_threads()
    print(machine.describe())
    print(
        f"training step, batch 1024, 18 joints (samples/s; 1 thread / {threads} threads) and single-thread ONNX "
        "latency on Go2 (ms, p50 / p99)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for preset in ("paper", "cpu"):
            for kind, hp in DISTILL_PRESETS[preset].students.items():
                torch.manual_seed(0)
                model = make_student(kind, **hp)
                torch.set_num_threads(1)
                one = train_rate(model)
                torch.set_num_threads(threads)
                many = train_rate(model)
                path = str(Path(tmp) / f"{preset}_{kind}.onnx")
                export_policy(RobotPolicy(model.eval(), go2), go2, path)
                p50, p99 = onnx_latency(path)
                print(
                    f"  {preset:5s} {kind:11s} {parameter_count(model):>9,} params | train {one:7,.0f} / "
                    f"{many:7,.0f} samples/s | onnx {p50:.3f} / {p99:.3f} ms"
                )
    for path in args.onnx:
        p50, p99 = onnx_latency(path)
        print(f"  {path}: onnx {p50:.3f} / {p99:.3f} ms")


if __name__ == "__main__":
    main()
