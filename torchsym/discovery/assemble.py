"""From accepted elements to an exact group whose every element passes its own test."""

from __future__ import annotations

from typing import Callable

import torch

from ..groups import Group
from ..transforms import vec_perpendicular

__all__ = ["assemble_group", "remembering"]

_CHECK_ORDER = 24  # a continuous group is verified on this many rotations per coset
# ... and with the three-way decision, where each checked element must be accepted: every check
# costs power on a small buffer, and the sweep's circle (almost nowhere rejected) has already
# ruled out finite orders the grid resolves
_CHECK_ORDER_BOUNDS = 8


_MERGE = 0.2  # max-abs entry distance under which approximate 3-D elements are one element


def _loose_closure(gens: torch.Tensor, tol: float, max_size: int = 240) -> torch.Tensor:
    """Closure under products, merging elements closer than ``tol`` (approximate elements)."""
    d = gens.shape[-1]
    elements = torch.eye(d, dtype=torch.float64)[None]
    frontier = gens
    while frontier.shape[0] and elements.shape[0] <= max_size:
        dist = (frontier[:, None] - elements[None]).abs().amax(dim=(2, 3)).min(dim=1).values
        frontier = frontier[dist > tol]
        if frontier.shape[0] > 1:  # merge near-duplicates within the frontier: keep the first
            close = (frontier[:, None] - frontier[None]).abs().amax(dim=(2, 3)) <= tol
            frontier = frontier[~torch.tril(close, diagonal=-1).any(dim=1)]
        elements = torch.cat([elements, frontier])
        frontier = (frontier[:, None] @ gens[None]).reshape(-1, d, d)
    return elements


def _polar(m: torch.Tensor) -> torch.Tensor:
    u, _, vh = torch.linalg.svd(m)
    return u @ vh


def _close(mats: torch.Tensor, atol: float) -> Group:
    r"""An exact finite group from approximate generators, in any orientation.

    The approximate closure (elements merged within ``_MERGE``) gives the multiplication table;
    the matrices are then made
    an exact representation of that table by averaging,
    :math:`A_g \leftarrow \mathrm{polar}\big(\tfrac{1}{|G|}\sum_h A_h^{-1} A_{hg}\big)`, which
    removes the defect of an approximate homomorphism quadratically, and snapped at the end.
    Raises ``ValueError`` when the closure does not terminate or the table is not a group's.
    """
    d = mats.shape[-1]
    els = _loose_closure(mats, _MERGE)
    n = els.shape[0]
    if n > 240:
        raise ValueError("the closure of the candidates does not terminate")
    for _ in range(6):
        prod = (els[:, None] @ els[None]).reshape(-1, d, d)
        # the nearest element of each product by one (n^2, n) matmul of squared distances, then
        # the entrywise distance to it alone: the (n^2, n, d, d) differences took 2 GiB at n = 240.
        # Elements are far apart next to _MERGE, so both norms pick the same nearest one.
        flat, pflat = els.reshape(n, -1), prod.reshape(n * n, -1)
        sq = pflat.pow(2).sum(1, keepdim=True) + flat.pow(2).sum(1)[None] - 2 * pflat @ flat.T
        index = sq.argmin(dim=1)
        table = index.reshape(n, n)
        gap = (prod - els[index]).abs().amax(dim=(1, 2))
        if float(gap.max()) > _MERGE:
            raise ValueError("the candidates do not close into a group")
        if float(gap.max()) < 1e-10:
            break
        latin = torch.arange(n)
        if not all(bool((table[i].sort().values == latin).all()) for i in range(n)):
            raise ValueError("the candidates' products do not form a group table")
        # A_g <- polar(mean_h A_h^T A_{h g})
        els = _polar(torch.einsum("hji,hgjk->gik", els, els[table]) / n)
    # no snapping onto simple axes here: the orientation is fitted and snapped on evidence
    # afterwards (frame.orient_group)
    return Group.from_matrices(els, atol=1e-6)


def _coset_representative(axis: torch.Tensor, image: float, det: float) -> torch.Tensor | None:
    """With every rotation about ``axis`` in the group, an element that maps the axis to
    ``sign(image) * axis`` is known up to its coset: return that coset's simplest member.

    An approximate (refined) element may tilt the axis by a few degrees; its coset is what
    enlarges the group, and the verification then tests the exact coset. ``None`` for a rotation
    about the axis itself (nothing new).
    """
    if det > 0 and image > 0:
        return None
    # plain floats: for these few 3-vector operations tensor calls would cost more than the arithmetic
    if det < 0 and image < 0:
        n, sign = axis.tolist(), -1.0  # the mirror across the plane normal to the axis
    else:  # a half-turn about e, or the mirror across the plane of axis and axis x e
        n, sign = vec_perpendicular(axis.tolist()), (1.0 if det > 0 else -1.0)
    # sign (2 n n^T - I): the half-turn about n (+1), the mirror across the plane normal to n (-1)
    return torch.tensor([[sign * (2 * n[r] * n[c] - (r == c)) for c in range(3)] for r in range(3)],
                        dtype=torch.float64)


def remembering(test: Callable[[torch.Tensor], torch.Tensor]) -> Callable[[torch.Tensor], torch.Tensor]:
    """``test`` that answers each matrix (bit for bit) once: the assembly tests a group's elements
    while verifying it, and the report describes the same elements with their confidences; a
    call on few matrices costs mostly its fixed overhead."""
    seen: dict[bytes, object] = {}  # a float, or a row of floats for a test that answers several

    def test_once(mats: torch.Tensor) -> torch.Tensor:
        flat = mats.detach().to(torch.float64).cpu().contiguous()
        keys = [m.numpy().tobytes() for m in flat]
        todo = [i for i, k in enumerate(keys) if k not in seen]
        if todo:
            fresh = test(mats[todo] if len(todo) < len(keys) else mats).to(torch.float64).cpu().tolist()
            seen.update((keys[i], c) for i, c in zip(todo, fresh))
        return torch.tensor([seen[k] for k in keys], dtype=torch.float64)

    test_once.seen = seen  # what was answered: the number of distinct matrices decided
    return test_once


def _verify(group: Group, test: Callable[[torch.Tensor], torch.Tensor], threshold: float, known: Group | None,
            strict: bool, batch: int = 8, bounds=None) -> bool:
    els = group._lacking(known, _CHECK_ORDER if bounds is None else _CHECK_ORDER_BOUNDS)
    if bounds is not None:
        # the three-way closure rule: no element of the trial shown worse than the margin, and
        # at least half of the new ones shown as good (its generator is accepted before the
        # trial is built). Every element accepted alone would lose true groups with many
        # elements to chance: each misses acceptance with some probability on a small buffer.
        if els.shape[0] == 0:
            return True
        b = bounds(els)
        return bool((b[:, 0] >= threshold).all())
    # in batches of `batch`, then twice, four times as many, ..., stopping at the first failure:
    # a wrong trial often closes to a large group, and a right one pays few calls
    start, size = 0, batch
    while start < els.shape[0]:
        conf = test(els[start : start + size])
        ok = (conf > threshold) if strict else (conf >= threshold)
        if not bool(ok.all()):
            return False
        start, size = start + size, 2 * size
    return True


def assemble_group(dim: int, elements: torch.Tensor, confidences: torch.Tensor,
                   continuous_axis, test: Callable[[torch.Tensor], torch.Tensor], threshold: float, *,
                   atol: float, strict: bool = False, slack: torch.Tensor | None = None,
                   refine: Callable[[torch.Tensor], torch.Tensor] | None = None, batch: int = 8,
                   bounds: Callable[[torch.Tensor], torch.Tensor] | None = None) -> Group:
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
        batch: elements in the first call of ``test`` when a trial group is verified (then twice,
            four times as many, ...): small where a call's cost grows with its elements, large
            where it is mostly a fixed overhead.
        bounds: ``(M, d, d) -> (M, 2)`` lower and upper bounds (the calibrated mode's three-way
            decision): a candidate must be accepted itself, and a trial group passes when none of
            its new elements is rejected and at least half are accepted; the continuous group's
            turns are checked so too (its circle may hold undecided angles). Without it every
            element must pass ``test``.
    """
    order = torch.argsort(confidences.cpu(), descending=True).tolist()
    mats = elements.detach().to(torch.float64).cpu()
    slack = torch.full((mats.shape[0],), atol, dtype=torch.float64) if slack is None else slack.clamp_min(atol)

    def prepare(i: int, group: Group):
        if group.contains(mats[i], atol=float(slack[i])):
            return None
        if refine is None:  # not within its slack (>= atol) of the group: not within atol either
            return mats[i]
        h = refine(mats[i][None])[0].to(torch.float64).cpu()
        return None if group.contains(h, atol=atol) else h

    if continuous_axis is not None:
        axis = None if dim == 2 else torch.as_tensor(continuous_axis, dtype=torch.float64)
        group = Group.continuous(axis=axis, dim=dim, atol=atol)
        if bounds is not None and not _verify(group, test, threshold, None, strict, batch, bounds):
            # the sweep's circle included undecided angles, and a checked turn is not accepted
            return assemble_group(dim, elements, confidences, None, test, threshold, atol=atol, strict=strict,
                                  slack=slack, refine=refine, batch=batch, bounds=bounds)
        extras: list[torch.Tensor] = []
        for i in order:
            h = prepare(i, group)
            if h is None or (bounds is not None and float(bounds(h[None])[0, 0]) < threshold):
                continue
            if dim == 3:
                image = float(h @ axis @ axis)
                if abs(image) < 1 - atol:
                    continue  # does not normalise the rotation axis
                h = _coset_representative(axis, image, float(torch.linalg.det(h)))
                if h is None:
                    continue
            elif float(torch.linalg.det(h)) < 0:
                # with every rotation present, all mirrors are one coset: use (x, y) -> (x, -y)
                h = torch.diag(torch.tensor([1.0, -1.0], dtype=torch.float64))
            try:
                trial = Group.continuous(axis=axis, extra=torch.stack(extras + [h]), dim=dim, atol=atol)
            except ValueError:
                continue
            if _verify(trial, test, threshold, group, strict, batch, bounds):
                group, extras = trial, extras + [h]
        return group
    group = Group.trivial(dim)
    for i in order:
        h = prepare(i, group)
        if h is None or (bounds is not None and float(bounds(h[None])[0, 0]) < threshold):
            continue  # nothing new, or a generator that is not accepted itself
        try:
            trial = _close(torch.cat([group.generators, h[None]]) if group.order > 1 else h[None], atol)
        except ValueError:
            continue
        if _verify(trial, test, threshold, group, strict, batch, bounds):
            group = trial
    return group
