"""Frames built from an environment's spec: which observation field a frame turns onto the
x-axis, and which decides the mirror, is the spec's (:attr:`EnvSymmetrySpec.frame
<torchsym.envs.EnvSymmetrySpec>`); the frame itself is a network-side object
(:mod:`torchsym.nn.canonical`), so it is built here and the spec depends on no network.

Example:
    >>> from torchsym.envs import get_spec
    >>> from torchsym.groups import Group
    >>> frame = frame_for(get_spec("Reacher-v5"), Group.o2())
    >>> type(frame).__name__, frame.obs_size
    ('PlanarFrame', 10)
"""

from __future__ import annotations

import math

import torch

from torchsym.envs.specs.spec import EnvSymmetrySpec
from torchsym.groups.group import Group
from torchsym.nn.canonical import FiniteFrame, Frame, PlanarFrame
from torchsym.transforms import rotation_2d

__all__ = ["frame_for"]

_DTYPE = torch.float64


def frame_for(spec, group: Group, generic: bool = False) -> Frame:
    """A canonicalising frame of ``group`` (:mod:`torchsym.nn.canonical`) on the centred
    observation of the environment that ``spec`` (an :class:`~torchsym.envs.EnvSymmetrySpec`)
    describes: :class:`~torchsym.nn.canonical.PlanarFrame` for SO(2) / O(2) (it needs
    ``spec.frame``), :class:`~torchsym.nn.canonical.FiniteFrame` for a finite group.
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
