"""From accepted elements to an exact group whose every element passes its own test."""

from __future__ import annotations

from typing import Callable

import torch

from ..groups import Group

__all__ = ["assemble_group"]

_CHECK_ORDER = 24  # a continuous group is verified on this many rotations per coset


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
                   atol: float, strict: bool = False) -> Group:
    """Greedy: add candidate elements, best first, whenever the enlarged closure still passes.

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
    if continuous_axis is not None:
        axis = None if dim == 2 else torch.as_tensor(continuous_axis, dtype=torch.float64)
        group = Group.continuous(axis=axis, dim=dim, atol=atol)
        extras: list[torch.Tensor] = []
        for i in order:
            h = mats[i]
            if group.contains(h, atol=atol):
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
        h = mats[i]
        if group.contains(h, atol=atol):
            continue
        try:
            trial = Group.from_matrices(torch.cat([group.elements, h[None]]), atol=atol)
        except ValueError:
            continue
        if _verify(trial, test, threshold, group, strict):
            group = trial
    return group
