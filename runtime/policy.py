"""An exported ONNX policy, run with onnxruntime on the control thread.

The file describes itself (``unilegs.*`` metadata, see ``unilegs.contract``); ``OnnxPolicy.load`` reads that contract,
checks it against the robot about to be driven and refuses a mismatch *before* any motor is enabled. A file written by
``unilegs-export --wrap`` carries its layout (``unilegs.layout``, see ``unilegs.layout``); a file without one is our
own contract, so both load through this one path and the loop gets a ``PolicyLayout`` either way. Inference uses one
thread (no pool spinning on the control core), a preallocated float32 input and a few warm-up runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort

from unilegs.contract import ContractError, check_policy_metadata, parse_metadata
from unilegs.layout import PolicyLayout, check_layout_metadata, native_layout
from unilegs.robot import RobotDescription

WARMUP_RUNS = 20


class PolicyError(ContractError):
    """The policy file is missing, unreadable, or does not fit the robot."""


def session_options() -> ort.SessionOptions:
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.log_severity_level = 3
    return so


class OnnxPolicy:
    """obs (1, obs_size) float32 -> action (num_joints,) in [-1, 1] (clipping is the caller's contract step)."""

    def __init__(self, session: ort.InferenceSession, meta: dict, path: str, layout: PolicyLayout) -> None:
        self.session, self.meta, self.path, self.layout = session, meta, path, layout
        inp = session.get_inputs()
        if len(inp) != 1:
            names = [i.name for i in inp]
            raise PolicyError(f"{path}: expected one input (obs), found {names}")
        self.input_name = inp[0].name
        self.output_name = session.get_outputs()[0].name
        self.obs_size = int(meta["obs_size"])
        self.num_actions = len(meta["joint_names"])
        declared = inp[0].shape
        if not isinstance(declared[-1], int) or declared[-1] != self.obs_size:
            raise PolicyError(f"{path}: input shape {declared} does not end in obs_size {self.obs_size}")
        # float32 in, (1, num_joints) float32 out, nothing else: a float64 / int64 input cannot take the float32
        # observation, and a rank-1 output once sent its element 0 to all 12 joints in the first WALK tick
        outs = session.get_outputs()
        if (
            inp[0].type != "tensor(float)"
            or len(declared) != 2
            or declared[0] not in (1, None)
            and not isinstance(declared[0], str)
        ):
            raise PolicyError(
                f"{path}: input {self.input_name!r} is {inp[0].type} of shape {declared}; the runtime "
                f"feeds tensor(float) of shape (1, {self.obs_size})"
            )
        if outs[0].type != "tensor(float)":
            raise PolicyError(f"{path}: output {self.output_name!r} is {outs[0].type}; the runtime needs tensor(float)")
        self._obs = np.zeros((1, self.obs_size), dtype=np.float32)
        try:
            out = np.asarray(self.session.run([self.output_name], {self.input_name: self._obs})[0])
        except Exception as e:  # onnxruntime's own exception types: a graph that cannot run on one observation
            raise PolicyError(f"{path}: the model does not run on one observation ({type(e).__name__}: {e})") from e
        if out.shape != (1, self.num_actions):
            raise PolicyError(
                f"{path}: output has shape {out.shape} for one observation; the runtime needs "
                f"(1, {self.num_actions}), one action per joint in the metadata"
            )
        for _ in range(WARMUP_RUNS):
            self.session.run([self.output_name], {self.input_name: self._obs})

    @classmethod
    def load(cls, path: str | Path, desc: RobotDescription) -> OnnxPolicy:
        """Open, validate against ``desc``, warm up. Raises ``PolicyError`` / ``ContractError`` with the reason."""
        path = Path(path)
        if not path.is_file():
            raise PolicyError(f"policy file not found: {path}")
        try:
            session = ort.InferenceSession(str(path), session_options(), providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for corrupt files
            raise PolicyError(f"{path}: not a loadable ONNX model ({type(e).__name__}: {e})") from e
        meta = parse_metadata(session.get_modelmeta().custom_metadata_map)
        if "layout" in meta:
            layout = check_layout_metadata(meta, desc)
        else:
            check_policy_metadata(meta, desc)
            layout = native_layout(desc)
        return cls(session, meta, str(path), layout)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self._obs[0] = obs
        return self.session.run([self.output_name], {self.input_name: self._obs})[0][0]

    def warm(self, obs: np.ndarray) -> None:
        """Run once and discard the output (the loop's rehearsal before a deadline): the session holds no state."""
        self(obs)
