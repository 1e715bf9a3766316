"""The plain (unconstrained) networks of the baseline agents, and the width rule.

They take the same arguments and return the same shapes as the equivariant networks of
:mod:`torchsym.models`, so an agent swaps one for the other and nothing else:

* :class:`PlainActor`: ``obs (..., d_obs) -> (mean (..., d_act), log_std (..., d_act))``;
* :class:`PlainCritic`: ``obs (..., d_obs), act (..., d_act) -> (..., 1)``;
* :func:`mlp`: ``nn.Sequential`` of ``nn.Linear`` and ReLU (the plain Q-network).

**Widths.** Every variant's hidden widths are rounded up to a multiple of ``|G|``
(:func:`hidden_widths`) so that an equivariant layer's regular channels fill them exactly. By
default (``equivariant_width="same"``) the equivariant networks get plain's widths: equal
activations and equal forward cost once the weights are expanded, and about ``1/|G|`` of the
free parameters of a plain layer (regular to regular), which is the point of weight sharing.
``equivariant_width="matched"`` (:func:`variant_widths`) widens the equivariant layers by
``sqrt(|G|)`` (4x for D8) to about plain's parameter count, at about ``|G|`` times the arithmetic
of a hidden layer; the benchmark reports both counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from torchsym.nn.canonical import Frame

__all__ = ["VARIANTS", "WIDTHS", "PlainActor", "PlainCritic", "check_frame", "check_width_rule", "hidden_widths",
           "mlp", "network_inputs", "split_rows", "variant_widths"]

VARIANTS = ("plain", "equivariant", "augment", "canonical")
"""The agent variants: plain networks, equivariant networks (weight sharing), plain networks +
augmentation, plain networks on canonical observations (a frame, :mod:`torchsym.nn.canonical`)."""


WIDTHS = ("same", "matched")
"""Width rules of the equivariant networks (``equivariant_width`` of the agent configs)."""


def check_frame(variant: str, frame, obs_size: int) -> None:
    """The ``canonical`` variant needs a frame on the observation; the others take none."""
    if variant != "canonical":
        if frame is not None:
            raise ValueError(f"frame is for variant='canonical', got it with variant={variant!r}")
        return
    if not isinstance(frame, Frame):
        raise ValueError("variant='canonical' needs frame=, a torchsym.nn.canonical.Frame "
                         f"(EnvSymmetrySpec.frame_for(group)), got {type(frame).__name__}")
    if frame.obs_size != obs_size:
        raise ValueError(f"frame acts on {frame.obs_size} observation features, obs_rep on {obs_size}")


def network_inputs(obs: torch.Tensor, offset: torch.Tensor, frame: Frame | None = None):
    """What an agent's networks read: the observations centred at the symmetry origin, and
    canonicalised once by ``frame`` (the ``canonical`` variant) for every network that reads them."""
    s = obs - offset
    return s if frame is None else frame.canonical(s)


def split_rows(x, n: int):
    """The first ``n`` rows of network inputs (a tensor or a frame's
    :class:`~torchsym.nn.canonical.Canonical`) and the rest."""
    if isinstance(x, torch.Tensor):
        return x[:n], x[n:]
    return x.rows(slice(None, n)), x.rows(slice(n, None))


def check_width_rule(rule) -> None:
    """``ValueError`` unless ``rule`` is one of :data:`WIDTHS` (the ``equivariant_width`` setting)."""
    if rule not in WIDTHS:
        raise ValueError(f"equivariant_width must be one of {WIDTHS}, got {rule!r}")


def hidden_widths(hidden: Sequence[int], order: int, rule: str = "same") -> tuple[int, ...]:
    """Each width rounded up to a multiple of the group order ``order``.

    ``rule="matched"`` first multiplies it by ``sqrt(order)``: a layer between ``w / |G|`` regular
    channels holds ``w**2 / |G|`` coefficients, so ``w * sqrt(|G|)`` neurons give about the
    parameter count of a plain ``w``-wide layer (and about ``|G|`` times its arithmetic).
    """
    check_width_rule(rule)
    scale = math.sqrt(order) if rule == "matched" else 1.0
    return tuple(int(math.ceil(w * scale / order - 1e-9) * order) for w in hidden)


def variant_widths(hidden: Sequence[int], order: int, variant: str, rule: str) -> tuple[int, ...]:
    """The hidden widths of an agent variant: ``rule`` applies to the equivariant networks only."""
    check_width_rule(rule)
    return hidden_widths(hidden, order, rule if variant == "equivariant" else "same")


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
