"""Network pieces shared by every learner: the object-centric encoder and MLP helpers.

The paper ("Implementation Details") uses an object-centric feature extractor (adapted from CAVIN,
Fang et al. 2019) for the actor, the critics and the Q-network, with 64-unit fully connected layers.
Ours: one per-object MLP shared across object slots, masked mean- and max-pooling over present
objects, concatenated with an MLP of the gripper features. The observation's fixed slot count and
presence mask keep every tensor shape independent of how many objects a task has.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from slidebench.core import ObsLayout


@dataclass(frozen=True)
class NetworkConfig:
    """Width and Adam settings every learner's config starts from (they extend it)."""

    hidden: int = 64
    """Width of every hidden layer, encoders included (paper, "Implementation Details": 64-unit
    fully connected layers, for every method's components alike)."""
    lr: float = 3e-4
    """Adam learning rate (paper, "Implementation Details")."""
    betas: tuple[float, float] = (0.9, 0.999)
    """Adam moment decays (paper; PyTorch's default)."""
    eps: float = 1e-8
    """Adam denominator constant (PyTorch's default)."""
    device: str = "cpu"
    """Torch device of the parameters, batches and samplers (cpu | cuda; a method's sections
    take the run's `device`)."""


def mlp(in_dim: int, hidden: int, out_dim: int, layers: int = 2) -> nn.Sequential:
    """`layers` hidden ReLU layers of `hidden` units, then a linear head."""
    modules: list[nn.Module] = []
    dim = in_dim
    for _ in range(layers):
        modules += [nn.Linear(dim, hidden), nn.ReLU()]
        dim = hidden
    modules.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*modules)


class ObjectCentricEncoder(nn.Module):
    """Flat observation [B, flat_dim] -> feature [B, out_dim], invariant to object-slot order."""

    def __init__(self, layout: ObsLayout, hidden: int = 64) -> None:
        super().__init__()
        self.layout = layout
        self.object_net = nn.Sequential(
            nn.Linear(layout.object_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
        )
        self.gripper_net = nn.Sequential(nn.Linear(layout.gripper_dim, hidden), nn.ReLU())
        self.out_dim = 3 * hidden

    def forward(self, flat: torch.Tensor) -> torch.Tensor:
        gripper, objects, mask = self.layout.split(flat)
        per_object = self.object_net(objects)                      # [B, N, H]
        m = mask.unsqueeze(-1)
        present = m.sum(-2)
        mean_pool = (per_object * m).sum(-2) / present.clamp(min=1.0)
        max_pool = (per_object * m - (1.0 - m) * 1e4).amax(-2) * (present > 0.5)
        return torch.cat([self.gripper_net(gripper), mean_pool, max_pool], dim=-1)


def mlp_on_parts(net: nn.Module, params: Mapping[str, torch.Tensor],
                 parts: Sequence[torch.Tensor]) -> torch.Tensor:
    """`net` (an `mlp`) applied to `torch.cat(parts, -1)` with the given parameters.

    The first layer multiplies each part by its own block of columns instead of building the
    concatenation: no copy of the input, and a part that needs no gradient (a skill one-hot, an
    action) costs no input gradient in the backward pass.
    """
    layers = iter(net.named_children())
    first, _ = next(layers)
    weight = params[f"{first}.weight"]
    out, start = params[f"{first}.bias"], 0
    for part in parts:
        width = part.shape[-1]
        out = out + part @ weight[:, start:start + width].t()
        start += width
    for name, layer in layers:
        if isinstance(layer, nn.Linear):
            out = nn.functional.linear(out, params[f"{name}.weight"], params[f"{name}.bias"])
        else:
            out = layer(out)
    return out
