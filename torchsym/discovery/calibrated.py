"""``method="calibrated"``: tolerance and threshold from the buffer, a search beyond the axes."""

from __future__ import annotations

import math
import time

import torch

from ..transforms import describe_matrix, perpendicular, rotation_3d
from .assemble import assemble_group, remembering
from .calibration import BLOCKS, KNN, Calibration, calibrate, decision_threshold
from .frame import orient_group
from .candidates import Family, grid_count, planar_families, spatial_families, symmetry_axis
from .nearest import ScaledNearest
from .report import FamilyResult, SymmetryReport
from .scoring import describe_elements, point_sample, representatives, sweep_family
from .soft import kernel_weights, refine

__all__ = ["calibrated_discover"]

_MAX_GRID = 4096


def _fibonacci_hemisphere(n: int, dtype=torch.float64) -> torch.Tensor:
    i = torch.arange(n, dtype=dtype) + 0.5
    z = 1 - i / n  # (0, 1]
    phi = i * math.pi * (3 - math.sqrt(5))
    r = torch.sqrt(1 - z * z)
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], 1)


def _dedupe_axes(axes: list[torch.Tensor], tol: float = 1e-3) -> list[torch.Tensor]:
    out = []
    for a in axes:
        a = a / a.norm()
        if all(abs(float(a @ b)) < 1 - tol for b in out):
            out.append(a)
    return out


def _distinct_unit(pts: torch.Tensor) -> tuple[torch.Tensor, float]:
    """The distinct rows of ``pts`` in order of first occurrence, divided by their RMS norm.

    Duplicates would land on both sides of the reference / held-out split, where the identity
    matches them exactly and the tolerance shrinks (a buffer repeated twice then loses true
    symmetries); without them a repeated buffer is the original. The test is about where the
    buffer is, so multiplicity carries nothing it needs. The scale: every step is then the same
    for ``c * X`` whatever ``c`` (the maps fix the origin), and no distance over- or underflows.
    """
    n = pts.shape[0]
    uniq, inverse = torch.unique(pts, dim=0, return_inverse=True)
    if uniq.shape[0] < n:
        first = torch.full((uniq.shape[0],), n, dtype=torch.long, device=pts.device)
        first = first.scatter_reduce(0, inverse, torch.arange(n, device=pts.device), reduce="amin")
        pts = pts.index_select(0, first.sort().values)
    if pts.shape[0] < 4:
        raise ValueError(f"points has {pts.shape[0]} distinct row(s) among {n}: need at least 4 distinct points")
    scale = float(pts.double().norm(dim=1).pow(2).mean().sqrt())
    return (pts.double() / scale).to(pts.dtype), scale


def calibrated_discover(pts, epsilon, threshold, num_tests, inc, gen, seed, split="random") -> SymmetryReport:
    given = pts
    pts, unit = _distinct_unit(pts)
    if epsilon is not None:
        epsilon = epsilon / unit
    n, d = pts.shape
    timings = {}
    t0 = time.perf_counter()
    cal = calibrate(pts, num_tests=num_tests, generator=gen, split=split)
    if epsilon is not None:  # a fixed radius instead of the adaptive one
        cal = cal.with_fixed_radius(epsilon)
    if threshold is not None:
        cal.threshold = threshold
    timings["calibrate"] = time.perf_counter() - t0

    # the grid must resolve the narrowest band: about (tolerance / radius) wide
    r_max = float(pts.norm(dim=1).max())
    r_rms = float(pts.norm(dim=1).pow(2).mean().sqrt())
    band = cal.median_radius / max(r_max, 1e-12)
    count = min(_MAX_GRID, max(grid_count(inc), int(math.ceil(2 * math.pi / (0.5 * band)))))
    step = 2 * math.pi / count

    t0 = time.perf_counter()
    folds = [(f.tests, f.reference, f.radius) for f in cal.folds]
    results: list[tuple[Family, FamilyResult]] = []
    if d == 2:
        for fam in planar_families(device=pts.device):
            results.append((fam, sweep_family(fam, folds, step, count)))
    else:
        found = symmetry_axis(pts, generator=gen)
        eye = torch.eye(3, dtype=torch.float64, device=pts.device)
        if found is not None:
            axis, spread = found
            main = [_sharpen_axis(axis.to(pts.device), spread, cal, step, count)]
        else:
            main = _screen_axes(cal, step, count)
        for axis in _dedupe_axes(main):
            for fam in spatial_families(axis):
                results.append((fam, sweep_family(fam, folds, step, count)))
        # the paper's coordinate axes, always (cheap, and what users look for first)
        for axis in _dedupe_axes(main + [eye[i] for i in range(3)])[len(_dedupe_axes(main)):]:
            for fam in spatial_families(axis, kinds=("rotation", "rotoreflection")):
                results.append((fam, sweep_family(fam, folds, step, count)))
    for _, res in results:
        res.accepted = res.confidence >= cal.threshold
    timings["sweep"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    reps, conts = representatives(results, max_gap=2)
    mats = torch.stack([m for m, _, _ in reps]) if reps else torch.zeros(0, d, d, dtype=torch.float64)
    confs = torch.tensor([c for _, c, _ in reps], dtype=torch.float64)
    slack = torch.tensor([w for _, _, w in reps], dtype=torch.float64)
    f0 = cal.folds[0]
    sub = f0.tests[: min(512, f0.tests.shape[0])].double()

    def refine_one(m):
        return refine(m.to(pts.device), f0.reference.double(), sub, f0.radius.double())

    test = remembering(lambda m: cal.confidence(m.to(pts.device)).double().cpu())
    atol = min(0.05, max(1e-3, 2 * cal.median_radius / max(r_rms, 1e-12)))
    cont = None
    if conts:
        cont = conts[0][1] if d == 2 else _refine_axis(conts[0][1], cal, step)
    group = assemble_group(d, mats, confs, cont, test, cal.threshold, atol=atol, slack=slack, refine=refine_one)
    timings["group"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    blocks = torch.arange(n) * BLOCKS // n if cal.split == "blocks" else None  # as calibrate's split
    group, frame = orient_group(group, pts, test, cal.threshold, generator=gen, blocks=blocks)
    timings["frame"] = time.perf_counter() - t0
    params = {"method": "calibrated", "scale": cal.scale, "knn": KNN, "median_radius": cal.median_radius * unit,
              "baseline": cal.baseline, "threshold": cal.threshold, "num_tests": cal.num_tests,
              "reference_points": int(cal.folds[0].reference.shape[0]), "angle_increment": step, "snap_atol": atol,
              "seed": seed, "device": str(pts.device), "epsilon": None if epsilon is None else epsilon * unit,
              "split": cal.split, "distinct_points": n, "duplicates": given.shape[0] - n,
              "design_effect": cal.deff, "frame": _frame_params(frame)}
    elements = describe_elements(group, test)
    if frame is not None:
        for e in elements:
            err = frame["fit"].element_stderr(torch.tensor(e["matrix"], dtype=torch.float64))
            e["stderr"] = err if math.isfinite(err) else None  # JSON has no infinity
    return SymmetryReport("calibrated", d, given.shape[0], params, [r for _, r in results],
                          elements, group, timings, point_sample(given, gen))


def _frame_params(frame: dict | None) -> dict | None:
    """The JSON-friendly part of :func:`orient_group`'s summary (angles in radians)."""
    if frame is None:
        return None
    out = {k: v for k, v in frame.items() if k != "fit"}
    for k in ("stderr", "rate"):  # JSON has no infinity or NaN: an error too small a buffer cannot give
        if out[k] is not None and not math.isfinite(out[k]):
            out[k] = None
    return out


def _rotation_score(axis: torch.Tensor, sub, step: float, count: int) -> float:
    """How well rotations about ``axis`` map the buffer into itself: the mean of the best tenth
    of the rotation family's confidences outside the identity's neighbourhood."""
    fam = spatial_families(axis, kinds=("rotation",))[0]
    conf = sweep_family(fam, sub, step, count).confidence
    keep = max(1, count // 8)
    inner = conf[keep:-keep]
    return float(inner.topk(max(1, inner.numel() // 10)).values.mean())


def _sharpen_axis(axis: torch.Tensor, spread: float, cal: Calibration, step: float, count: int) -> torch.Tensor:
    """Pattern search for the rotation axis around a moment estimate of sampling error ``spread``.

    A moment's axis is known to a few degrees; a quarter turn about an axis that far off moves
    boundary points beyond the tolerance and can hide a band. Six axes on a ring of radius
    ``2 * spread`` around the current best are scored by :func:`_rotation_score`; the search
    moves to a better one or halves the ring, three times. An axis already snapped to a
    coordinate axis or diagonal is kept.
    """
    if bool(((axis.abs() < 1e-12) | ((axis.abs() - axis.abs().max()).abs() < 1e-12)).all()):
        return axis
    f0 = cal.folds[0]
    sub = [(f0.tests[:512], f0.reference, f0.radius)]
    best, best_score = axis, _rotation_score(axis, sub, step, count)
    radius = 2 * max(spread, step)
    for _ in range(4):
        e1 = perpendicular(best)
        e2 = torch.linalg.cross(best, e1)
        moved = False
        for k in range(6):
            a = 2 * math.pi * k / 6
            cand = best * math.cos(radius) + math.sin(radius) * (math.cos(a) * e1 + math.sin(a) * e2)
            sc = _rotation_score(cand, sub, step, count)
            if sc > best_score:
                best, best_score, moved = cand / cand.norm(), sc, True
        if not moved:
            radius /= 2
    return best


def _refine_axis(axis: torch.Tensor, cal: Calibration, step: float) -> torch.Tensor:
    """Sharpen a continuous rotation axis: refine a quarter turn about it, keep its axis if better.

    Refinement of one rotation is weak on filled shapes (only the boundary carries orientation
    information), so the refined axis replaces the sweep's only when rotations about it score a
    higher soft confidence.
    """
    f0 = cal.folds[0]
    ref, tests, scale = f0.reference.double(), f0.tests.double(), f0.radius.double()
    quarter = rotation_3d(axis.double(), torch.tensor([math.pi / 2], dtype=torch.float64, device=axis.device))
    better = refine(quarter, ref, tests[:512], scale)
    new = torch.tensor(describe_matrix(better[0])["axis"], dtype=torch.float64)
    old = axis.double().cpu()
    if float((new @ old).abs()) < math.cos(4 * step):
        return old
    angles = torch.tensor([math.pi / 2, math.pi, 3 * math.pi / 2], dtype=torch.float64)

    nearest = ScaledNearest(ref, scale)

    def score(u):  # the mean soft confidence of the three turns
        mats = rotation_3d(u.to(ref.device).expand(3, 3), angles.to(ref.device))
        return float(kernel_weights(nearest, mats, tests)[0].mean())

    return new if score(new) > score(old) else old


def _screen_axes(cal: Calibration, step: float, count: int, n_axes: int = 96, keep: int = 12):
    """Isotropic second moment: screen a grid of axes on a few tests, keep the promising ones."""
    dev = cal.folds[0].tests.device
    grid = [a.to(dev) for a in _fibonacci_hemisphere(n_axes)]
    eye = torch.eye(3, dtype=torch.float64, device=dev)
    extra = [eye[i] for i in range(3)]
    extra += [torch.tensor(v, dtype=torch.float64, device=dev) for v in
              ([1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1], [1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1],
               [0, 1, 1], [0, 1, -1])]
    axes = _dedupe_axes(extra + grid)
    f0 = cal.folds[0]
    sub = [(f0.tests[:128], f0.reference, f0.radius)]
    thr = decision_threshold(cal.baseline, sub[0][0].shape[0], deff=cal.deff)
    scores = []
    for axis in axes:
        best = 0.0
        for fam in spatial_families(axis, kinds=("rotation",)):
            res = sweep_family(fam, sub, step, count)
            acc = res.confidence >= thr
            if fam.kind == "rotation":  # ignore the identity's band
                half = int(math.ceil(0.5 * count / 8))
                acc[:half] = False
                acc[-half:] = False
            if bool(acc.any()):
                best = max(best, float(res.confidence[acc].max()))
        scores.append(best)
    order = sorted(range(len(axes)), key=lambda i: -scores[i])
    return [axes[i] for i in order[:keep] if scores[i] > 0] or [axes[0]]
