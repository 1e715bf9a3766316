"""``discover(points)``: the paper's test (``method="paper"``) and the calibrated default."""

from __future__ import annotations

import math
import time

import torch

from .._checks import as_points, check_int, check_positive, check_unit_interval, resolve_device
from ..groups import Group
from ..transforms import describe_matrix, perpendicular, rotation_3d
from .assemble import assemble_group
from .bands import band_centres
from .calibration import KNN, Calibration, calibrate, decision_threshold
from .candidates import Family, grid_count, planar_families, spatial_families, symmetry_axis
from .grid import BallGrid
from .membership import scaled_nn_distance
from .report import FamilyResult, SymmetryReport
from .soft import refine, soft_confidence
from .sweep import sweep_hits

__all__ = ["discover"]

METHODS = ("calibrated", "paper")
PAPER_DEFAULTS = {"epsilon": 0.1, "threshold": 0.5, "num_tests": 100}
_MAX_GRID = 4096


def _validate(method, epsilon, threshold, num_tests, angle_increment, seed):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    epsilon = check_positive(epsilon, "epsilon")
    threshold = check_unit_interval(threshold, "threshold")
    num_tests = check_int(num_tests, "num_tests", minimum=1)
    inc = check_positive(angle_increment, "angle_increment", allow_none=False)
    if inc >= 2 * math.pi:
        raise ValueError(f"angle_increment must be < 2*pi, got {angle_increment!r}")
    check_int(seed, "seed", minimum=0, allow_none=False)
    return epsilon, threshold, num_tests, inc


def discover(points, *, method: str = "calibrated", epsilon: float | None = None,
             threshold: float | None = None, num_tests: int | None = None,
             angle_increment: float = 0.034, seed: int = 0, device=None) -> SymmetryReport:
    """Find the rotations and reflections (about the origin) that map a point buffer into itself.

    Args:
        points: ``(N, d)`` tensor or array, ``d`` = 2 or 3: the buffer (e.g. end-effector
            positions an agent visited). The transformations fix the origin: centre the buffer
            first if its symmetry centre is elsewhere.
        method: ``"calibrated"`` (default, no parameter to tune) or ``"paper"`` (the paper's
            algorithm exactly: rotations at multiples of ``angle_increment`` about each
            coordinate axis and reflections over each coordinate axis/plane; confidence = the
            fraction of ``num_tests`` random buffer points whose image lies within ``epsilon``
            of a buffer point; accepted iff confidence > ``threshold``).
        epsilon: paper mode tolerance (default 0.1). In calibrated mode, if given, replaces the
            density-adaptive radius by this fixed one.
        threshold: paper mode Delta (default 0.5). In calibrated mode, if given, replaces the
            derived decision threshold.
        num_tests: test points per candidate (paper default 100; calibrated default: up to 2048
            held-out points).
        angle_increment: grid step in radians (the calibrated mode refines it further where the
            buffer's resolution asks for it).
        seed: seed of every random draw: the same seed gives the same report.
        device: where to compute (default: the tensor's own device, else CPU).

    Returns:
        A :class:`SymmetryReport`; ``report.group`` is the exact group found.
    """
    epsilon, threshold, num_tests, inc = _validate(method, epsilon, threshold, num_tests, angle_increment, seed)
    dev = resolve_device(device, points.device if isinstance(points, torch.Tensor) else None)
    pts = as_points(points, device=dev)
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)  # refinement (Adam) is deterministic; this pins anything else
    if method == "paper":
        return _paper(pts, epsilon, threshold, num_tests, inc, gen, seed)
    return _calibrated(pts, epsilon, threshold, num_tests, inc, gen, seed)


# ------------------------------------------------------------------------------------------
def _sweep_family(fam: Family, folds, increment, count) -> FamilyResult:
    """Score a family; ``folds`` is a list of ``(tests, buffer, radius)``, the hits pooled."""
    hits = torch.cat([sweep_hits(tests @ fam.pre.to(tests.dtype).T, buffer, fam.axis, increment, count, radius)
                      for tests, buffer, radius in folds])
    params = torch.arange(count, dtype=torch.float64) * increment
    conf = hits.double().mean(dim=0).cpu()
    mats = fam.matrices(params.to(fam.pre.device)).cpu()
    return FamilyResult(fam.name, fam.kind, params, mats, conf, torch.zeros(count, dtype=torch.bool),
                        fam.describe(params.to(fam.pre.device)))


def _fixed_family(name, kind, mats, conf, describe):
    params = torch.zeros(mats.shape[0], dtype=torch.float64)
    return FamilyResult(name, kind, params, mats.cpu(), conf.double().cpu(),
                        torch.zeros(mats.shape[0], dtype=torch.bool), describe)


def _representatives(families: list[tuple[Family, FamilyResult]], max_gap: int = 0):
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
    # several fully accepted axes would mean SO(3), which Group cannot hold yet: keep the most
    # confident axis (the report's params say how many there were)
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


def _describe_elements(group: Group, test) -> list[dict]:
    out = []
    if not group.is_finite:
        out.append({"kind": "rotation", "axis": None if group.axis is None else group.axis.tolist(),
                    "angle": 0.0, "confidence": None, "matrix": torch.eye(group.dim).tolist(),
                    "continuous": True})
        els = group.discretize(1).elements
    else:
        els = group.elements
    if els.shape[0] > 1:
        conf = test(els[1:])
        for m, c in zip(els[1:], conf.tolist()):
            d = describe_matrix(m)
            out.append({**d, "confidence": c, "matrix": m.tolist()})
    return out


# ------------------------------------------------------------------------------------------
def _paper(pts, epsilon, threshold, num_tests, inc, gen, seed) -> SymmetryReport:
    eps = PAPER_DEFAULTS["epsilon"] if epsilon is None else epsilon
    thr = PAPER_DEFAULTS["threshold"] if threshold is None else threshold
    t = PAPER_DEFAULTS["num_tests"] if num_tests is None else num_tests
    n, d = pts.shape
    dtype = torch.float64 if pts.dtype == torch.float64 else torch.float32
    count = grid_count(inc)
    timings = {}
    t0 = time.perf_counter()

    def draw():
        return pts[torch.randint(n, (t,), generator=gen).to(pts.device)]

    eye = torch.eye(d, dtype=torch.float64, device=pts.device)
    axes = [None] if d == 2 else [eye[i] for i in range(3)]
    results = []
    for axis in axes:
        label = "" if axis is None else " about " + "xyz"[int(axis.argmax())]
        fam = Family("rotation" + label, "rotation", axis, eye)
        results.append((fam, _sweep_family(fam, [(draw(), pts, eps)], inc, count)))
    # reflections over each coordinate axis (2-D) / plane (3-D): negate one coordinate
    flips = torch.stack([torch.diag(torch.where(torch.arange(d) == i, -1.0, 1.0)) for i in range(d)]).double()
    buf = pts.to(dtype)
    try:
        grid = BallGrid(buf, eps)
        within = grid.hits
    except ValueError:  # epsilon tiny next to the buffer's extent: scan directly
        def within(q):
            return scaled_nn_distance(q, buf, eps) <= 1
    tests = torch.stack([draw() for _ in range(d)])  # fresh draws per candidate, (d, T, d)
    moved = torch.einsum("kij,ktj->kti", flips.to(dtype).to(pts.device), tests.to(dtype))
    conf = within(moved).double().mean(dim=1)
    names = (["reflection over the y-axis (x -> -x)", "reflection over the x-axis (y -> -y)"] if d == 2 else
             ["reflection over plane yoz (x -> -x)", "reflection over plane xoz (y -> -y)",
              "reflection over plane xoy (z -> -z)"])
    for i in range(d):
        results.append((None, _fixed_family(names[i], "reflection", flips[i : i + 1], conf[i : i + 1],
                                            [describe_matrix(flips[i])])))
    for _, res in results:
        res.accepted = res.confidence > thr
    timings["test"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    test_pts = draw()

    def test(mats):
        moved = torch.einsum("kij,tj->kti", mats.to(dtype).to(pts.device), test_pts.to(dtype))
        return within(moved).double().mean(dim=1).cpu()

    reps, conts = _representatives(results)
    mats = torch.stack([m for m, _, _ in reps]) if reps else torch.zeros(0, d, d, dtype=torch.float64)
    confs = torch.tensor([c for _, c, _ in reps], dtype=torch.float64)
    group = assemble_group(d, mats, confs, conts[0][1] if conts else None, test, thr, atol=max(inc, 1e-3),
                           strict=True)
    timings["group"] = time.perf_counter() - t0
    params = {"method": "paper", "epsilon": eps, "threshold": thr, "num_tests": t, "angle_increment": inc,
              "seed": seed, "device": str(pts.device), "continuous_axes": len(conts)}
    return SymmetryReport("paper", d, n, params, [r for _, r in results], _describe_elements(group, test),
                          group, timings)


# ------------------------------------------------------------------------------------------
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


def _calibrated(pts, epsilon, threshold, num_tests, inc, gen, seed) -> SymmetryReport:
    n, d = pts.shape
    timings = {}
    t0 = time.perf_counter()
    cal = calibrate(pts, num_tests=num_tests, generator=gen)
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
            results.append((fam, _sweep_family(fam, folds, step, count)))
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
                results.append((fam, _sweep_family(fam, folds, step, count)))
        # the paper's coordinate axes, always (cheap, and what users look for first)
        for axis in _dedupe_axes(main + [eye[i] for i in range(3)])[len(_dedupe_axes(main)):]:
            for fam in spatial_families(axis, kinds=("rotation", "rotoreflection")):
                results.append((fam, _sweep_family(fam, folds, step, count)))
    for _, res in results:
        res.accepted = res.confidence >= cal.threshold
    timings["sweep"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    reps, conts = _representatives(results, max_gap=2)
    mats = torch.stack([m for m, _, _ in reps]) if reps else torch.zeros(0, d, d, dtype=torch.float64)
    confs = torch.tensor([c for _, c, _ in reps], dtype=torch.float64)
    slack = torch.tensor([w for _, _, w in reps], dtype=torch.float64)
    f0 = cal.folds[0]
    sub = f0.tests[: min(512, f0.tests.shape[0])].double()

    def refine_one(m):
        return refine(m.to(pts.device), f0.reference.double(), sub, f0.radius.double())

    test = lambda m: cal.confidence(m.to(pts.device)).double().cpu()  # noqa: E731
    atol = min(0.05, max(1e-3, 2 * cal.median_radius / max(r_rms, 1e-12)))
    cont = None
    if conts:
        cont = conts[0][1] if d == 2 else _refine_axis(conts[0][1], cal, step)
    group = assemble_group(d, mats, confs, cont, test, cal.threshold, atol=atol, slack=slack, refine=refine_one)
    timings["group"] = time.perf_counter() - t0
    params = {"method": "calibrated", "scale": cal.scale, "knn": KNN, "median_radius": cal.median_radius,
              "baseline": cal.baseline, "threshold": cal.threshold, "num_tests": cal.num_tests,
              "reference_points": int(cal.folds[0].reference.shape[0]), "angle_increment": step, "snap_atol": atol,
              "seed": seed, "device": str(pts.device), "epsilon": epsilon}
    return SymmetryReport("calibrated", d, n, params, [r for _, r in results],
                          _describe_elements(group, test), group, timings)


def _rotation_score(axis: torch.Tensor, sub, step: float, count: int) -> float:
    """How well rotations about ``axis`` map the buffer into itself: the mean of the best tenth
    of the rotation family's confidences outside the identity's neighbourhood."""
    fam = spatial_families(axis, kinds=("rotation",))[0]
    conf = _sweep_family(fam, sub, step, count).confidence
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

    def score(u):
        mats = rotation_3d(u.to(ref.device).expand(3, 3), angles.to(ref.device))
        return float(soft_confidence(ref, mats, scale, tests=tests).mean())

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
    thr = decision_threshold(cal.baseline, sub[0][0].shape[0])
    scores = []
    for axis in axes:
        best = 0.0
        for fam in spatial_families(axis, kinds=("rotation",)):
            res = _sweep_family(fam, sub, step, count)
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
