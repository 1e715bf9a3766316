"""RL networks made equivariant by a frame (:mod:`torchsym.nn.canonical`): any plain network,
evaluated on the canonical observation, with the actions mapped through the frame's element.

* :class:`CanonicalQNetwork` (discrete actions): :math:`Q(s)_i = f(z(s))_{\\pi_{g(s)}(i)}`.
* :class:`CanonicalCritic` (continuous actions): :math:`Q(s, a) = f(z(s), \\rho_{act}(g(s)) a)`.
* :class:`CanonicalActor` (Gaussian policy): mean :math:`\\rho_{act}(g(s))^T \\mu(z(s))`, log-std
  permuted alike (the action representation must be a signed permutation, as the tanh squash
  of SAC needs anyway).

Each costs one forward of its plain network plus the frame (a dozen small tensor operations;
pass the :class:`~torchsym.nn.canonical.Canonical` of ``frame.canonical(obs)`` instead of
``obs`` to share it between networks), and is exactly invariant / equivariant for every element the frame canonicalises, including the
continuous rotations of :class:`~torchsym.nn.canonical.PlanarFrame`.

Example:
    >>> import torch
    >>> from torchsym.envs import get_spec
    >>> from torchsym.models import frame_for
    >>> from torchsym.groups import Group
    >>> spec = get_spec("Reacher-v5")
    >>> frame = frame_for(spec, Group.o2())
    >>> inner = torch.nn.Sequential(torch.nn.Linear(12, 32), torch.nn.ReLU(), torch.nn.Linear(32, 1))
    >>> critic = CanonicalCritic(frame, lambda z, a: inner(torch.cat([z, a], -1)))
    >>> critic(torch.randn(5, 10), torch.randn(5, 2)).shape
    torch.Size([5, 1])
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from torchsym.nn.canonical import Canonical, Frame

__all__ = ["CanonicalActor", "CanonicalCritic", "CanonicalQNetwork"]


def _check(frame, net, discrete: bool):
    if not isinstance(frame, Frame):
        raise TypeError(f"frame must be a torchsym.nn.canonical.Frame, got {type(frame).__name__}")
    if not callable(net):
        raise TypeError(f"net must be a module or callable, got {type(net).__name__}")
    if discrete != (frame.act_size is None):
        want = "discrete (permuted) actions" if discrete else "continuous actions"
        raise ValueError(f"this network needs a frame for {want}; the frame has "
                         f"{'continuous' if frame.act_size else 'discrete'} ones")


class _Canonical(nn.Module):
    def __init__(self, frame: Frame, net: Callable, discrete: bool):
        super().__init__()
        _check(frame, net, discrete)
        self.frame = frame
        self.net = net  # registered as a submodule when it is one

    def _obs(self, obs: torch.Tensor | Canonical) -> Canonical:
        if isinstance(obs, Canonical):  # canonicalised by the caller, once for several networks
            return obs
        if obs.shape[-1] != self.frame.obs_size:
            raise ValueError(f"obs must have {self.frame.obs_size} features in its last dimension, got "
                             f"shape {tuple(obs.shape)}")
        return self.frame.canonical(obs)


class CanonicalQNetwork(_Canonical):
    """``obs (..., d_obs) -> (..., |A|)`` Q-values, equivariant: ``net`` maps canonical
    observations to canonical Q-values."""

    def __init__(self, frame: Frame, net: Callable):
        super().__init__(frame, net, discrete=True)

    def forward(self, obs: torch.Tensor | Canonical) -> torch.Tensor:
        z, index = self._obs(obs)
        return Frame.q_to_world(index, self.net(z))


class CanonicalCritic(_Canonical):
    """``obs (..., d_obs), act (..., d_act) -> (..., 1)``, invariant: ``net(z, a_canonical)``."""

    def __init__(self, frame: Frame, net: Callable):
        super().__init__(frame, net, discrete=False)

    def forward(self, obs: torch.Tensor | Canonical, act: torch.Tensor) -> torch.Tensor:
        z, transform = self._obs(obs)
        return self.net(z, Frame.to_canonical(transform, act.to(z.dtype)))


class CanonicalActor(_Canonical):
    """``obs (..., d_obs) -> (mean, log_std)``, each ``(..., d_act)``, equivariant: ``net`` maps
    canonical observations to the canonical action's mean and log-std."""

    def __init__(self, frame: Frame, net: Callable):
        super().__init__(frame, net, discrete=False)

    def forward(self, obs: torch.Tensor | Canonical) -> tuple[torch.Tensor, torch.Tensor]:
        z, transform = self._obs(obs)
        mean, log_std = self.net(z)
        # a signed permutation: its absolute value permutes the standard deviations alike
        return Frame.to_world(transform, mean), Frame.to_world(transform.abs(), log_std)
