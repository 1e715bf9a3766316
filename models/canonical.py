"""RL networks made equivariant by a frame (:mod:`torchsym.nn.frames`): any plain network,
evaluated on the canonical observation, with the actions mapped through the frame's element.

* :class:`CanonicalQNetwork` (discrete actions): :math:`Q(s)_i = f(z(s))_{\\pi_{g(s)}(i)}`.
* :class:`CanonicalCritic` (continuous actions): :math:`Q(s, a) = f(z(s), \\rho_{act}(g(s)) a)`.
* :class:`CanonicalActor` (Gaussian policy): mean :math:`\\rho_{act}(g(s))^T \\mu(z(s))`, log-std
  permuted alike (the action representation must be a signed permutation, as the tanh squash
  of SAC needs anyway).

Each costs one forward of its plain network plus the frame (a dozen small tensor operations;
pass the :class:`~torchsym.nn.frames.Canonical` of ``frame.canonical(obs)`` instead of
``obs`` to share it between networks), and is exactly invariant / equivariant for every element the frame canonicalises, including the
continuous rotations of :class:`~torchsym.nn.frames.PlanarFrame`.

:func:`frame_for` builds the frame of a group on an environment's observation from its spec:
which field the frame turns onto the x-axis, and which decides the mirror, is the spec's
(:attr:`EnvSymmetrySpec.frame <torchsym.envs.EnvSymmetrySpec>`); the frame is a network-side
object, so it is built here and the spec depends on no network.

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

import math
from collections.abc import Callable

import torch
from torch import nn

from torchsym.envs.specs.spec import EnvSymmetrySpec
from torchsym.groups.group import Group
from torchsym.nn.frames import Canonical, FiniteFrame, Frame, PlanarFrame
from torchsym.transforms import rotation_2d

__all__ = ["CanonicalActor", "CanonicalCritic", "CanonicalQNetwork", "frame_for"]

_DTYPE = torch.float64


def _check(frame, net, discrete: bool):
    if not isinstance(frame, Frame):
        raise TypeError(f"frame must be a torchsym.nn.frames.Frame, got {type(frame).__name__}")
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


# ----------------------------------------------------------------------------- frames of a spec


def frame_for(spec, group: Group, generic: bool = False) -> Frame:
    """A canonicalising frame of ``group`` (:mod:`torchsym.nn.frames`) on the centred
    observation of the environment that ``spec`` (an :class:`~torchsym.envs.EnvSymmetrySpec`)
    describes: :class:`~torchsym.nn.frames.PlanarFrame` for SO(2) / O(2) (it needs
    ``spec.frame``), :class:`~torchsym.nn.frames.FiniteFrame` for a finite group.
    ``generic=True``: ignore ``spec.frame``, a choice made without knowledge of the task: for
    a finite group a seeded random direction over the whole observation; for SO(2) / O(2) a
    seeded random equivariant map onto a planar vector as the reference (a random ``(2, n)``
    matrix averaged over eight rotations and, for O(2), their mirrors: ``mean_g g^T A rho(g)``,
    exact, as no component turns faster than the angle) and, with the mirror, a seeded random
    vector that the mirror across the reference axis negates as the handedness."""
    if not isinstance(spec, EnvSymmetrySpec):
        raise TypeError(f"spec must be an EnvSymmetrySpec (torchsym.envs.get_spec), got {type(spec).__name__}")
    if not isinstance(group, Group):
        raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
    if group.dim != spec.dim:
        raise ValueError(f"group {group.name} acts in {group.dim}-D, but the {spec.env_id} "
                         f"workspace is {spec.dim}-D")
    if not group.is_finite:
        if group.dim != 2:
            raise ValueError(f"a frame of the continuous 3-D group {group.name} is not supported; "
                             "discretize it first (group.discretize(n)) for a finite frame")
        if spec.discrete:
            raise ValueError(f"{spec.env_id} has Discrete actions: a continuous group cannot "
                             "permute them; discretize the group first")
        mirror = group.name == "O(2)"
        if generic:
            reference, hand = _generic_planar_frame(spec, mirror)
        else:
            if not spec.frame:
                raise ValueError(f"{spec.env_id} spec names no frame field: a planar frame needs "
                                 "the vector it turns onto the x-axis (EnvSymmetrySpec.frame)")
            ref = spec.obs_field(spec.frame[0])
            if ref.kind.name not in ("vector", "planar_vector"):
                raise ValueError(f"{spec.env_id} spec: frame field {ref.name!r} must be a vector, "
                                 f"got {ref.kind.name}")
            reference, hand = ref.indices[:2], None
            if mirror:
                if len(spec.frame) < 2:
                    raise ValueError(f"{spec.env_id} spec: O(2) needs a second frame field, whose "
                                     "component across the reference axis picks the mirror")
                hand = spec.obs_field(spec.frame[1]).indices[1]
        return PlanarFrame(spec.element_matrix, spec.obs_size, reference,
                           lambda g: spec.element_matrix(g, "action"), spec.act_size,
                           mirror=mirror, handedness=hand)
    obs_rep, act_rep = spec.representations(group)
    direction = None
    if spec.frame and not generic:  # a generic direction within the frame field (seeded): no two elements tie
        idx = list(spec.obs_field(spec.frame[0]).indices)
        w = torch.randn(len(idx), generator=torch.Generator().manual_seed(0), dtype=_DTYPE)
        direction = torch.zeros(spec.obs_size, dtype=_DTYPE)
        direction[idx] = w.abs() if len(idx) == 1 else w
    if spec.discrete:
        perms = act_rep.matrices.argmax(1)  # column i holds action i's image
        return FiniteFrame(obs_rep.matrices, act_permutations=perms, direction=direction)
    return FiniteFrame(obs_rep.matrices, act_matrices=act_rep.matrices, direction=direction)


def _generic_planar_frame(spec, mirror: bool):
    """:func:`frame_for`'s task-agnostic planar reference map and handedness vector (seeded)."""
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(2, spec.obs_size, generator=gen, dtype=_DTYPE)
    mirror_x = torch.diag(torch.tensor([1.0, -1.0], dtype=_DTYPE))
    elements = []
    for r in rotation_2d(torch.arange(8, dtype=_DTYPE) * (2 * math.pi / 8), dtype=_DTYPE):
        elements += [r, r @ mirror_x] if mirror else [r]  # with the mirror, equivariant under it too
    ref = sum(g.T @ a @ spec.element_matrix(g) for g in elements) / len(elements)
    if not mirror:
        return ref, None
    flip = spec.element_matrix(mirror_x)
    w = torch.randn(spec.obs_size, generator=gen, dtype=_DTYPE)
    return ref, (w - flip.T @ w) / 2
