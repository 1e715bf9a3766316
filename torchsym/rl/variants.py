"""The agent variants and what their networks read.

An agent of every variant builds its networks from :mod:`torchsym.models` (plain, equivariant
or canonical); this module says which variants exist, checks that a frame comes with the
``canonical`` variant only, and prepares the networks' input: the observation centred at the
symmetry origin and, for ``canonical``, canonicalised once for all the networks that read it.
"""

from __future__ import annotations

import torch

from torchsym.nn.frames import Frame

__all__ = ["VARIANTS", "check_frame", "network_inputs", "split_rows"]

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


def split_rows(x, n: int):
    """The first ``n`` rows of network inputs (a tensor or a frame's
    :class:`~torchsym.nn.frames.Canonical`) and the rest."""
    if isinstance(x, torch.Tensor):
        return x[:n], x[n:]
    return x.rows(slice(None, n)), x.rows(slice(n, None))
