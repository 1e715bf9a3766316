"""The spectral (isotypic) form of an equivariant layer between copies of one representation.

An orthogonal representation :math:`\\rho` on :math:`\\mathbb{R}^d` splits into isotypic
components :math:`V_1 \\oplus \\dots \\oplus V_r` (all copies of one real irreducible each), and
every equivariant map sends :math:`V_s` into :math:`V_s` (Schur). In an orthonormal basis
:math:`Q` adapted to that splitting each block-basis element is block diagonal,
:math:`Q^T B_k Q = \\mathrm{diag}(F_{1k}, \\dots, F_{rk})` with :math:`F_{sk}` of size
:math:`n_s = \\dim V_s`, so a layer from ``m_i`` to ``m_o`` copies of :math:`\\rho` is

.. math:: \\hat x = x Q, \\qquad \\hat y_s = \\hat x_s\\, W_s^T, \\quad
          W_s = \\sum_k c_{\\cdot\\cdot k} \\otimes F_{sk}, \\qquad y = \\hat y\\, Q^T,

at :math:`m_o m_i \\sum_s n_s^2` multiply-adds a sample instead of :math:`m_o m_i d^2` (for the
regular representation of the octahedral group, 360 instead of 2304), plus the two changes of
basis. Components of one size are stacked and multiplied by one batched matmul.

The splitting is found numerically: a random element :math:`A = \\sum_g r_g \\rho(g)` of the
group algebra, averaged over conjugation, is central; its symmetric part acts on each isotypic
component as one scalar, so the eigenvectors of that symmetric matrix, grouped by eigenvalue,
give :math:`Q`. Two components that happen to share an eigenvalue only merge into a bigger block
(still exact, less saving); :func:`spectral_plan` checks the block structure on the actual basis.
"""

from __future__ import annotations

from collections import OrderedDict
from itertools import groupby
from typing import NamedTuple

import torch

from torchsym.groups.representations import Representation
from torchsym.nn.basis import _OTHER_CACHES, rep_key

__all__ = ["SpectralPlan", "isotypic_basis", "spectral_apply", "spectral_plan", "spectral_weights"]

_DTYPE = torch.float64
_CACHE: OrderedDict[tuple, tuple[torch.Tensor, tuple[int, ...]] | None] = OrderedDict()
_CACHE_SIZE = 64
_OTHER_CACHES.append(_CACHE)  # emptied by clear_basis_cache()


def isotypic_basis(rep: Representation) -> tuple[torch.Tensor, tuple[int, ...]] | None:
    """``(Q, sizes)``: an orthonormal ``(d, d)`` float64 basis whose consecutive column groups of
    ``sizes`` span the isotypic components of ``rep``, smallest first; ``None`` if ``rep`` is
    not orthogonal (the construction needs :math:`\\rho(g)^T = \\rho(g)^{-1}`)."""
    key = rep_key(rep)  # the generators' images: cheap to hash for any group order
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    m = rep.matrices.to(_DTYPE)
    d = m.shape[-1]
    eye = torch.eye(d, dtype=_DTYPE)
    out = None
    if (m @ m.transpose(1, 2) - eye).abs().max() <= 1e-9:
        out = _decompose(m)
    _CACHE[key] = out
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return out


def _decompose(m: torch.Tensor) -> tuple[torch.Tensor, tuple[int, ...]]:
    """Eigenvectors of the symmetric part of a seeded random central element, grouped by
    eigenvalue (the module docstring says why that is the isotypic splitting)."""
    d = m.shape[-1]
    r = torch.randn(m.shape[0], generator=torch.Generator().manual_seed(0), dtype=_DTYPE)
    a = torch.einsum("g,gab->ab", r, m)
    z = torch.einsum("hab,bc,hdc->ad", m, a, m) / m.shape[0]
    evals, vecs = torch.linalg.eigh(z + z.T)
    tol = 1e-7 * max(1.0, float(evals.abs().max()))
    bounds = [0] + [i for i in range(1, d) if evals[i] - evals[i - 1] > tol] + [d]
    comps = sorted(zip(bounds[:-1], bounds[1:]), key=lambda ab: ab[1] - ab[0])
    q = torch.cat([vecs[:, a:b] for a, b in comps], 1)
    return q, tuple(b - a for a, b in comps)


class SpectralPlan(NamedTuple):
    """What :func:`spectral_weights` and :func:`spectral_apply` need: ``q`` ``(d, d)``; per run
    of equal-size components ``(start column, count S, size n)`` and its stacked blocks
    ``(S, k, n, n)``."""

    q: torch.Tensor
    runs: tuple[tuple[int, int, int], ...]
    blocks: tuple[torch.Tensor, ...]

    def macs_per_sample(self, m_out: int, m_in: int) -> int:
        """Multiply-adds of one sample: the component products and both changes of basis."""
        d = self.q.shape[0]
        return m_out * m_in * sum(s * n * n for _, s, n in self.runs) + (m_out + m_in) * d * d


def spectral_plan(rep: Representation, basis: torch.Tensor, atol: float = 1e-9) -> SpectralPlan | None:
    """The plan for maps between copies of ``rep`` with block basis ``basis`` ``(k, d, d)``, or
    ``None`` when ``rep`` is not orthogonal, has a single component, or the basis is not block
    diagonal in its isotypic basis to ``atol`` (relative)."""
    found = isotypic_basis(rep)
    if found is None or len(found[1]) < 2:
        return None
    q, sizes = found
    f = torch.einsum("ai,kab,bj->kij", q, basis.to(_DTYPE), q)
    mask = torch.zeros_like(f[0], dtype=torch.bool)
    runs, blocks, start = [], [], 0
    for n, same in groupby(sizes):
        count = len(list(same))
        parts = []
        for j in range(count):
            lo, hi = start + j * n, start + (j + 1) * n
            mask[lo:hi, lo:hi] = True
            parts.append(f[:, lo:hi, lo:hi])
        runs.append((start, count, n))
        blocks.append(torch.stack(parts))
        start += count * n
    if f[:, ~mask].abs().max() > atol * max(1.0, float(f.abs().max())):
        return None
    return SpectralPlan(q, tuple(runs), tuple(blocks))


def spectral_weights(coeff: torch.Tensor, blocks) -> list[torch.Tensor]:
    """Per run of components, the transposed weights ``(S, m_i n, m_o n)``:
    ``w[s, (i, b), (o, a)] = sum_k coeff[o, i, k] F[s, k, a, b]``."""
    m_o, m_i, _ = coeff.shape
    out = []
    for f in blocks:
        count, _, n, _ = f.shape
        w = torch.einsum("oik,skab->siboa", coeff, f)
        out.append(w.reshape(count, m_i * n, m_o * n))
    return out


def spectral_apply(x: torch.Tensor, weights, q: torch.Tensor, runs) -> torch.Tensor:
    """``W x`` from :func:`spectral_weights`: ``x`` ``(N, m_i d)`` -> ``(N, m_o d)``, where
    ``W[o a, i b] = sum_k coeff[o, i, k] B[k, a, b]``. ``q`` and the weights on ``x``'s device
    and dtype; ``q`` and ``runs`` from a :class:`SpectralPlan`."""
    n_rows = x.shape[0]
    d = q.shape[0]
    m_i = x.shape[1] // d
    xf = x.reshape(n_rows, m_i, d) @ q
    outs = []
    for (start, count, n), w in zip(runs, weights):
        m_o = w.shape[-1] // n
        xs = xf[:, :, start : start + count * n].reshape(n_rows, m_i, count, n)
        xs = xs.permute(2, 0, 1, 3).reshape(count, n_rows, m_i * n)
        ys = torch.bmm(xs, w).view(count, n_rows, m_o, n)
        outs.append(ys.permute(1, 2, 0, 3).reshape(n_rows, m_o, count * n))
    yf = outs[0] if len(outs) == 1 else torch.cat(outs, -1)
    return (yf @ q.T).reshape(n_rows, -1)
