"""Orthonormal bases of equivariant linear maps between representations of a finite group.

The space of intertwiners of :math:`\\rho_{in}: G \\to GL(n_{in})` and
:math:`\\rho_{out}: G \\to GL(n_{out})` is

.. math:: \\mathrm{Hom}_G = \\{ W \\in \\mathbb{R}^{n_{out} \\times n_{in}} :
          \\rho_{out}(g)\\, W = W\\, \\rho_{in}(g) \\ \\forall g \\in G \\},

and it suffices to impose the condition on a generating set. Its dimension is the character
inner product :math:`\\frac{1}{|G|} \\sum_g \\chi_{in}(g)\\, \\chi_{out}(g)` (real representations).

Three exact solvers, picked by :func:`equivariant_basis` (``method="auto"``):

* ``"orbits"`` — both representations permute coordinates: the orbits of :math:`G` on the index
  pairs ``(a, b)`` give a sparse basis (one normalised indicator matrix per orbit), no solve.
* ``"nullspace"`` — the nullspace of the stacked generator constraint (row-major ``vec``)

  .. math:: K = \\begin{bmatrix} \\rho_{out}(g_1) \\otimes I - I \\otimes \\rho_{in}(g_1)^T \\\\
            \\vdots \\end{bmatrix}, \\qquad \\mathrm{Hom}_G = \\ker K,

  from the eigenvectors of :math:`K^T K` with zero eigenvalue. :math:`O(N^3)`, ``N = n_out n_in``.
* ``"reynolds"`` — for large ``N``: the image of the Reynolds projector
  :math:`P(X) = \\frac{1}{|G|}\\sum_g \\rho_{out}(g)^{-1} X \\rho_{in}(g)` (note the inverse) on
  ``k + 8`` seeded Gaussian probes, orthonormalised by an SVD and checked against ``K``.

Copies: :math:`\\mathrm{Hom}_G(\\beta_{in}^{\\oplus m_{in}}, \\beta_{out}^{\\oplus m_{out}}) =
\\mathbb{R}^{m_{out} \\times m_{in}} \\otimes \\mathrm{Hom}_G(\\beta_{in}, \\beta_{out})`, so one
block solve serves any number of copies (:func:`equivariant_basis_blocks`; the layers in
:mod:`torchsym.nn.linear` never materialise the tiled basis).

Bases are cached in memory (never on disk), keyed by the generator images of both
representations; :func:`clear_basis_cache` empties the cache.
"""

from __future__ import annotations

from collections import OrderedDict

import torch

from torchsym.groups.group import ContinuousGroupError, Group
from torchsym.groups.representations import Representation

__all__ = [
    "clear_basis_cache",
    "equivariant_basis",
    "equivariant_basis_blocks",
    "hom_dimension",
    "invariant_basis",
]

_DTYPE = torch.float64
_CACHE_SIZE = 256
_CACHE: OrderedDict[tuple, torch.Tensor] = OrderedDict()
_GEN_CACHE: dict[int, tuple[Group, list[int]]] = {}
_OTHER_CACHES: list[dict] = []  # caches of modules built on this one (spectral.py), cleared alike
_METHODS = ("auto", "orbits", "nullspace", "reynolds")


# ----------------------------------------------------------------------------- validation


def _check_rep(rep, name: str) -> Representation:
    if not isinstance(rep, Representation):
        raise TypeError(f"{name} must be a torchsym Representation, got {type(rep).__name__}")
    return rep


def same_group(a: Group, b: Group) -> bool:
    """Whether two finite groups hold the same elements in the same order."""
    if a is b:
        return True
    return (
        a.dim == b.dim
        and a.is_finite
        and b.is_finite
        and a.order == b.order
        and torch.allclose(a.elements, b.elements, atol=1e-9)
    )


def _check_pair(rep_in, rep_out) -> Group:
    rep_in, rep_out = _check_rep(rep_in, "rep_in"), _check_rep(rep_out, "rep_out")
    if not same_group(rep_in.group, rep_out.group):
        raise ValueError(
            f"rep_out ({rep_out.name}) is a representation of {rep_out.group!r}, but rep_in "
            f"({rep_in.name}) is of {rep_in.group!r}; both need the same group"
        )
    return rep_in.group


def generator_indices(group: Group) -> list[int]:
    """Indices in ``group.elements`` of ``group.generators`` (cached per group object)."""
    hit = _GEN_CACHE.get(id(group))
    if hit is not None and hit[0] is group:
        return hit[1]
    if not group.is_finite:
        raise ContinuousGroupError(
            f"group {group.name} is continuous: equivariant bases need a finite group; "
            f"use group.discretize(n)"
        )
    idx = [group.index_of(g) for g in group.generators]
    if len(_GEN_CACHE) > 64:
        _GEN_CACHE.clear()
    _GEN_CACHE[id(group)] = (group, idx)
    return idx


def rep_key(rep: Representation) -> tuple:
    """Hashable, id-free key of a representation: the bytes of its rounded generator images.

    Two representations with the same key have the same equivariant bases."""
    idx = generator_indices(rep.group)
    m = rep.matrices[idx] if idx else torch.zeros(0, rep.size, rep.size, dtype=_DTYPE)
    m = torch.round(m, decimals=9) + 0.0  # + 0.0 turns -0.0 into 0.0
    return (rep.size, len(idx), m.numpy().tobytes())


# ----------------------------------------------------------------------------- solvers


def hom_dimension(rep_in: Representation, rep_out: Representation) -> int:
    """:math:`\\dim \\mathrm{Hom}_G(\\rho_{in}, \\rho_{out}) = \\frac{1}{|G|}\\sum_g
    \\chi_{in}(g)\\chi_{out}(g)`, rounded (real representations)."""
    group = _check_pair(rep_in, rep_out)
    return int(round(float((rep_in.character * rep_out.character).sum()) / group.order))


def _permutations(rep: Representation) -> torch.Tensor | None:
    """``(|G|, n)`` long with ``rho(g) e_j = e_{p[g, j]}`` if ``rep`` permutes coordinates."""
    m = rep.matrices
    if not bool(((m == 0) | (m == 1)).all()) or not bool((m.sum(1) == 1).all()):
        return None
    return m.argmax(1)


def _orbit_basis(p_in: torch.Tensor, p_out: torch.Tensor) -> torch.Tensor:
    """One normalised indicator matrix per orbit of G on the pairs (a, b), ``(k, n_out, n_in)``."""
    n_out, n_in = p_out.shape[1], p_in.shape[1]
    pairs = p_out[:, :, None] * n_in + p_in[:, None, :]  # (|G|, n_out, n_in): image of (a, b)
    label = pairs.reshape(pairs.shape[0], -1).amin(0)  # smallest pair in the orbit
    _, orbit = torch.unique(label, return_inverse=True)
    k = int(orbit.max()) + 1
    basis = torch.zeros(k, n_out * n_in, dtype=_DTYPE)
    basis[orbit, torch.arange(n_out * n_in)] = 1.0
    basis /= basis.sum(1, keepdim=True).sqrt()
    return basis.reshape(k, n_out, n_in)


def _constraint(a_out: torch.Tensor, b_in: torch.Tensor) -> torch.Tensor:
    """Stacked ``rho_out(g) (x) I - I (x) rho_in(g)^T`` over generators (row-major vec)."""
    n_out, n_in = a_out.shape[-1], b_in.shape[-1]
    i_out, i_in = torch.eye(n_out, dtype=_DTYPE), torch.eye(n_in, dtype=_DTYPE)
    rows = [
        torch.kron(a, i_in) - torch.kron(i_out, b.T.contiguous()) for a, b in zip(a_out, b_in)
    ]
    return torch.cat(rows)


def _nullspace_basis(a_out: torch.Tensor, b_in: torch.Tensor) -> torch.Tensor:
    n_out, n_in = a_out.shape[-1], b_in.shape[-1]
    if a_out.shape[0] == 0:  # trivial group: every matrix
        return torch.eye(n_out * n_in, dtype=_DTYPE).reshape(-1, n_out, n_in)
    k = _constraint(a_out, b_in)
    gram = k.T @ k
    evals, evecs = torch.linalg.eigh(gram)
    tol = 1e-9 * max(1.0, float(evals[-1]))
    null = evecs[:, evals <= tol]
    return null.T.reshape(-1, n_out, n_in).contiguous()


def _reynolds_basis(rep_in: Representation, rep_out: Representation, dim: int) -> torch.Tensor:
    n_out, n_in = rep_out.size, rep_in.size
    if dim == 0:
        return torch.zeros(0, n_out, n_in, dtype=_DTYPE)
    group = rep_in.group
    inv_out = rep_out.matrices[group.inverses]  # rho_out(g)^-1 = rho_out(g^-1)
    m_in = rep_in.matrices
    gen = torch.Generator().manual_seed(0)
    probes = torch.randn(dim + 8, n_out, n_in, generator=gen, dtype=_DTYPE)
    out = torch.zeros_like(probes)
    step = max(1, 2_000_000 // max(1, probes.numel()))
    for s in range(0, group.order, step):
        a, b = inv_out[s : s + step, None], m_in[s : s + step, None]
        out += (a @ probes[None] @ b).sum(0)
    out /= group.order
    _, sv, vh = torch.linalg.svd(out.reshape(out.shape[0], -1), full_matrices=False)
    if float(sv[dim - 1]) < 1e-6 * float(sv[0]) or (
        sv.numel() > dim and float(sv[dim]) > 1e-8 * float(sv[0])
    ):
        raise RuntimeError(
            f"Reynolds projection of {rep_in.name} -> {rep_out.name} does not have the rank "
            f"{dim} the characters predict (are both homomorphisms?)"
        )
    return vh[:dim].reshape(dim, n_out, n_in).contiguous()


def _solve(rep_in: Representation, rep_out: Representation, method: str) -> torch.Tensor:
    group = rep_in.group
    idx = generator_indices(group)
    p_in, p_out = _permutations(rep_in), _permutations(rep_out)
    if method == "auto":
        n = rep_out.size * rep_in.size
        dim = hom_dimension(rep_in, rep_out)
        cost_null = 4.0 * max(1, len(idx)) * n**3
        cost_rey = 2.0 * group.order * (dim + 8) * n * (rep_in.size + rep_out.size)
        if p_in is not None and p_out is not None:
            method = "orbits"
        else:
            method = "nullspace" if cost_null <= cost_rey else "reynolds"
    if method == "orbits":
        if p_in is None or p_out is None:
            raise ValueError("method='orbits' needs two permutation representations")
        return _orbit_basis(p_in, p_out)
    if method == "nullspace":
        return _nullspace_basis(rep_out.matrices[idx], rep_in.matrices[idx])
    return _reynolds_basis(rep_in, rep_out, hom_dimension(rep_in, rep_out))


# ----------------------------------------------------------------------------- public


def equivariant_basis(
    rep_in: Representation, rep_out: Representation, method: str = "auto"
) -> torch.Tensor:
    """Orthonormal basis of :math:`\\{W : \\rho_{out}(g) W = W \\rho_{in}(g)\\ \\forall g\\}`.

    Args:
        rep_in: representation of the input space (size ``n_in``).
        rep_out: representation of the output space (size ``n_out``), same group.
        method: ``"auto"`` (default), ``"orbits"``, ``"nullspace"`` or ``"reynolds"`` (see the
            module docstring); all give the same subspace.

    Returns:
        ``(k, n_out, n_in)`` float64, orthonormal in the Frobenius inner product,
        ``k = dim Hom_G(rho_in, rho_out)``. A copy of the cached tensor.

    Example:
        >>> from torchsym.groups import Group, representations as reps
        >>> g = Group.dihedral(4)
        >>> equivariant_basis(reps.regular(g), reps.regular(g)).shape
        torch.Size([8, 8, 8])
        >>> equivariant_basis(reps.standard(g), reps.trivial(g)).shape[0]
        0
    """
    _check_pair(rep_in, rep_out)
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    key = (rep_key(rep_in), rep_key(rep_out), method)
    basis = _CACHE.get(key)
    if basis is None:
        basis = _solve(rep_in, rep_out, method)
        _CACHE[key] = basis
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return basis.clone()


def invariant_basis(rep: Representation) -> torch.Tensor:
    """Orthonormal basis of the fixed vectors :math:`\\{v : \\rho(g) v = v\\}`, ``(k, n)``."""
    rep = _check_rep(rep, "rep")
    from torchsym.groups.representations import trivial

    return equivariant_basis(trivial(rep.group), rep)[..., 0]


def equivariant_basis_blocks(
    block_in: Representation, m_in: int, block_out: Representation, m_out: int
) -> torch.Tensor:
    """Basis of maps from ``m_in`` copies of ``block_in`` to ``m_out`` copies of ``block_out``.

    One block solve, tiled: element ``(o, i, k)`` is :math:`E_{oi} \\otimes B_k`, the block basis
    :math:`B_k` placed at block row ``o``, block column ``i``.

    Returns:
        ``(m_out * m_in * k, m_out * b_out, m_in * b_in)`` float64, orthonormal. It has
        ``(m_out m_in)^2 k\\, b_out b_in`` entries: for many copies use the block basis
        (:func:`equivariant_basis`) with coefficients, as :class:`~torchsym.nn.EquivariantLinear`
        does.
    """
    for name, m in (("m_in", m_in), ("m_out", m_out)):
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise ValueError(f"{name} must be an int >= 1, got {m!r}")
    block = equivariant_basis(block_in, block_out)  # (k, b_out, b_in)
    k, b_out, b_in = block.shape
    eye_o, eye_i = torch.eye(m_out, dtype=_DTYPE), torch.eye(m_in, dtype=_DTYPE)
    # (o, i, k, o', a, i', b) = [o == o'] [i == i'] B_k[a, b]
    tiled = torch.einsum("pq,rs,kab->prkqasb", eye_o, eye_i, block)
    return tiled.reshape(m_out * m_in * k, m_out * b_out, m_in * b_in)


def clear_basis_cache() -> None:
    """Forget every cached basis (equivariant bases and the isotypic bases of the spectral form)."""
    _CACHE.clear()
    _GEN_CACHE.clear()
    for cache in _OTHER_CACHES:
        cache.clear()


def _cache_len() -> int:
    return len(_CACHE)
