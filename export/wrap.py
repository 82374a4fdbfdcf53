"""Wrap another framework's policy (ONNX or TorchScript) into a self-describing UniLegs ONNX file.

    unilegs-export --wrap motion.pt --layout legged_gym_go2 --robot go2 -o go2_legged_gym.onnx

The layout (``unilegs.layout``) is resolved for the robot (joints mapped by name; unknown ones refused) and written
into the file's ``metadata_props`` with the usual ``unilegs.*`` entries, so the runtime loads the result through the
same ``OnnxPolicy.load`` as our own exports. The file must take exactly the layout's observation size and give one
action per joint; parity between the source and the written file is checked with onnxruntime at batch 1 on random
observations drawn at the layout's scale; the file is written beside the target and moved over it only then.

TorchScript goes through torch's TorchScript-based ONNX exporter: the dynamo exporter cannot trace a ScriptModule
(``torch.export`` refuses it), and a TorchScript file is exactly what that exporter was made for.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from unilegs.contract import CONTRACT_VERSION, ContractError
from unilegs.export.onnx_io import OPSET, PARITY_ATOL, ExportReport
from unilegs.layout import LayoutError, PolicyLayout, load_layout
from unilegs.robot import RobotDescription, load_robot

PARITY_SAMPLES = 200


def wrap_policy(
    source: str | Path,
    layout_file: str | Path,
    robot: str,
    output: str | Path | None = None,
) -> ExportReport:
    """Wrap ``source`` for ``robot`` under ``layout_file``; raises ContractError (LayoutError) with the reason."""
    source = Path(source)
    if not source.is_file():
        raise ContractError(f"policy file not found: {source}")
    desc = load_robot(robot)
    layout = load_layout(layout_file).resolve(desc)
    out = Path(output) if output else source.with_name(f"{source.stem}_{desc.name}.onnx")
    t0 = time.perf_counter()
    if source.suffix == ".onnx":
        model, reference = _from_onnx(source, layout)
    else:
        model, reference = _from_torchscript(source, layout)
    _check_signature(model, layout, source)
    meta = wrap_metadata(layout, desc)
    meta["unilegs.provenance"] = json.dumps(
        {
            "wrapped": source.name,
            "sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
            "layout_file": Path(layout_file).name,
            "exported_unix": time.time(),
        }
    )
    # a source's own unilegs.* entries (a file wrapped again) would contradict the new layout: dropped
    kept = {p.key: p.value for p in model.metadata_props if not p.key.startswith("unilegs.")}
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, {**kept, **meta})
    model.producer_name = "unilegs"
    try:
        onnx.checker.check_model(model)
    except onnx.checker.ValidationError as e:
        raise ContractError(f"{source}: the wrapped model is not valid ONNX ({str(e).splitlines()[0]})") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".partial")
    try:
        onnx.save(model, str(tmp))
        err = parity(reference, tmp, random_observations(layout, PARITY_SAMPLES))
        if not err <= PARITY_ATOL:
            raise ContractError(
                f"{out}: the wrapped file differs from {source.name} by {err:.2e} "
                f"(> {PARITY_ATOL:.0e}); nothing written"
            )
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return ExportReport(str(out), time.perf_counter() - t0, err, None, out.stat().st_size)


def wrap_metadata(layout: PolicyLayout, desc: RobotDescription) -> dict[str, str]:
    """The ``unilegs.*`` entries of a wrapped file: the layout, and the few keys every policy file has."""
    entries = {
        "contract_version": CONTRACT_VERSION,
        "robot": desc.name,
        "joint_names": list(layout.joint_names),
        "obs_size": layout.size,
        "control_hz": layout.control_hz,
    }
    meta = {f"unilegs.{k}": json.dumps(v) for k, v in entries.items()}
    meta["unilegs.layout"] = layout.to_json()
    return meta


def _from_onnx(source: Path, layout: PolicyLayout):
    try:
        model = onnx.load(str(source))
        onnx.checker.check_model(model)
        session = ort.InferenceSession(str(source), providers=["CPUExecutionProvider"])
    except Exception as e:  # onnx / onnxruntime raise their own types for a corrupt file
        raise ContractError(f"{source}: not a loadable ONNX model ({type(e).__name__}: {e})") from None
    inputs = [i.name for i in session.get_inputs()]
    if len(inputs) != 1:
        raise LayoutError(f"{source}: {len(inputs)} inputs {inputs}; a policy takes one observation vector")
    if layout.input_name not in inputs:
        raise LayoutError(f"{source}: input is named {inputs[0]!r}, the layout declares io.input {layout.input_name!r}")
    outputs = [o.name for o in session.get_outputs()]
    if layout.output_name not in outputs:
        raise LayoutError(f"{source}: outputs {outputs}, the layout declares io.output {layout.output_name!r}")
    if outputs[0] != layout.output_name:  # the runtime reads the first output
        raise LayoutError(
            f"{source}: the actions ({layout.output_name!r}) must be the first output, not {outputs[0]!r}"
        )

    def reference(obs: np.ndarray) -> np.ndarray:
        return session.run([layout.output_name], {layout.input_name: obs})[0]

    return model, reference


def _from_torchscript(source: Path, layout: PolicyLayout):
    import torch

    try:
        module = torch.jit.load(str(source), map_location="cpu").eval()
    except Exception as e:  # RuntimeError for anything that is not a TorchScript archive
        raise ContractError(
            f"{source}: neither an .onnx file nor a loadable TorchScript module "
            f"({type(e).__name__}: {str(e).splitlines()[0]})"
        ) from None
    example = torch.from_numpy(random_observations(layout, 2))
    try:
        with torch.no_grad():
            got = module(example)
    except Exception as e:  # a wrong input size surfaces as a shape error inside the module
        raise LayoutError(
            f"{source}: does not take the layout's {layout.size} inputs ({type(e).__name__}: {str(e).splitlines()[0]})"
        ) from None
    if not isinstance(got, torch.Tensor) or got.shape != (2, len(layout.joint_names)):
        shape = tuple(got.shape) if isinstance(got, torch.Tensor) else type(got).__name__
        raise LayoutError(
            f"{source}: maps (2, {layout.size}) to {shape}, the layout needs "
            f"(2, {len(layout.joint_names)}) (one action per joint)"
        )
    buf = io.BytesIO()
    try:
        with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            torch.onnx.export(
                module,
                (example,),
                buf,  # type: ignore[arg-type]  # a file object works
                dynamo=False,
                opset_version=OPSET,
                input_names=[layout.input_name],
                output_names=[layout.output_name],
                dynamic_axes={layout.input_name: {0: "batch"}, layout.output_name: {0: "batch"}},
            )
    except Exception as e:  # an operator the exporter cannot map, control flow it cannot trace
        raise ContractError(
            f"{source}: cannot be converted to ONNX ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
        ) from None
    model = onnx.load_from_string(buf.getvalue())

    def reference(obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return module(torch.from_numpy(obs)).numpy()

    return model, reference


def _check_signature(model: onnx.ModelProto, layout: PolicyLayout, source: Path) -> None:
    """The file's declared input / output widths against the layout: the wrong-size refusal, with both numbers."""

    def last_dim(value_info) -> int | None:
        dims = value_info.type.tensor_type.shape.dim
        return dims[-1].dim_value if dims and dims[-1].HasField("dim_value") else None

    width = last_dim(model.graph.input[0])
    if width is not None and width != layout.size:
        raise LayoutError(
            f"{source}: takes {width} inputs, layout {layout.name} assembles {layout.size} "
            f"({' + '.join(f'{n} {s}' for n, s in layout.terms)} x history {layout.history})"
        )
    actions = last_dim(model.graph.output[0])
    if actions is not None and actions != len(layout.joint_names):
        raise LayoutError(
            f"{source}: gives {actions} actions, layout {layout.name} names {len(layout.joint_names)} joints"
        )


def random_observations(layout: PolicyLayout, count: int, seed: int = 0) -> np.ndarray:
    """Observations at the layout's scale (gravity near (0, 0, -1), the rest N(0, 0.5) before scaling)."""
    rng = np.random.default_rng(seed)
    frames = []
    for (name, size), scale in zip(layout.terms, layout.scales, strict=True):
        raw = rng.normal(0.0, 0.5, size=(count, layout.history, size))
        if name == "projected_gravity":
            raw = np.array([0.0, 0.0, -1.0]) + 0.1 * raw
        frames.append(raw * np.asarray(scale))
    obs = np.concatenate(frames, axis=-1).reshape(count, -1)
    return obs.astype(np.float32)


def parity(reference, path: Path, obs: np.ndarray) -> float:
    """Max abs difference between the source and the written file, one observation at a time (the runtime's way)."""
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    name, out = sess.get_inputs()[0].name, sess.get_outputs()[0].name
    worst = 0.0
    for i in range(len(obs)):
        x = obs[i : i + 1]
        diff = np.abs(reference(x) - sess.run([out], {name: x})[0])
        if not np.all(np.isfinite(diff)):  # NaN on either side is never parity
            return float("inf")
        worst = max(worst, float(np.max(diff)))
    return worst
