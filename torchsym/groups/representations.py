"""Finite-dimensional representations of finite groups, as exact stacks of matrices.

A representation :math:`\\rho: G \\to GL(n)` is stored as a ``(|G|, n, n)`` float64 tensor whose
row ``i`` is :math:`\\rho(g_i)` for ``g_i = group.elements[i]``. It is a homomorphism:

.. math:: \\rho(g)\\,\\rho(h) = \\rho(gh) \\quad \\text{for all } g, h \\in G,

which :meth:`Representation.check_homomorphism` verifies over all pairs at once with the Cayley
table. Continuous groups are not supported here: discretize them first
(``group.discretize(n)``).

Example:
    >>> from torchsym.groups import Group, representations as reps
    >>> g = Group.dihedral(4)
    >>> rho = reps.standard(g) + reps.det(g)
    >>> rho.size, reps.regular(g).size
    (3, 8)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from torchsym.groups.group import ContinuousGroupError, Group

__all__ = [
    "Representation",
    "det",
    "direct_sum",
    "from_callable",
    "permutation",
    "regular",
    "standard",
    "tensor_product",
    "trivial",
]

_DTYPE = torch.float64


def require_finite_group(group, name: str = "group", *, needs: str = "representations need a finite group",
                         hint: str = "use {name}.discretize(n) for a finite subgroup") -> Group:
    """``group`` if it is a finite torchsym Group; TypeError / ContinuousGroupError otherwise."""
    if not isinstance(group, Group):
        raise TypeError(f"{name} must be a torchsym Group, got {type(group).__name__}")
    if not group.is_finite:
        raise ContinuousGroupError(f"{name} {group.name} is continuous: {needs}; {hint.format(name=name)}")
    return group




def _as_stack(matrices, order: int, name: str) -> torch.Tensor:
    if isinstance(matrices, torch.Tensor):
        m = matrices.detach().cpu()
        if m.is_complex() or m.dtype == torch.bool:
            raise ValueError(f"{name} must hold real numbers, got dtype {m.dtype}")
    else:
        a = np.asarray(matrices)
        if a.dtype.kind not in "iuf":
            raise ValueError(f"{name} must hold real numbers, got dtype {a.dtype}")
        m = torch.from_numpy(a)
    m = m.to(_DTYPE)
    if m.dim() != 3 or m.shape[0] != order or m.shape[1] != m.shape[2] or m.shape[1] < 1:
        raise ValueError(f"{name} must have shape (|G|={order}, n, n), got {tuple(m.shape)}")
    if not bool(torch.isfinite(m).all()):
        raise ValueError(f"{name} has non-finite entries")
    return m


class Representation:
    """A representation of a finite :class:`Group`.

    Args:
        group: a finite group.
        matrices: ``(|G|, n, n)``, row ``i`` the image of ``group.elements[i]``.
        name: a label for ``repr`` and error messages.
        check: verify the homomorphism property (``ValueError`` if it fails).
        atol: tolerance of that check.

    Example:
        >>> g = Group.cyclic(3)
        >>> rho = Representation(g, g.elements, name="standard")
        >>> rho(1).shape
        torch.Size([2, 2])
    """

    def __init__(
        self, group: Group, matrices, name: str = "rho", *, check: bool = True, atol: float = 1e-8
    ):
        self.group = require_finite_group(group)
        if not isinstance(name, str):
            raise TypeError(f"name must be a str, got {type(name).__name__}")
        self.name = name
        self._matrices = _as_stack(matrices, group.order, "matrices")
        if check:
            self.check_homomorphism(atol)

    @property
    def size(self) -> int:
        """Dimension ``n`` of the representation space."""
        return int(self._matrices.shape[-1])

    @property
    def matrices(self) -> torch.Tensor:
        """``(|G|, n, n)`` float64 (a copy)."""
        return self._matrices.clone()

    @property
    def character(self) -> torch.Tensor:
        """``(|G|,)`` traces :math:`\\chi(g) = \\mathrm{tr}\\,\\rho(g)`."""
        return torch.diagonal(self._matrices, dim1=1, dim2=2).sum(-1)

    def __call__(self, g) -> torch.Tensor:
        """:math:`\\rho(g)` for an element index ``g`` or a ``(d, d)`` group element."""
        if isinstance(g, (int, np.integer)) and not isinstance(g, bool):
            if not 0 <= int(g) < self.group.order:
                raise IndexError(f"element index must be in [0, {self.group.order}), got {g}")
            return self._matrices[int(g)].clone()
        if isinstance(g, (bool, float)):
            raise TypeError(f"g must be an element index or a matrix, got {g!r}")
        return self._matrices[self.group.index_of(g)].clone()

    def check_homomorphism(self, atol: float = 1e-8) -> float:
        """Verify :math:`\\rho(e) = I` and :math:`\\rho(g)\\rho(h) = \\rho(gh)` for all pairs.

        Returns the largest deviation; raises ``ValueError`` naming a failing pair.
        """
        if isinstance(atol, bool) or not isinstance(atol, (int, float)) or not atol > 0:
            raise ValueError(f"atol must be a number > 0, got {atol!r}")
        m, n = self._matrices, self.size
        eye_err = float((m[0] - torch.eye(n, dtype=_DTYPE)).abs().max())
        if eye_err > atol:
            raise ValueError(
                f"{self.name} is not a homomorphism: rho(identity) is not the identity "
                f"(max deviation {eye_err:.3g} > atol={atol:g})"
            )
        table = self.group.cayley_table()
        order = m.shape[0]
        rows = max(1, 4_000_000 // (order * n * n))
        worst = 0.0
        for s in range(0, order, rows):
            lhs = m[s : s + rows, None] @ m[None]
            err = (lhs - m[table[s : s + rows]]).abs().amax((-1, -2))
            k = int(torch.argmax(err))
            i, j = s + k // order, k % order
            e = float(err.flatten()[k])
            if e > atol:
                raise ValueError(
                    f"{self.name} is not a homomorphism: rho(g{i}) rho(g{j}) != rho(g{i} g{j}) = "
                    f"rho(g{int(table[i, j])}) (max deviation {e:.3g} > atol={atol:g})"
                )
            worst = max(worst, e)
        return max(worst, eye_err)

    def __add__(self, other):
        if not isinstance(other, Representation):
            return NotImplemented
        return direct_sum(self, other)

    def __repr__(self) -> str:
        return f"Representation(name={self.name!r}, group={self.group.name!r}, size={self.size})"


# ----------------------------------------------------------------------------- constructors


def standard(group: Group) -> Representation:
    """The defining representation: :math:`\\rho(g) = g` (``d x d``)."""
    group = require_finite_group(group)
    return Representation(group, group.elements, name="standard", check=False)


def trivial(group: Group, n: int = 1) -> Representation:
    """:math:`\\rho(g) = I_n` for every ``g``."""
    group = require_finite_group(group)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    mats = torch.eye(int(n), dtype=_DTYPE).expand(group.order, n, n).clone()
    return Representation(group, mats, name="trivial" if n == 1 else f"trivial^{n}", check=False)


def det(group: Group) -> Representation:
    """The sign representation :math:`\\rho(g) = \\det g \\in \\{\\pm 1\\}` (``1 x 1``)."""
    group = require_finite_group(group)
    signs = torch.sign(torch.linalg.det(group.elements))
    return Representation(group, signs[:, None, None], name="det", check=False)


def _as_perms(perms, order: int) -> torch.Tensor:
    if isinstance(perms, torch.Tensor):
        p = perms.detach().cpu()
        if p.is_floating_point() or p.is_complex() or p.dtype == torch.bool:
            raise TypeError(f"perms must hold integers, got dtype {p.dtype}")
    else:
        a = np.asarray(perms)
        if a.dtype.kind not in "iu":
            raise TypeError(f"perms must hold integers, got dtype {a.dtype}")
        p = torch.from_numpy(a.astype(np.int64))
    p = p.to(torch.long)
    if p.dim() != 2 or p.shape[0] != order or p.shape[1] < 1:
        raise ValueError(f"perms must have shape (|G|={order}, n), got {tuple(p.shape)}")
    n = p.shape[1]
    ok = (torch.sort(p, dim=1).values == torch.arange(n)).all(1)
    if not bool(ok.all()):
        g = int(torch.nonzero(~ok)[0])
        raise ValueError(f"perms[{g}] = {p[g].tolist()} is not a permutation of 0..{n - 1}")
    return p


def permutation(group: Group, perms, name: str = "permutation") -> Representation:
    """Permutation representation: :math:`\\rho(g)\\, e_j = e_{\\pi_g(j)}`.

    Args:
        group: a finite group.
        perms: ``(|G|, n)`` integers, row ``g`` the permutation :math:`\\pi_g` of ``0..n-1``;
            must satisfy :math:`\\pi_g \\circ \\pi_h = \\pi_{gh}`.
    """
    group = require_finite_group(group)
    p = _as_perms(perms, group.order)
    order, n = p.shape
    table = group.cayley_table()
    composed = p[torch.arange(order)[:, None, None], p[None, :, :]]  # [g, h, j] = p[g, p[h, j]]
    bad = (composed != p[table]).any(-1)
    if not bool(p[0].eq(torch.arange(n)).all()):
        raise ValueError(
            f"perms is not a homomorphism: perms[0] (identity) = {p[0].tolist()} is not 0..{n - 1}"
        )
    if bool(bad.any()):
        i, j = (int(v) for v in torch.nonzero(bad)[0])
        raise ValueError(
            f"perms is not a homomorphism: perms[{i}] o perms[{j}] != perms[{int(table[i, j])}] "
            f"(element {i} times element {j})"
        )
    mats = torch.zeros(order, n, n, dtype=_DTYPE)
    mats[torch.arange(order)[:, None], p, torch.arange(n)[None, :]] = 1.0
    return Representation(group, mats, name=name, check=False)


def regular(group: Group) -> Representation:
    """The regular representation :math:`\\rho(g)\\, e_h = e_{gh}` (``|G| x |G|`` permutations)."""
    group = require_finite_group(group)
    return permutation(group, group.cayley_table(), name="regular")


def _same_group(reps, fn: str) -> Group:
    if not reps:
        raise ValueError(f"{fn} needs at least one representation")
    for i, r in enumerate(reps):
        if not isinstance(r, Representation):
            raise TypeError(f"{fn}: argument {i} must be a Representation, got {type(r).__name__}")
    g0 = reps[0].group
    for i, r in enumerate(reps[1:], start=1):
        g = r.group
        if g is g0:
            continue
        if (
            g.dim != g0.dim
            or g.order != g0.order
            or not torch.allclose(g.elements, g0.elements, atol=1e-9)
        ):
            raise ValueError(
                f"{fn}: representation {i} ({r.name}) is of {g!r}, but representation 0 "
                f"({reps[0].name}) is of {g0!r}; they need the same group with the same element order"
            )
    return g0


def direct_sum(*reps: Representation) -> Representation:
    """Block-diagonal :math:`\\rho_1 \\oplus \\rho_2 \\oplus \\dots` (same group required)."""
    group = _same_group(reps, "direct_sum")
    total = sum(r.size for r in reps)
    mats = torch.zeros(group.order, total, total, dtype=_DTYPE)
    at = 0
    for r in reps:
        mats[:, at : at + r.size, at : at + r.size] = r._matrices
        at += r.size
    return Representation(group, mats, name=" + ".join(r.name for r in reps), check=False)


def tensor_product(a: Representation, b: Representation) -> Representation:
    """Kronecker product :math:`(\\rho_a \\otimes \\rho_b)(g) = \\rho_a(g) \\otimes \\rho_b(g)`."""
    group = _same_group((a, b), "tensor_product")
    n = a.size * b.size
    mats = torch.einsum("gij,gkl->gikjl", a._matrices, b._matrices).reshape(group.order, n, n)
    return Representation(group, mats, name=f"({a.name}) x ({b.name})", check=False)


def from_callable(
    group: Group, fn: Callable, name: str | None = None, *, atol: float = 1e-8
) -> Representation:
    """Representation from a function of the group element, ``fn((d, d) matrix) -> (n, n)``.

    The result is checked to be a homomorphism (``ValueError`` naming ``fn`` otherwise).
    """
    group = require_finite_group(group)
    if not callable(fn):
        raise TypeError(f"fn must be callable, got {type(fn).__name__}")
    label = name or getattr(fn, "__name__", repr(fn))
    outs = []
    for i, g in enumerate(group.elements):
        out = fn(g.clone())
        try:
            out = torch.as_tensor(
                np.asarray(out) if not isinstance(out, torch.Tensor) else out.detach().cpu(),
                dtype=_DTYPE,
            )
        except (TypeError, ValueError, RuntimeError) as exc:
            raise ValueError(
                f"fn {label!r} returned a non-numeric value for element {i}: {exc}"
            ) from None
        if out.dim() != 2 or out.shape[0] != out.shape[1] or (outs and out.shape != outs[0].shape):
            expected = "a square matrix" if not outs else f"shape {tuple(outs[0].shape)}"
            raise ValueError(
                f"fn {label!r} must return {expected}, got shape {tuple(out.shape)} for element {i}"
            )
        outs.append(out)
    rep = Representation(group, torch.stack(outs), name=label, check=False)
    try:
        rep.check_homomorphism(atol)
    except ValueError as exc:
        raise ValueError(f"fn {label!r} does not define a representation: {exc}") from None
    return rep
