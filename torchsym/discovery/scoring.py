"""Scoring candidate families, and reading accepted bands back as candidate elements."""

from __future__ import annotations

import math

import torch

from ..groups import Group
from ..transforms import describe_matrix
from .bands import band_centres
from .candidates import Family
from .grid import HIT, MAYBE
from .report import FamilyResult
from .sweep import sweep_axes, sweep_hits

__all__ = ["sweep_family", "grid_families", "fixed_family", "representatives", "describe_elements", "point_sample"]

_SAMPLE = 2000  # buffer points a report keeps for its figures


def point_sample(points: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Up to 2000 buffer points (float32, CPU), kept in the report for :meth:`SymmetryReport.plot`."""
    if points.shape[0] > _SAMPLE:
        pick = torch.randperm(points.shape[0], generator=generator)[:_SAMPLE]
        points = points.index_select(0, pick.to(points.device))
    return points.detach().float().cpu()


def sweep_family(fam: Family, folds, increment, count, judge=None) -> FamilyResult:
    """Score a family; ``folds`` is a list of ``(tests, buffer, radius)``, the hits pooled.

    ``judge`` (the calibrated mode's :meth:`~.calibration.Calibration.judge_hits`) maps the
    ``(T, count)`` hits to a three-way decision, which sets the members' confidence, accepted
    and undecided flags; without it the confidence is the plain hit rate (accepted set later).
    """
    hits = torch.cat([sweep_hits(tests @ fam.pre.to(tests.dtype).T, buffer, fam.axis, increment, count, radius)
                      for tests, buffer, radius in folds])
    if judge is None:
        return family_result(fam, hits, increment, count)
    verdict = judge(hits)
    res = family_result(fam, None, increment, count, conf=verdict.confidence)
    res.accepted, res.undecided = verdict.accepted, verdict.undecided
    return res


def grid_families(fams: list[Family], tests, buffer, grid, increment, count, rotations=None) -> list[FamilyResult]:
    """Score families at one fixed epsilon: a lookup of every image settles most (test, angle)
    entries, one windowed sweep over all the families' axes the rest (``tests``:
    ``(F, T, d)``, each family's own; ``grid`` a :class:`~.grid.BallGrid` of ``buffer``;
    ``rotations``: ``(F, count, d, d)``, the families' rotations at the grid angles, when the
    caller has them)."""
    if rotations is None:
        angles = torch.arange(count, dtype=torch.float64, device=tests.device) * increment
        rotations = torch.stack([f.rotations(angles) for f in fams])
    # the lookup and the sweep (some 500 tensor operations) without autograd's bookkeeping: 3 % of
    # a paper call (paper.py runs its grid and membership tests so too). Nothing made in there leaves it: the results below are computed afresh from
    # its hits (inference tensors must not reach a user, who may differentiate through a report)
    with torch.inference_mode():
        hits = _grid_hits(fams, tests, buffer, grid, increment, count, rotations)
    # every family's at once: hits.mean, exactly (counted in int32 on the bytes: a bool sum
    # promotes the whole block to int64 first, eight times the memory)
    conf = (hits.view(torch.uint8).sum(1, dtype=torch.int32).double() / hits.shape[1]).cpu()
    return [family_result(f, None, increment, count, rotations[i] @ f.pre, conf[i]) for i, f in enumerate(fams)]


def _grid_hits(fams, tests, buffer, grid, increment, count, rotations) -> torch.Tensor:
    """:func:`grid_families`' ``(F, T, count)`` hits."""
    pre = torch.stack([t @ f.pre.to(t.dtype).T for f, t in zip(fams, tests)])
    # family by family: one batched lookup's temporaries would be several times larger
    state = torch.empty(len(fams), pre.shape[1], count, dtype=torch.uint8, device=pre.device)  # (F, T, count)
    for i, (r, p) in enumerate(zip(rotations, pre)):
        grid.classify_images(r, p, into=state[i])
    hits = state == HIT
    need = state == MAYBE
    todo = [i for i, wanted in enumerate(need.flatten(1).any(1).tolist()) if wanted]
    if todo:
        axes = None if fams[0].axis is None else torch.stack([fams[i].axis for i in todo])
        if todo == list(range(todo[0], todo[-1] + 1)):  # a block of families (the usual case): views
            first, n = todo[0], len(todo)
            found = sweep_axes(pre.narrow(0, first, n), buffer, axes, increment, count, grid.eps,
                               need=need.narrow(0, first, n))
            hits.narrow(0, first, n).logical_or_(found)
        else:
            rows = torch.tensor(todo, device=pre.device)
            found = sweep_axes(pre.index_select(0, rows), buffer, axes, increment, count, grid.eps,
                               need=need.index_select(0, rows))
            hits.index_copy_(0, rows, hits.index_select(0, rows) | found)
    return hits


def family_result(fam: Family, hits: torch.Tensor, increment, count, mats=None, conf=None) -> FamilyResult:
    """``(T, count)`` hits of a family's grid angles -> its :class:`FamilyResult` (``mats``,
    ``conf``: the members' matrices and confidences, when the caller has them)."""
    params = torch.arange(count, dtype=torch.float64) * increment
    conf = hits.double().mean(dim=0).cpu() if conf is None else conf
    mats = (fam.matrices(params.to(fam.pre.device)) if mats is None else mats).cpu()
    return FamilyResult(fam.name, fam.kind, params, mats, conf, torch.zeros(count, dtype=torch.bool),
                        fam.describe(params.to(fam.pre.device)))


def fixed_family(name, kind, mats, conf, describe):
    params = torch.zeros(mats.shape[0], dtype=torch.float64)
    return FamilyResult(name, kind, params, mats.cpu(), conf.double().cpu(),
                        torch.zeros(mats.shape[0], dtype=torch.bool), describe)


def representatives(families: list[tuple[Family, FamilyResult]], max_gap: int = 0):
    """Band centres of every family -> candidate matrices, and the continuous rotation axis."""
    reps, conts = [], []
    for fam, res in families:
        if fam is None:  # fixed candidates: each accepted one is its own representative
            for i in res.accepted.nonzero().flatten().tolist():
                reps.append((res.matrices[i], float(res.confidence[i]), 0.0))
            continue
        centres, widths, full = band_centres(res.accepted, res.params, max_gap)
        if full:
            if fam.kind == "rotation":
                conts.append((float(res.confidence.mean()), fam.axis if fam.axis is not None else True))
            centres, widths = [0.0, math.pi / 2], [0.0, 0.0]
        for c, w in zip(centres, widths):
            if fam.kind == "rotation" and (min(c, 2 * math.pi - c) < 1e-9 or _in_identity_band(res, c)):
                continue  # the identity's band
            m = fam.matrices(torch.tensor([c], dtype=torch.float64, device=fam.pre.device))[0].cpu()
            k = int(torch.argmin(torch.abs(torch.remainder(res.params - c + math.pi, 2 * math.pi) - math.pi)))
            reps.append((m, float(res.confidence[k]), w / 2))
    # most confident first; several axes mean SO(3) or O(3) (calibrated._spherical)
    conts.sort(key=lambda t: -t[0])
    return reps, conts


def _in_identity_band(res: FamilyResult, centre: float) -> bool:
    """Whether ``centre`` lies in the accepted run of grid angles around angle 0."""
    acc = res.accepted.tolist()
    if not acc[0]:
        return False
    n = len(acc)
    right = next((i for i in range(n) if not acc[i]), n)
    left = next((i for i in range(n) if not acc[(n - i) % n]), n)
    step = 2 * math.pi / n
    c = centre if centre <= math.pi else centre - 2 * math.pi
    return -left * step - 1e-12 <= c <= right * step + 1e-12


def describe_elements(group: Group, test) -> list[dict]:
    out = []
    if not group.is_finite:
        out.append({"kind": "rotation", "axis": None if group.axis is None else group.axis.tolist(),
                    "angle": 0.0, "confidence": None, "matrix": torch.eye(group.dim).tolist(),
                    "continuous": True})
        els = group.coset_representatives  # discretize(1)'s elements, without building it
    else:
        els = group.elements
    if els.shape[0] > 1:
        conf = test(els[1:])
        for m, c in zip(els[1:], conf.tolist()):
            d = describe_matrix(m)
            out.append({**d, "confidence": c, "matrix": m.tolist()})
    return out
