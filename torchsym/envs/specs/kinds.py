"""The kinds: how a block of observation, action or state components transforms under a
workspace element ``g`` (the table in :mod:`torchsym.envs.specs`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

__all__ = ["Kind", "angle", "component", "custom", "planar_vector", "pseudo_scalar", "pseudo_vector",
           "scalar", "tabulated", "vector"]

_DTYPE = torch.float64


@dataclass(frozen=True)
class Kind:
    """How a block of components transforms under a workspace element.

    Attributes:
        name: a label for tables and errors.
        size: the number of components, or ``None`` for "the workspace dimension ``d``".
        block: ``fn(g) -> (size, size)`` float64 tensor for a ``(d, d)`` element ``g``
            (linear kinds), or ``None`` for a nonlinear kind.
        apply: ``fn(g, values) -> values`` for a nonlinear kind (state only).
    """

    name: str
    size: int | None
    block: Callable | None = None
    apply: Callable | None = None

    @property
    def linear(self) -> bool:
        return self.block is not None

    def size_for(self, dim: int) -> int:
        return dim if self.size is None else self.size


def _check_n(n, name: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"{name} must be an int >= 1, got {n!r}")
    return n


def _det(g: torch.Tensor) -> float:
    return float(torch.sign(torch.linalg.det(g)))


def scalar(n: int = 1) -> Kind:
    """``n`` invariant components: :math:`I_n`."""
    n = _check_n(n)
    return Kind("scalar", n, lambda g: torch.eye(n, dtype=_DTYPE))


def pseudo_scalar(n: int = 1) -> Kind:
    """``n`` components that flip sign under reflections: :math:`\\det(g)\\, I_n`."""
    n = _check_n(n)
    return Kind("pseudo_scalar", n, lambda g: _det(g) * torch.eye(n, dtype=_DTYPE))


def vector() -> Kind:
    """A workspace vector (``d`` components): :math:`g`."""
    return Kind("vector", None, lambda g: g.to(_DTYPE))


def pseudo_vector() -> Kind:
    """An axial vector (``d`` components): :math:`\\det(g)\\, g`."""
    return Kind("pseudo_vector", None, lambda g: _det(g) * g.to(_DTYPE))


def _planar_block(g: torch.Tensor) -> torch.Tensor:
    if g.shape[0] > 2 and (g[:2, 2:].abs().max() > 1e-6 or g[2:, :2].abs().max() > 1e-6):
        raise ValueError("planar_vector needs elements that map the xy plane to itself, got "
                         f"{np.round(g.numpy(), 4).tolist()}")
    return g[:2, :2].to(_DTYPE)


def planar_vector() -> Kind:
    """A vector in the workspace's ``xy`` plane (2 components): the ``xy`` block of :math:`g`."""
    return Kind("planar_vector", 2, _planar_block)


def component(i: int) -> Kind:
    """One coordinate of a workspace vector: :math:`g_{ii}`.

    Valid for elements that map axis ``i`` to itself (``g e_i = \\pm e_i``), such as the cart's
    x under the mirror :math:`x \\to -x`; other elements raise ``ValueError``.
    """
    if isinstance(i, bool) or not isinstance(i, int) or i < 0:
        raise ValueError(f"i must be an int >= 0, got {i!r}")

    def block(g):
        if i >= g.shape[0]:
            raise ValueError(f"component({i}) needs a workspace of dimension > {i}, got {g.shape[0]}")
        row, col = g[i].clone(), g[:, i].clone()
        row[i] = col[i] = 0
        if row.abs().max() > 1e-6 or col.abs().max() > 1e-6:
            raise ValueError(f"component({i}) needs elements that map axis {i} to itself, got "
                             f"{np.round(g.numpy(), 4).tolist()}")
        return g[i : i + 1, i : i + 1].to(_DTYPE)

    return Kind(f"component({i})", 1, block)


def custom(fn: Callable, size: int, name: str | None = None) -> Kind:
    """A user-defined block ``fn(g) -> (size, size)``; checked to be a homomorphism when used."""
    if not callable(fn):
        raise TypeError(f"fn must be callable, got {type(fn).__name__}")
    size = _check_n(size, "size")
    label = name or getattr(fn, "__name__", "custom")

    def block(g):
        out = torch.as_tensor(np.asarray(fn(g.clone())), dtype=_DTYPE)
        if out.shape != (size, size):
            raise ValueError(f"custom kind {label!r} must return shape ({size}, {size}), "
                             f"got {tuple(out.shape)}")
        return out

    return Kind(label, size, block)


def _apply_angle(g: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    g2 = _planar_block(g)
    u = torch.stack([torch.cos(q), torch.sin(q)], -1) @ g2.T
    return torch.atan2(u[..., 1], u[..., 0])


def angle() -> Kind:
    """A direction angle in the ``xy`` plane (state only): :math:`q \\mapsto \\arg(g\\,(\\cos q,
    \\sin q))`. Nonlinear, so it cannot be part of an observation or action representation."""
    return Kind("angle", 1, None, _apply_angle)


def tabulated(elements, blocks, *, offsets=None, name: str = "tabulated") -> Kind:
    """Explicit blocks for the finite set ``elements`` (``(K, d, d)``): ``blocks[k]`` (``(K, n,
    n)``) is the block of ``elements[k]``; what :func:`torchsym.envs.infer_spec` found.

    With ``offsets`` (``(K, n)``) the kind is affine, ``x -> blocks[k] x + offsets[k]``, hence
    nonlinear (state only: a hinge that absorbs a rotation turns by its angle). An element
    that is not one of ``elements`` (to 1e-6) raises ``ValueError``.
    """
    els = torch.as_tensor(np.asarray(elements), dtype=_DTYPE)
    mats = torch.as_tensor(np.asarray(blocks), dtype=_DTYPE)
    if els.ndim != 3 or mats.ndim != 3 or len(els) != len(mats) or mats.shape[1] != mats.shape[2]:
        raise ValueError(f"tabulated kind {name!r}: elements (K, d, d) and blocks (K, n, n) needed, "
                         f"got {tuple(els.shape)} and {tuple(mats.shape)}")
    offs = None if offsets is None else torch.as_tensor(np.asarray(offsets), dtype=_DTYPE)
    if offs is not None and offs.shape != mats.shape[:2]:
        raise ValueError(f"tabulated kind {name!r}: offsets must be {tuple(mats.shape[:2])}, got {tuple(offs.shape)}")

    def index(g: torch.Tensor) -> int:
        g = g.to(_DTYPE)
        if g.shape != els.shape[1:]:
            raise ValueError(f"tabulated kind {name!r} holds {els.shape[1]}-D elements, got shape {tuple(g.shape)}")
        err = (els - g).abs().flatten(1).max(1).values
        k = int(torch.argmin(err))
        if err[k] > 1e-6:
            raise ValueError(f"tabulated kind {name!r} has no block for {np.round(g.numpy(), 4).tolist()}: "
                             f"it holds {len(els)} elements")
        return k

    n = mats.shape[1]
    if offs is None:
        return Kind(name, n, lambda g: mats[index(g)].clone())

    def apply(g, x):
        k = index(g)
        return x @ mats[k].T + offs[k]

    return Kind(name, n, None, apply)
