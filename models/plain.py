"""The plain (unconstrained) networks of the baseline agents.

They take the same arguments and return the same shapes as the equivariant networks
(:mod:`models.networks`) and the canonical ones (:mod:`models.canonical`), so an agent swaps
one for the other and nothing else:

* :class:`PlainActor`: ``obs (..., d_obs) -> (mean (..., d_act), log_std (..., d_act))``;
* :class:`PlainCritic`: ``obs (..., d_obs), act (..., d_act) -> (..., 1)``;
* :func:`mlp`: ``nn.Sequential`` of ``nn.Linear`` and ReLU (the plain Q-network).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["PlainActor", "PlainCritic", "mlp"]


def mlp(in_size: int, out_size: int, hidden: Sequence[int]) -> nn.Sequential:
    """``in_size -> hidden... -> out_size`` linear layers with ReLU between them."""
    sizes = [in_size, *hidden, out_size]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(hidden):
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PlainActor(nn.Module):
    """Gaussian policy head: ``obs (..., d_obs) -> (mean, log_std)``, each ``(..., d_act)``.

    The log-std is a state-dependent output of the network, clamped to ``log_std_bounds`` (as
    :class:`~torchsym.models.EquivariantActor` with ``state_dependent_std=True``).
    """

    def __init__(
        self,
        obs_size: int,
        act_size: int,
        hidden: Sequence[int],
        log_std_bounds: tuple[float, float] = (-20.0, 2.0),
    ):
        super().__init__()
        self.act_size = act_size
        self.log_std_bounds = tuple(float(v) for v in log_std_bounds)
        self.mlp = mlp(obs_size, 2 * act_size, hidden)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.mlp(obs)
        mean, log_std = out[..., : self.act_size], out[..., self.act_size :]
        return mean, log_std.clamp(*self.log_std_bounds)


class PlainCritic(nn.Module):
    """Action value ``Q(s, a)``: ``obs (..., d_obs), act (..., d_act) -> (..., 1)``."""

    def __init__(self, obs_size: int, act_size: int, hidden: Sequence[int]):
        super().__init__()
        self.mlp = mlp(obs_size + act_size, 1, hidden)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([obs, act], -1))
