"""From accepted elements to an exact group whose every element passes its own test."""

from __future__ import annotations

import math
from typing import Callable

import torch

from ..groups import Group
from ..transforms import describe_matrix, perpendicular

__all__ = ["assemble_group"]

_CHECK_ORDER = 24  # a continuous group is verified on this many rotations per coset


def _directions(mats: torch.Tensor) -> list[tuple[torch.Tensor, int]]:
    """Axes (rotations, rotoreflections) and mirror normals of 3-D matrices, with their orders."""
    out = []
    for m in mats:
        info = describe_matrix(m)
        if info["axis"] is None:
            continue
        ang = info["angle"]
        order = 2 if info["kind"] == "reflection" else max(2, round(2 * math.pi / max(min(ang, 2 * math.pi - ang), 1e-9)))
        out.append((torch.tensor(info["axis"], dtype=torch.float64), order))
    return out


def _frame(mats: torch.Tensor, atol: float) -> torch.Tensor:
    """An orthonormal frame (columns) in which a group's axes are simple directions.

    The first column is the highest-order axis that has a perpendicular partner among the
    other axes and mirror normals (the partner is the second column); without such a pair, the
    highest-order axis alone. In this frame cyclic, dihedral, cubic and icosahedral groups have
    their axes on the coordinate axes, where :meth:`Group.from_matrices` snaps them exactly.
    """
    dirs = _directions(mats)
    if not dirs:
        return torch.eye(3, dtype=torch.float64)
    best, best_score = None, -1
    for i, (u, n) in enumerate(dirs):
        for v, k in dirs[i + 1 :]:
            if abs(float(u @ v)) < atol and n + k > best_score:
                best, best_score = (u, v) if n >= k else (v, u), n + k
    if best is None:
        u = max(dirs, key=lambda t: t[1])[0]
        v = perpendicular(u)
    else:
        u, v = best
        v = v - (v @ u) * u
        v = v / v.norm()
    u = u / u.norm()
    return torch.stack([u, v, torch.linalg.cross(u, v)], dim=1)


_MERGE = 0.2  # max-abs entry distance under which approximate 3-D elements are one element


def _loose_closure(gens: torch.Tensor, tol: float, max_size: int = 240) -> torch.Tensor:
    """Closure under products, merging elements closer than ``tol`` (approximate elements)."""
    d = gens.shape[-1]
    elements = torch.eye(d, dtype=torch.float64)[None]
    frontier = gens
    while frontier.shape[0] and elements.shape[0] <= max_size:
        dist = (frontier[:, None] - elements[None]).abs().amax(dim=(2, 3)).min(dim=1).values
        frontier = frontier[dist > tol]
        keep: list[int] = []
        for i in range(frontier.shape[0]):  # merge near-duplicates within the frontier
            if all(float((frontier[i] - frontier[j]).abs().max()) > tol for j in keep):
                keep.append(i)
        frontier = frontier[keep]
        elements = torch.cat([elements, frontier])
        frontier = (frontier[:, None] @ gens[None]).reshape(-1, d, d)
    return elements


def _polar(m: torch.Tensor) -> torch.Tensor:
    u, _, vh = torch.linalg.svd(m)
    return u @ vh


def _close(mats: torch.Tensor, atol: float) -> Group:
    """An exact finite group from approximate generators, in any orientation.

    2-D: :meth:`Group.from_matrices` snaps angles directly. 3-D: the approximate closure
    (elements merged within ``_MERGE``) gives the multiplication table; the matrices are then made
    an exact representation of that table by averaging,
    :math:`A_g \leftarrow \mathrm{polar}\big(\tfrac{1}{|G|}\sum_h A_h^{-1} A_{hg}\big)`, which
    removes the defect of an approximate homomorphism quadratically, and snapped at the end.
    Raises ``ValueError`` when the closure does not terminate or the table is not a group's.
    """
    if mats.shape[-1] == 2:
        return Group.from_matrices(mats, atol=atol)
    els = _loose_closure(mats, _MERGE)
    n = els.shape[0]
    if n > 240:
        raise ValueError("the closure of the candidates does not terminate")
    for _ in range(6):
        prod = (els[:, None] @ els[None]).reshape(-1, 3, 3)
        dist = (prod[:, None] - els[None]).abs().amax(dim=(2, 3))
        best = dist.min(dim=1)
        table = best.indices.reshape(n, n)
        if float(best.values.max()) > _MERGE:
            raise ValueError("the candidates do not close into a group")
        if float(best.values.max()) < 1e-10:
            break
        latin = torch.arange(n)
        if not all(bool((table[i].sort().values == latin).all()) for i in range(n)):
            raise ValueError("the candidates' products do not form a group table")
        # A_g <- polar(mean_h A_h^T A_{h g})
        els = _polar(torch.einsum("hji,hgjk->gik", els, els[table]) / n)
    return Group.from_matrices(els, atol=max(atol, 1e-6))


def _verify(group: Group, test: Callable[[torch.Tensor], torch.Tensor], threshold: float, known: Group | None,
            strict: bool) -> bool:
    els = group.elements if group.is_finite else group.discretize(_CHECK_ORDER).elements
    if known is not None:
        keep = [i for i in range(els.shape[0]) if not known.contains(els[i], atol=1e-6)]
        els = els[keep]
    # in small batches, stopping at the first failure: a wrong trial often closes to a large group
    for start in range(0, els.shape[0], 8):
        conf = test(els[start : start + 8])
        ok = (conf > threshold) if strict else (conf >= threshold)
        if not bool(ok.all()):
            return False
    return True


def assemble_group(dim: int, elements: torch.Tensor, confidences: torch.Tensor,
                   continuous_axis, test: Callable[[torch.Tensor], torch.Tensor], threshold: float, *,
                   atol: float, strict: bool = False, slack: torch.Tensor | None = None,
                   refine: Callable[[torch.Tensor], torch.Tensor] | None = None) -> Group:
    """Greedy: add candidate elements, best first, whenever the enlarged closure still passes.

    Candidates within their ``slack`` of the group built so far are skipped before they are
    refined, so only the few elements that enlarge the group pay for ``refine``.

    Args:
        dim: 2 or 3.
        elements: ``(K, d, d)`` accepted (refined) matrices.
        confidences: ``(K,)`` their confidences (order of trial).
        continuous_axis: ``None`` for no continuous rotations; in 2-D ``True``; in 3-D a unit axis.
        test: maps ``(M, d, d)`` matrices to ``(M,)`` confidences.
        threshold: acceptance threshold for ``test``.
        atol: snapping tolerance handed to :meth:`Group.from_matrices`.
        strict: accept on ``>`` (the paper) instead of ``>=``.
    """
    order = torch.argsort(confidences.cpu(), descending=True).tolist()
    mats = elements.detach().to(torch.float64).cpu()
    slack = torch.full((mats.shape[0],), atol, dtype=torch.float64) if slack is None else slack.clamp_min(atol)

    def prepare(i: int, group: Group):
        if group.contains(mats[i], atol=float(slack[i])):
            return None
        h = mats[i] if refine is None else refine(mats[i][None])[0].to(torch.float64).cpu()
        return None if group.contains(h, atol=atol) else h

    if continuous_axis is not None:
        axis = None if dim == 2 else torch.as_tensor(continuous_axis, dtype=torch.float64)
        group = Group.continuous(axis=axis, dim=dim, atol=atol)
        extras: list[torch.Tensor] = []
        for i in order:
            h = prepare(i, group)
            if h is None:
                continue
            if dim == 3:
                image = h @ axis
                if float(torch.abs(image @ axis)) < 1 - atol:
                    continue  # does not normalise the rotation axis
            try:
                trial = Group.continuous(axis=axis, extra=torch.stack(extras + [h]), dim=dim, atol=atol)
            except ValueError:
                continue
            if _verify(trial, test, threshold, group, strict):
                group, extras = trial, extras + [h]
        return group
    group = Group.trivial(dim)
    for i in order:
        h = prepare(i, group)
        if h is None:
            continue
        try:
            trial = _close(torch.cat([group.generators, h[None]]) if group.order > 1 else h[None], atol)
        except ValueError:
            continue
        if _verify(trial, test, threshold, group, strict):
            group = trial
    return group
