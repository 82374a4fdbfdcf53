"""Network models plugged into rsl-rl-lib 5.5.1 by ``class_name`` ("unilegs.training.models:LayerNormMLPModel").

Why a custom class: the paper's teacher is [1024, 768, 512, 256, 128] with LayerNorm after each hidden layer, and
rsl_rl's built-in ``MLP`` is Linear + activation only. Subclassing ``MLPModel`` and swapping its ``mlp`` keeps
everything else of rsl_rl (observation normalisation, Gaussian head, checkpoints, JIT/ONNX export, which deep-copy
``self.mlp``) working unchanged.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_nn_activation
from tensordict import TensorDict


def layernorm_mlp(
    input_dim: int, output_dim: int, hidden_dims: list[int] | tuple[int, ...], activation: str = "elu"
) -> nn.Sequential:
    """Linear -> LayerNorm -> activation for every hidden layer, then a linear output layer."""
    layers: list[nn.Module] = []
    prev = input_dim
    for h in hidden_dims:
        layers += [nn.Linear(prev, h), nn.LayerNorm(h), resolve_nn_activation(activation)]
        prev = h
    layers.append(nn.Linear(prev, output_dim))
    return nn.Sequential(*layers)


class LayerNormMLPModel(MLPModel):
    """``MLPModel`` whose MLP has a LayerNorm after each hidden layer (the paper's teacher)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (1024, 768, 512, 256, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
    ) -> None:
        super().__init__(
            obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization, distribution_cfg
        )
        out_dim = self.distribution.input_dim if self.distribution is not None else output_dim
        self.mlp = layernorm_mlp(self._get_latent_dim(), out_dim, list(hidden_dims), activation)
        if self.distribution is not None:
            self.distribution.init_mlp_weights(self.mlp)


def init_action_mean(model: nn.Module, action: np.ndarray, weight_scale: float = 0.1) -> None:
    """Start an actor's mean output at ``action``: last layer bias = action, its weights scaled down.

    Used with ``unilegs.training.stance.standing_action`` so that a fresh policy stands at the policy gains.
    """
    mlp = model.get_submodule("mlp")
    last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
    if last.out_features != len(action):
        raise ValueError(f"actor has {last.out_features} outputs, action has {len(action)}")
    with torch.no_grad():
        last.weight.mul_(weight_scale)
        last.bias.copy_(torch.as_tensor(action, dtype=last.bias.dtype))
