"""Equivariance by canonicalisation: a plain network on one representative of each orbit.

A *frame* picks for every input :math:`s` a group element :math:`g(s)` with
:math:`g(h \\cdot s) = g(s)\\, h^{-1}`. Then :math:`z(s) = g(s) \\cdot s` is invariant, and any
network :math:`f` gives, exactly and at the cost of one plain forward pass,

.. math::
    Q(s, a) = f\\big(z(s),\\ \\rho_{act}(g(s))\\, a\\big) \\quad\\text{(invariant)}, \\qquad
    \\mu(s) = \\rho_{act}(g(s))^{-1} f(z(s)) \\quad\\text{(equivariant)}

(Kaba et al. 2023, "Equivariance with learned canonicalization functions", with a fixed frame).
Unlike weight sharing this works for a continuous group as well as for a finite one:

* :class:`PlanarFrame` (SO(2), O(2)): rotate a reference 2-vector of the input onto the
  :math:`+x` axis; with reflections, also mirror across that axis where a chosen *odd* component
  (one the mirror negates) would be negative. The rotation part is smooth wherever the reference
  is non-zero (Reacher's first link direction is a unit vector); the mirror choice switches on a
  hyperplane.
* :class:`FiniteFrame` (any finite group): :math:`g(s) = \\arg\\max_g \\langle w, \\rho(g) s\\rangle`
  for a fixed generic :math:`w` (D1: the sign of one odd component).

Frames take plain matrices (how the group acts on the input and on the actions), so they know
nothing of environments; :func:`torchsym.models.frame_for` builds one from an
environment's spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["Canonical", "Frame", "FiniteFrame", "PlanarFrame", "rotation_harmonics"]

_DTYPE = torch.float64
_CHECK_ANGLES = (0.7, 2.3, -1.9)  # generic angles at which a derived formula is checked
_ATOL = 1e-8


def _planar_rotation(theta: float) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=_DTYPE)


def _matrix(fn: Callable, g: torch.Tensor, size: int, name: str) -> torch.Tensor:
    out = torch.as_tensor(fn(g), dtype=_DTYPE)
    if out.shape != (size, size):
        raise ValueError(f"{name} must map a (2, 2) element to a ({size}, {size}) matrix, got shape "
                         f"{tuple(out.shape)}")
    return out


def rotation_harmonics(rho: Callable[[torch.Tensor], torch.Tensor], size: int, name: str = "rho") -> torch.Tensor:
    """``(3, n, n)`` matrices ``(P, C, S)`` with ``rho(R_theta) = P + cos(theta) C + sin(theta) S``.

    Every representation built from scalars, pseudo-scalars and planar vectors has this form (its
    irreducible parts have frequency 0 or 1); it is derived from ``theta = 0, pi/2, pi`` and
    checked at other angles (``ValueError`` when ``rho`` has higher frequencies).
    """
    r0, r1, r2 = (_matrix(rho, _planar_rotation(t), size, name) for t in (0.0, math.pi / 2, math.pi))
    p, c = (r0 + r2) / 2, (r0 - r2) / 2
    s = r1 - p
    for t in _CHECK_ANGLES:
        want = _matrix(rho, _planar_rotation(t), size, name)
        if (p + math.cos(t) * c + math.sin(t) * s - want).abs().max() > 1e-6:
            raise ValueError(f"{name} is not of the form P + cos(theta) C + sin(theta) S (a component "
                             "turns at a multiple of the rotation angle): a planar frame cannot "
                             "canonicalise it")
    return torch.stack([p, c, s])


class Canonical(NamedTuple):
    """What a frame gives for a batch of observations: the canonical observations ``z`` and the
    action transform of each one's frame element (see :meth:`Frame.canonical`). The canonical
    networks take it in place of the observations, so that one batch is canonicalised once for
    every network that reads it."""

    z: torch.Tensor
    act: torch.Tensor

    def rows(self, index) -> Canonical:
        """The same rows of both (a slice or an index tensor on the batch dimension)."""
        return Canonical(self.z[index], self.act[index])


class Frame(nn.Module):
    """A frame on inputs of size ``obs_size`` (see the module docstring); subclasses define
    :meth:`elements`. ``act_size``: the size of a continuous action (``None`` when the actions
    are discrete and permuted: ``act_permutation`` of :meth:`canonical`'s result instead)."""

    obs_size: int
    act_size: int | None

    def canonical(self, obs: torch.Tensor) -> Canonical:
        """``(..., obs_size) -> (z, act)``: the canonical input ``z = rho_obs(g(s)) s`` and the
        action transform of ``g(s)``, ``(..., act_size, act_size)`` (continuous actions) or an
        ``(..., n_actions)`` index tensor (discrete: the canonical network's action
        ``act[..., i]`` is the world's action ``i``)."""
        raise NotImplementedError

    def forward(self, obs: torch.Tensor):
        return self.canonical(obs)

    @staticmethod
    def to_canonical(act_transform: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """A world action ``(..., act_size)`` in the canonical frame: ``rho_act(g(s)) a``."""
        return (act_transform @ action.unsqueeze(-1)).squeeze(-1)

    @staticmethod
    def to_world(act_transform: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """A canonical action ``(..., act_size)`` back in the world: ``rho_act(g(s))^T a``
        (the action representations are orthogonal)."""
        return (action.unsqueeze(-2) @ act_transform).squeeze(-2)

    @staticmethod
    def q_to_world(act_index: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """The canonical network's ``(..., n_actions)`` Q-values as the world's."""
        return torch.gather(q, -1, act_index)


def _check_sizes(obs_size, act_size):
    for name, value in (("obs_size", obs_size), ("act_size", act_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")


class PlanarFrame(Frame):
    """The frame of a planar rotation group (SO(2); O(2) with ``mirror=True``).

    Args:
        obs_matrix: ``g (2, 2) -> rho_obs(g) (obs_size, obs_size)`` for any element of O(2)
            (on observations already centred at the symmetry origin).
        obs_size: observation length.
        reference: two component indices ``(i, j)`` of the observation that transform as a planar
            vector: the frame rotates them onto the ``+x`` axis. Or a ``(2, obs_size)`` matrix
            ``W`` whose rows give such a vector as a linear function of the observation
            (``W rho_obs(R) = R W`` for every rotation ``R``), e.g. a combination of vector fields.
        act_matrix: ``g -> rho_act(g)`` on the (Box) actions; discrete actions would need a
            continuous group of permutations: not supported.
        act_size: action length.
        mirror: canonicalise reflections too (the group is O(2)).
        handedness: with ``mirror``, an observation index whose component the mirror across
            the reference axis negates; the frame mirrors where it would be negative. Or an
            ``(obs_size,)`` vector ``w`` that the mirror negates: the frame mirrors where
            ``<w, z>`` would be negative.

    ``ValueError`` when ``reference`` does not turn as a vector, ``handedness`` is not odd under
    the mirror, the mirror across the reference axis does not act by a sign per component, or
    the representations have components turning faster than the angle.
    """

    def __init__(self, obs_matrix: Callable, obs_size: int, reference, act_matrix: Callable,
                 act_size: int, *, mirror: bool = False, handedness=None):
        super().__init__()
        _check_sizes(obs_size, act_size)
        if not callable(obs_matrix) or not callable(act_matrix):
            raise TypeError("obs_matrix and act_matrix must be callables g -> matrix (continuous actions)")
        # the reference as the map W from observations to the planar vector (two rows of the
        # identity for two indices, which the frame then reads directly)
        if isinstance(reference, torch.Tensor):
            ref, ref_map = None, reference.detach().to(_DTYPE).cpu()
            if ref_map.shape != (2, obs_size) or not bool(torch.isfinite(ref_map).all()):
                raise ValueError(f"reference as a matrix must be a finite (2, {obs_size}) tensor, got shape "
                                 f"{tuple(ref_map.shape)}")
            label = "reference map"
        else:
            ref = tuple(reference) if isinstance(reference, (tuple, list)) else None
            if ref is None or len(ref) != 2 or not all(isinstance(i, int) and 0 <= i < obs_size for i in ref) \
                    or ref[0] == ref[1]:
                raise ValueError(f"reference must be two distinct observation indices in [0, {obs_size}) or a "
                                 f"(2, {obs_size}) tensor, got {reference!r}")
            ref_map, label = torch.eye(obs_size, dtype=_DTYPE)[list(ref)], f"reference {ref}"
        self.obs_size, self.act_size, self.reference, self.mirror = obs_size, act_size, ref, bool(mirror)
        self.register_buffer("reference_map", None if ref is not None else ref_map.float())
        obs_h = rotation_harmonics(obs_matrix, obs_size, "obs_matrix")
        act_h = rotation_harmonics(act_matrix, act_size, "act_matrix")
        # the reference must turn as a planar vector: W rho(R) = R W
        for t in _CHECK_ANGLES:
            rot = _matrix(obs_matrix, _planar_rotation(t), obs_size, "obs_matrix")
            if (ref_map @ rot - _planar_rotation(t) @ ref_map).abs().max() > 1e-6:
                raise ValueError(f"{label} does not transform as a planar vector under rotations")
        # rho(R_-phi) = P + cos(phi) C - sin(phi) S: the sign of S folded in, so that the frame
        # multiplies by (1, cos, sin) of the reference's own angle phi
        flip_s = torch.tensor([1.0, 1.0, -1.0], dtype=_DTYPE)[:, None, None]
        obs_h, act_h = obs_h * flip_s, act_h * flip_s
        self.register_buffer("obs_harmonics", obs_h.reshape(3 * obs_size, obs_size).T.contiguous().float())
        self.register_buffer("act_harmonics", act_h.reshape(3, act_size * act_size).float())
        if self.mirror:
            flip = torch.diag(torch.tensor([1.0, -1.0], dtype=_DTYPE))
            obs_m = _matrix(obs_matrix, flip, obs_size, "obs_matrix")
            act_m = _matrix(act_matrix, flip, act_size, "act_matrix")
            if isinstance(handedness, torch.Tensor):
                odd = handedness.detach().to(_DTYPE).cpu()
                if odd.shape != (obs_size,) or not bool(torch.isfinite(odd).all()) or not bool(odd.any()):
                    raise ValueError(f"handedness as a vector must be a finite non-zero ({obs_size},) tensor, "
                                     f"got shape {tuple(odd.shape)}")
                what, index = "the handedness vector", None
            else:
                if not isinstance(handedness, int) or isinstance(handedness, bool) or not 0 <= handedness < obs_size:
                    raise ValueError(f"handedness must be an observation index in [0, {obs_size}) or an "
                                     f"({obs_size},) tensor with mirror=True, got {handedness!r}")
                odd = torch.zeros(obs_size, dtype=_DTYPE)
                odd[handedness] = 1.0
                what, index = f"handedness {handedness}", handedness
            if (obs_m.T @ odd + odd).abs().max() > 1e-6:
                raise ValueError(f"{what}: the mirror across the reference axis does not negate it")
            if (ref_map @ obs_m - flip @ ref_map).abs().max() > 1e-6:
                raise ValueError(f"{label} does not transform as a vector under the mirror (a "
                                 "pseudo-vector cannot orient a mirror)")
            for name, m in (("obs_matrix", obs_m), ("act_matrix", act_m)):
                if (m - torch.diag(torch.diagonal(m))).abs().max() > 1e-9:
                    raise ValueError(f"{name} of the mirror across the reference axis must be diagonal "
                                     "(components that it keeps or negates), got "
                                     f"{[[round(v, 4) for v in row] for row in m.tolist()]}")
            self.handedness = index
            self.register_buffer("handedness_vector", None if index is not None else odd.float())
            self.register_buffer("obs_mirror", torch.diagonal(obs_m).float())
            self.register_buffer("act_mirror", torch.diagonal(act_m).float())  # rows of act
        elif handedness is not None:
            raise ValueError("handedness needs mirror=True")

    def canonical(self, obs: torch.Tensor) -> Canonical:
        # about fifteen tensor operations: each agent step and update canonicalises a batch once
        lead = obs.shape[:-1]
        obs = obs.to(self.obs_harmonics.dtype).reshape(-1, self.obs_size)  # 2-D: no vector paths
        # (1, cos, sin) of the reference's angle; a zero reference gives (1, 0, 0), the average
        # over the rotations (P s and P_act: still exactly invariant and equivariant there)
        ref = obs[..., self.reference] if self.reference is not None else obs @ self.reference_map.T
        trig = F.pad(F.normalize(ref, dim=-1, eps=1e-30), (1, 0), value=1.0)
        z = (trig.unsqueeze(-2) @ (obs @ self.obs_harmonics).unflatten(-1, (3, self.obs_size))).squeeze(-2)
        act = (trig @ self.act_harmonics).unflatten(-1, (self.act_size, self.act_size))
        if self.mirror:  # the mirror's matrices are diagonal (checked): a sign per component
            side = z[..., self.handedness] if self.handedness is not None else z @ self.handedness_vector
            flip = (side < 0).unsqueeze(-1)
            z = z * torch.where(flip, self.obs_mirror, 1.0)
            act = act * torch.where(flip, self.act_mirror, 1.0).unsqueeze(-1)
        return Canonical(z.view(*lead, self.obs_size), act.view(*lead, self.act_size, self.act_size))


class FiniteFrame(Frame):
    """The frame ``g(s) = argmax_g <w, rho_obs(g) s>`` of a finite group.

    Args:
        obs_matrices: ``(|G|, n, n)``: ``rho_obs`` of every element.
        act_matrices: ``(|G|, m, m)`` for continuous actions, or ``None``.
        act_permutations: ``(|G|, k)`` long for ``k`` discrete actions: element ``g`` maps action
            ``i`` to ``act_permutations[g, i]``; or ``None``.
        direction: ``(n,)`` the vector ``w`` (default: a seeded random unit vector). It should
            have no component the group fixes, or ties make the frame ill-defined there.
    """

    def __init__(self, obs_matrices: torch.Tensor, act_matrices: torch.Tensor | None = None,
                 act_permutations: torch.Tensor | None = None, direction: torch.Tensor | None = None):
        super().__init__()
        obs_m = torch.as_tensor(obs_matrices, dtype=_DTYPE)
        if obs_m.dim() != 3 or obs_m.shape[1] != obs_m.shape[2]:
            raise ValueError(f"obs_matrices must be (|G|, n, n), got shape {tuple(obs_m.shape)}")
        if (act_matrices is None) == (act_permutations is None):
            raise ValueError("give exactly one of act_matrices (continuous) and act_permutations (discrete)")
        order, n = obs_m.shape[:2]
        if direction is None:
            direction = torch.randn(n, generator=torch.Generator().manual_seed(0), dtype=_DTYPE)
        w = torch.as_tensor(direction, dtype=_DTYPE).reshape(-1)
        if w.shape != (n,) or not bool(torch.isfinite(w).all()) or float(w.norm()) == 0:
            raise ValueError(f"direction must be a finite non-zero ({n},) vector, got {direction!r}")
        self.obs_size = n
        # scores[g] = <w, rho(g) s> = (rho(g)^T w) . s
        self.register_buffer("scores", torch.einsum("gij,i->gj", obs_m, w).T.contiguous().float())
        self.register_buffer("obs_matrices", obs_m.float())
        if act_matrices is not None:
            act_m = torch.as_tensor(act_matrices, dtype=_DTYPE)
            if act_m.dim() != 3 or act_m.shape[0] != order or act_m.shape[1] != act_m.shape[2]:
                raise ValueError(f"act_matrices must be ({order}, m, m), got shape {tuple(act_m.shape)}")
            self.act_size = int(act_m.shape[1])
            self.register_buffer("act_matrices", act_m.float())
            self.act_index = None
        else:
            perm = torch.as_tensor(act_permutations).long()
            if perm.dim() != 2 or perm.shape[0] != order:
                raise ValueError(f"act_permutations must be ({order}, k), got shape {tuple(perm.shape)}")
            k = perm.shape[1]
            if not bool((perm.sort(1).values == torch.arange(k)).all()):
                raise ValueError("act_permutations must hold a permutation of range(k) per element")
            self.act_size = None
            self.act_matrices = None
            self.register_buffer("act_index", perm)

    def canonical(self, obs: torch.Tensor):
        obs = obs.to(self.scores.dtype)
        g = (obs @ self.scores).argmax(-1)  # (...,)
        z = (self.obs_matrices[g] @ obs.unsqueeze(-1)).squeeze(-1)
        # discrete: Q_world(s)[i] = Q_canonical(z)[perm_g(i)]
        act = self.act_matrices[g] if self.act_index is None else self.act_index[g]
        return Canonical(z, act)
