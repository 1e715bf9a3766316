"""Reference reinforcement-learning networks built from :mod:`torchsym.nn`.

Each network is an :class:`~torchsym.nn.EquivariantMLP` (regular-representation hidden channels)
with the input and output representations an RL agent needs:

* :class:`EquivariantQNetwork` (discrete actions): :math:`Q(\\rho_{obs}(g) s) = P(g)\\, Q(s)`, with
  :math:`P` a permutation representation on the actions (CartPole: the mirror swaps left/right).
* :class:`EquivariantCritic` (continuous actions): :math:`Q(\\rho_{obs}(g) s, \\rho_{act}(g) a) =
  Q(s, a)`, an invariant of the input :math:`s \\oplus a`.
* :class:`EquivariantActor` (continuous actions, Gaussian policy): the mean transforms with
  :math:`\\rho_{act}`, the log standard deviation is invariant.

All representations must be built from ``group`` itself (a finite group: discretize a continuous
one first, ``group.discretize(n)``).

Example:
    >>> import torch
    >>> from torchsym.groups import Group, representations as reps
    >>> g = Group.cyclic(2)  # CartPole's mirror: (x, x_dot, theta, theta_dot) -> minus itself
    >>> obs = reps.standard(g) + reps.standard(g)
    >>> swap = reps.permutation(g, [[0, 1], [1, 0]])
    >>> q = EquivariantQNetwork(g, obs, swap, hidden=(32, 32))
    >>> q(torch.randn(5, 4)).shape
    torch.Size([5, 2])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import nn

from torchsym.groups import representations as reps
from torchsym.groups.group import Group
from torchsym.groups.representations import Representation
from torchsym.nn import EquivariantMLP
from torchsym.nn.basis import same_group
from torchsym.nn.linear import TORCH_INIT_GAIN, check_group

__all__ = ["EquivariantActor", "EquivariantCritic", "EquivariantQNetwork"]


# ----------------------------------------------------------------------------- validation


def _check_rep(rep, group: Group, name: str) -> Representation:
    if not isinstance(rep, Representation):
        raise TypeError(f"{name} must be a torchsym Representation, got {type(rep).__name__}")
    if not same_group(rep.group, group):
        raise ValueError(
            f"{name} ({rep.name}) is a representation of {rep.group!r}, but group is {group!r}; "
            f"build {name} from the same group (same elements in the same order)"
        )
    return rep


def _is_permutation(rep: Representation) -> bool:
    m = rep.matrices
    binary = bool(((m == 0) | (m == 1)).all())
    return binary and bool((m.sum(1) == 1).all()) and bool((m.sum(2) == 1).all())


def _check_input(x: torch.Tensor, size: int, name: str, rep_name: str) -> None:
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if x.dim() == 0 or x.shape[-1] != size:
        raise ValueError(
            f"{name} must have last dimension {rep_name}.size={size}, got shape {tuple(x.shape)}"
        )


def _orbit_classes(rep: Representation) -> torch.Tensor:
    """``(n,)`` long: coordinates linked by some :math:`\\rho(g)_{ij} \\ne 0` share a class.

    The classes are the connected components of the support graph of the matrices, so every
    :math:`\\rho(g)` maps the span of each class into itself. Classes are numbered in order of
    their first coordinate.
    """
    n = rep.size
    link = (rep.matrices.abs() > 1e-12).any(0)
    link = link | link.T | torch.eye(n, dtype=torch.bool)
    label = torch.arange(n)
    while True:  # label propagation: min label over neighbours until stable
        new = torch.where(link, label[None, :], n).amin(1)
        if torch.equal(new, label):
            break
        label = new
    return torch.unique(label, return_inverse=True)[1]


# ----------------------------------------------------------------------------- networks


class _EquivariantNetwork(nn.Module):
    """What the three networks share: a finite group, the observation's representation and one
    more (the actions'), checked against it, and an :class:`~torchsym.nn.EquivariantMLP`."""

    def __init__(self, group: Group, obs_rep: Representation, other: Representation, other_name: str):
        super().__init__()
        self.group = check_group(group)
        self.obs_rep = _check_rep(obs_rep, self.group, "obs_rep")
        self.obs_size = obs_rep.size
        _check_rep(other, self.group, other_name)

    def _build_mlp(self, in_rep: Representation, out_rep: Representation, hidden, activation, init_gain):
        self.mlp = EquivariantMLP(self.group, in_rep, out_rep, hidden=hidden, activation=activation,
                                  init_gain=init_gain)


class EquivariantQNetwork(_EquivariantNetwork):
    """Q-values of discrete actions, permuted by the group like the actions themselves.

    .. math:: Q(\\rho_{obs}(g)\\, s) = P(g)\\, Q(s) \\quad \\forall g \\in G,

    where :math:`P(g)` permutes the actions: if the mirror image of action ``a`` is action ``b``,
    the value of ``a`` in state ``s`` is the value of ``b`` in the mirrored state.

    Args:
        group: a finite group.
        obs_rep: representation of ``group`` on the observation, size ``d_obs``.
        n_actions_perm: a permutation representation of ``group`` on the ``|A|`` actions
            (:func:`torchsym.groups.representations.permutation`).
        hidden: hidden widths (rounded up to multiples of ``|G|``, regular channels).
        activation: pointwise activation module class.
        init_gain: initial weight scale (default :data:`~torchsym.nn.linear.TORCH_INIT_GAIN`:
            ``nn.Linear``'s, so the network starts at the scales of the plain one it replaces;
            1 for a variance-preserving init).

    Shapes: ``(..., d_obs) -> (..., |A|)``.

    Example:
        >>> import torch
        >>> from torchsym.groups import Group, representations as reps
        >>> g = Group.cyclic(2)
        >>> q = EquivariantQNetwork(g, reps.standard(g) + reps.standard(g),
        ...                         reps.permutation(g, [[0, 1], [1, 0]]), hidden=(16,))
        >>> s = torch.randn(3, 4)
        >>> torch.allclose(q(-s), q(s).flip(-1), atol=1e-6)
        True
    """

    def __init__(self, group: Group, obs_rep: Representation, n_actions_perm: Representation,
                 hidden: Sequence[int] = (128, 128), activation: Callable[[], nn.Module] = nn.ReLU,
                 init_gain: float = TORCH_INIT_GAIN):
        super().__init__(group, obs_rep, n_actions_perm, "n_actions_perm")
        self.action_rep = n_actions_perm
        if not _is_permutation(self.action_rep):
            raise ValueError(
                f"n_actions_perm ({self.action_rep.name}) must be a permutation representation "
                f"(0/1 matrices with one 1 per row and column): build it with "
                f"representations.permutation(group, perms)"
            )
        self.n_actions = n_actions_perm.size
        self._build_mlp(obs_rep, n_actions_perm, hidden, activation, init_gain)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``(..., d_obs) -> (..., |A|)`` Q-values."""
        _check_input(obs, self.obs_size, "obs", "obs_rep")
        return self.mlp(obs)

    def export(self) -> nn.Sequential:
        """A plain ``nn.Sequential`` (``nn.Linear`` + activations) with the same outputs."""
        return self.mlp.export()


class EquivariantCritic(_EquivariantNetwork):
    """Invariant action-value :math:`Q(s, a)` for continuous actions.

    .. math:: Q(\\rho_{obs}(g)\\, s,\\ \\rho_{act}(g)\\, a) = Q(s, a) \\quad \\forall g \\in G.

    The input is the concatenation :math:`[s, a]`, which transforms with
    :math:`\\rho_{obs} \\oplus \\rho_{act}`; the output is one trivial (invariant) feature.

    Args:
        group: a finite group.
        obs_rep: representation of ``group`` on the observation, size ``d_obs``.
        act_rep: representation of ``group`` on the action, size ``d_act``.
        hidden: hidden widths (rounded up to multiples of ``|G|``, regular channels).
        activation: pointwise activation module class.
        init_gain: initial weight scale (default :data:`~torchsym.nn.linear.TORCH_INIT_GAIN`:
            ``nn.Linear``'s, so the network starts at the scales of the plain one it replaces;
            1 for a variance-preserving init).

    Shapes: ``obs (..., d_obs)``, ``act (..., d_act)`` -> ``(..., 1)``.
    """

    def __init__(self, group: Group, obs_rep: Representation, act_rep: Representation,
                 hidden: Sequence[int] = (128, 128), activation: Callable[[], nn.Module] = nn.ReLU,
                 init_gain: float = TORCH_INIT_GAIN):
        super().__init__(group, obs_rep, act_rep, "act_rep")
        self.act_rep, self.act_size = act_rep, act_rep.size
        self.in_rep = obs_rep + act_rep
        self._build_mlp(self.in_rep, reps.trivial(self.group), hidden, activation, init_gain)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``obs (..., d_obs)``, ``act (..., d_act)`` -> ``(..., 1)`` values."""
        _check_input(obs, self.obs_size, "obs", "obs_rep")
        _check_input(act, self.act_size, "act", "act_rep")
        if obs.shape[:-1] != act.shape[:-1]:
            raise ValueError(
                f"obs and act must have the same batch shape, got {tuple(obs.shape)} and "
                f"{tuple(act.shape)}"
            )
        return self.mlp(torch.cat([obs, act], -1))

    def export(self) -> nn.Sequential:
        """A plain ``nn.Sequential`` on the concatenated input ``torch.cat([obs, act], -1)``."""
        return self.mlp.export()


class EquivariantActor(_EquivariantNetwork):
    """Gaussian policy head: an equivariant mean and an invariant log standard deviation.

    .. math:: \\mu(\\rho_{obs}(g)\\, s) = \\rho_{act}(g)\\, \\mu(s), \\qquad
              \\log\\sigma(\\rho_{obs}(g)\\, s) = \\log\\sigma(s) \\quad \\forall g \\in G.

    **log-std choice.** The action coordinates are split into *orbit classes*: the connected
    components of the coordinates that some :math:`\\rho_{act}(g)` mixes (for a signed
    permutation, the orbits of the coordinates; for a rotation block, the whole block). All
    coordinates of a class share one standard deviation. With ``state_dependent_std=True``
    (default) it is an invariant (trivial-representation) output of the same network, one per
    class; otherwise a learned parameter per class, independent of the state. Either way
    :math:`\\Sigma = \\mathrm{diag}(\\sigma^2)` is a multiple of the identity on each class, so
    for an orthogonal :math:`\\rho_{act}` (standard, det, permutation, regular and their sums are)
    :math:`\\rho_{act}(g) \\Sigma \\rho_{act}(g)^T = \\Sigma`: the policy distribution itself is
    equivariant, :math:`\\pi(\\rho_{act}(g) a \\mid \\rho_{obs}(g) s) = \\pi(a \\mid s)`.
    The log-std is clamped to ``log_std_bounds`` (elementwise, so still invariant).

    Args:
        group, obs_rep, act_rep, hidden, activation, init_gain: as for :class:`EquivariantCritic`.
        state_dependent_std: log-std from the network (True) or a learned parameter (False).
        log_std_bounds: ``(low, high)`` clamp of the log-std.

    Shapes: ``obs (..., d_obs)`` -> ``(mean (..., d_act), log_std (..., d_act))``.
    """

    def __init__(self, group: Group, obs_rep: Representation, act_rep: Representation,
                 hidden: Sequence[int] = (128, 128), activation: Callable[[], nn.Module] = nn.ReLU,
                 init_gain: float = TORCH_INIT_GAIN, *, state_dependent_std: bool = True,
                 log_std_bounds: tuple[float, float] = (-20.0, 2.0)):
        super().__init__(group, obs_rep, act_rep, "act_rep")
        self.act_rep = act_rep
        if not isinstance(state_dependent_std, bool):
            raise TypeError(
                f"state_dependent_std must be a bool, got {type(state_dependent_std).__name__}"
            )
        low, high = (float(v) for v in log_std_bounds)
        if not low < high:
            raise ValueError(
                f"log_std_bounds must be (low, high) with low < high, got {log_std_bounds!r}"
            )
        self.log_std_bounds = (low, high)
        self.act_size = act_rep.size
        self.state_dependent_std = state_dependent_std
        classes = _orbit_classes(act_rep)
        self.n_std = int(classes.max()) + 1
        self.register_buffer("std_class", classes, persistent=False)
        out_rep = act_rep + reps.trivial(self.group, self.n_std) if state_dependent_std else act_rep
        self._build_mlp(obs_rep, out_rep, hidden, activation, init_gain)
        if state_dependent_std:
            self.log_std_param = None
        else:
            self.log_std_param = nn.Parameter(torch.zeros(self.n_std))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(..., d_obs) -> (mean (..., d_act), log_std (..., d_act))``."""
        _check_input(obs, self.obs_size, "obs", "obs_rep")
        out = self.mlp(obs)
        mean = out[..., : self.act_size]
        if self.state_dependent_std:
            per_class = out[..., self.act_size :]
        else:
            per_class = self.log_std_param.expand(*mean.shape[:-1], self.n_std)
        log_std = per_class.index_select(-1, self.std_class).clamp(*self.log_std_bounds)
        return mean, log_std

    def export(self) -> nn.Sequential:
        """The plain network behind the mean (and, if state-dependent, the per-class log-std).

        Its output is ``d_act`` mean features followed, with ``state_dependent_std=True``, by one
        unclamped log-std per orbit class (:attr:`std_class` maps action coordinates to classes).
        """
        return self.mlp.export()
