"""The agent variants and what their networks read.

An agent of every variant builds its networks from :mod:`torchsym.models` (plain, equivariant
or canonical); this module says which variants exist, checks that a frame comes with the
``canonical`` variant only, and prepares the networks' input: the observation centred at the
symmetry origin and, for ``canonical``, canonicalised once for all the networks that read it.
"""

from __future__ import annotations

import numpy as np
import torch

from torchsym.groups.representations import Representation
from torchsym.models import variant_widths
from torchsym.nn.frames import Frame
from torchsym.rl.augment import Augmenter

__all__ = ["VARIANTS", "AgentBase", "check_frame", "network_inputs", "polyak_", "split_rows"]

VARIANTS = ("plain", "equivariant", "augment", "canonical")
"""The agent variants: plain networks, equivariant networks (weight sharing), plain networks +
augmentation, plain networks on canonical observations (a frame, :mod:`torchsym.nn.frames`)."""


def check_frame(variant: str, frame, obs_size: int) -> None:
    """The ``canonical`` variant needs a frame on the observation; the others take none."""
    if variant != "canonical":
        if frame is not None:
            raise ValueError(f"frame is for variant='canonical', got it with variant={variant!r}")
        return
    if not isinstance(frame, Frame):
        raise ValueError("variant='canonical' needs frame=, a torchsym.nn.frames.Frame "
                         f"(torchsym.models.frame_for(spec, group)), got {type(frame).__name__}")
    if frame.obs_size != obs_size:
        raise ValueError(f"frame acts on {frame.obs_size} observation features, obs_rep on {obs_size}")


def network_inputs(obs: torch.Tensor, offset: torch.Tensor, frame: Frame | None = None):
    """What an agent's networks read: the observations centred at the symmetry origin, and
    canonicalised once by ``frame`` (the ``canonical`` variant) for every network that reads them."""
    s = obs - offset
    return s if frame is None else frame.canonical(s)


@torch.no_grad()
def polyak_(pairs, tau: float) -> None:
    """Move each target tensor of ``(target, online)`` ``pairs`` the fraction ``tau`` of the way to
    its online tensor, in place: one lerp per tensor (the fused multi-tensor form is private torch
    API). The in-place update bumps the targets' versions, so an equivariant network's cached
    weights are rebuilt."""
    for target, online in pairs:
        target.lerp_(online, tau)


def split_rows(x, n: int):
    """The first ``n`` rows of network inputs (a tensor or a frame's
    :class:`~torchsym.nn.frames.Canonical`) and the rest."""
    if isinstance(x, torch.Tensor):
        return x[:n], x[n:]
    return x.rows(slice(None, n)), x.rows(slice(n, None))


class AgentBase:
    """What every agent (:class:`~torchsym.rl.SAC`, :class:`~torchsym.rl.DQN`) sets up the same
    way: the variant and its checks, the hyper-parameters, the symmetry origin, the augmenter of
    the ``augment`` variant, the frame of ``canonical``, and a seeded generator."""

    def _setup(self, variant: str, obs_rep: Representation, act_rep: Representation, config, offset,
               seed: int, frame: Frame | None) -> tuple[int, ...]:
        """Set the shared attributes; the variant's hidden widths."""
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        check_frame(variant, frame, obs_rep.size)
        self.variant, self.config, self.frame = variant, config, frame
        self.offset = torch.zeros(obs_rep.size) if offset is None else torch.as_tensor(
            np.asarray(offset, dtype=np.float32))
        self.augmenter = Augmenter(obs_rep, act_rep, offset) if variant == "augment" else None
        self.generator = torch.Generator().manual_seed(int(seed))
        return variant_widths(config.hidden, obs_rep.group.order, variant, config.equivariant_width)

    def _inputs(self, obs: torch.Tensor):
        """What the networks read (:func:`network_inputs`)."""
        return network_inputs(obs, self.offset, self.frame)
