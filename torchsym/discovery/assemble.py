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


def _close(mats: torch.Tensor, atol: float) -> Group:
    """``Group.from_matrices`` in a frame adapted to the matrices, so that tilted groups snap."""
    if mats.shape[-1] == 2:
        return Group.from_matrices(mats, atol=atol)
    q = _frame(mats, atol)
    inner = Group.from_matrices(q.T @ mats @ q, atol=atol)
    return Group.from_matrices(q @ inner.elements @ q.T, atol=1e-9)


def _verify(group: Group, test: Callable[[torch.Tensor], torch.Tensor], threshold: float, known: Group | None,
            strict: bool) -> bool:
    els = group.elements if group.is_finite else group.discretize(_CHECK_ORDER).elements
    if known is not None:
        keep = [i for i in range(els.shape[0]) if not known.contains(els[i], atol=1e-6)]
        els = els[keep]
    if els.shape[0] == 0:
        return True
    conf = test(els)
    return bool((conf > threshold).all()) if strict else bool((conf >= threshold).all())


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
