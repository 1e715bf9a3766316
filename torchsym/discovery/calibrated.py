"""``method="calibrated"``: tolerance and threshold from the buffer, a search beyond the axes."""

from __future__ import annotations

import dataclasses
import math
import time

import torch

from ..transforms import describe_matrix, perpendicular, rotation_3d
from ..groups import Group
from .assemble import assemble_group, remembering
from .calibration import ALPHA, BLOCKS, KNN, Calibration, Judgement, calibrate, decision_threshold
from .centre import centre_params, locate_centre, taken_about
from .frame import orient_group
from .support import support_check
from .candidates import Family, grid_count, planar_families, spatial_families, symmetry_axis
from .nearest import ScaledNearest
from .report import FamilyResult, SymmetryReport
from .scoring import describe_elements, point_sample, representatives, sweep_family
from .soft import kernel_weights, refine
from .working import MAX_POINTS, working_set

__all__ = ["calibrated_discover"]

_MAX_GRID = 4096
_FULL_REJECTED = 0.02  # at most this share of a rotation family's angles rejected: tried as continuous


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


def _unit(pts: torch.Tensor) -> tuple[torch.Tensor, float]:
    """``pts`` divided by their RMS norm, and that norm: every step is then the same for ``c * X``
    whatever ``c`` (the maps fix the origin), and no distance over- or underflows."""
    scale = float(pts.double().norm(dim=1).pow(2).mean().sqrt())
    return (pts.double() / scale).to(pts.dtype), scale


def calibrated_discover(pts, epsilon, threshold, num_tests, inc, gen, seed, split="random",
                        centre="auto", max_points: int | None = MAX_POINTS) -> SymmetryReport:
    given = pts
    t0 = time.perf_counter()
    work, distinct = working_set(given, max_points, gen)
    if distinct < 4:
        raise ValueError(f"points has {distinct} distinct row(s) among {given.shape[0]}: need at least 4 distinct points")
    centre_fit, origin = locate_centre(work, centre, seed, split)
    centre_time = time.perf_counter() - t0
    pts, unit = _unit(taken_about(work, origin))
    if epsilon is not None:
        epsilon = epsilon / unit
    n, d = pts.shape
    timings = {"centre": centre_time}
    t0 = time.perf_counter()
    cal = calibrate(pts, num_tests=num_tests, generator=gen, split=split)
    if epsilon is not None:  # a fixed radius instead of the adaptive one
        cal = cal.with_fixed_radius(epsilon)
    if threshold is not None:  # the plain rule confidence >= threshold instead of the three-way one
        cal = cal.with_fixed_threshold(threshold)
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
    judged = remembering(lambda m: _bounds(cal.judge(m.to(pts.device))))

    def test(m):  # the lower bound: accepted iff >= cal.threshold
        return judged(m)[:, 1] if m.shape[0] else torch.zeros(0, dtype=torch.float64)

    spherical = None
    if d == 2:
        for fam in planar_families(device=pts.device):
            results.append((fam, sweep_family(fam, folds, step, count, cal.judge_hits)))
    else:
        found = symmetry_axis(pts, generator=gen)
        eye = torch.eye(3, dtype=torch.float64, device=pts.device)
        if found is not None:
            axis, spread = found
            main = [_sharpen_axis(axis.to(pts.device), spread, cal, step, count)]
        else:
            main = _screen_axes(cal, step, count)
        axes = _dedupe_axes(main)
        swept = {}
        if found is None and len(axes) >= 2:
            # isotropic moments: a ball is possible. The rotations about the two best axes first;
            # both (nearly) full and SO(3) passing, the other families can add nothing
            for i in (0, 1):
                fam = spatial_families(axes[i], kinds=("rotation",))[0]
                swept[i] = (fam, sweep_family(fam, folds, step, count, cal.judge_hits))
            if all(_nearly_full(res) for _, res in swept.values()):
                spherical = _spherical([(1.0, axes[0]), (1.0, axes[1])], test, cal.threshold)
        if spherical is not None:
            results = list(swept.values())
        else:
            for i, axis in enumerate(axes):
                for fam in spatial_families(axis):
                    if fam.kind == "rotation" and i in swept:
                        results.append(swept[i])
                    else:
                        results.append((fam, sweep_family(fam, folds, step, count, cal.judge_hits)))
            # the paper's coordinate axes, always (cheap, and what users look for first)
            for axis in _dedupe_axes(main + [eye[i] for i in range(3)])[len(axes):]:
                for fam in spatial_families(axis, kinds=("rotation", "rotoreflection")):
                    results.append((fam, sweep_family(fam, folds, step, count, cal.judge_hits)))
    timings["sweep"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # a rotation family refuted almost nowhere on the circle is tried as a continuous group even
    # where single grid angles stayed undecided: its checked turns, each accepted, decide.
    # "Almost": each of thousands of angles is rejected by chance at rate ALPHA.
    loose = [(fam, dataclasses.replace(res, accepted=torch.ones_like(res.accepted))
              if fam is not None and fam.kind == "rotation" and not bool(res.accepted.all())
              and _nearly_full(res)
              else res) for fam, res in results]
    reps, conts = representatives(loose, max_gap=2)
    mats = torch.stack([m for m, _, _ in reps]) if reps else torch.zeros(0, d, d, dtype=torch.float64)
    confs = torch.tensor([c for _, c, _ in reps], dtype=torch.float64)
    slack = torch.tensor([w for _, _, w in reps], dtype=torch.float64)
    f0 = cal.folds[0]
    sub = f0.tests[: min(512, f0.tests.shape[0])].double()

    def refine_one(m):
        return refine(m.to(pts.device), f0.reference.double(), sub, f0.radius.double())

    atol = min(0.05, max(1e-3, 2 * cal.median_radius / max(r_rms, 1e-12)))
    cont = None
    if conts:
        cont = conts[0][1] if d == 2 else _refine_axis(conts[0][1], cal, step)
    bounds = None if cal.z == 0 else (lambda m: judged(m)[:, 1:] if m.shape[0] else torch.zeros(0, 2))
    group = spherical if spherical is not None else (_spherical(conts, test, cal.threshold) if d == 3 else None)
    if group is None:
        group = assemble_group(d, mats, confs, cont, test, cal.threshold, atol=atol, slack=slack,
                               refine=refine_one, bounds=bounds)
    timings["group"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    blocks = torch.arange(n) * BLOCKS // n if cal.split == "blocks" else None  # as calibrate's split
    group, frame = orient_group(group, pts, test, cal.threshold, generator=gen, blocks=blocks, bounds=bounds)
    timings["frame"] = time.perf_counter() - t0
    # i.i.d. buffers only: a trajectory buffer's extremes come in runs (an explorer that went far
    # out once), and its hull's growth has too heavy a tail for the check (support.py)
    t0 = time.perf_counter()
    support = None if threshold is not None or cal.split == "blocks" else support_check(group, pts, generator=gen)
    timings["support"] = time.perf_counter() - t0
    refused = None
    if support is not None and not support["passed"]:  # the hull refutes it: nothing is shown
        refused, group, frame = group, Group.trivial(d), None
    params = {"method": "calibrated", "scale": cal.scale, "knn": KNN, "median_radius": cal.median_radius * unit,
              "baseline": cal.baseline, "threshold": cal.threshold, "num_tests": cal.num_tests,
              "reference_points": int(cal.folds[0].reference.shape[0]), "angle_increment": step, "snap_atol": atol,
              "seed": seed, "device": str(pts.device), "epsilon": None if epsilon is None else epsilon * unit,
              "split": cal.split, "distinct_points": distinct, "duplicates": given.shape[0] - distinct,
              "working_points": n,
              "design_effect": cal.deff, "frame": _frame_params(frame), **_decision_params(cal, judged),
              "support": None if support is None else {**support, "group": None if refused is None else refused.name}}
    elements = describe_elements(group, test)
    for e in elements:  # the point estimate as the confidence, the bound beside it
        if e.get("confidence") is not None:
            c, lo, hi = judged(torch.tensor(e["matrix"], dtype=torch.float64)[None])[0].tolist()
            e.update(confidence=c, lower=lo, upper=hi)
    centre_info = centre_params(centre, centre_fit, origin, group)
    # the undecided candidates are judged about the centre the report states: the buffer was taken
    # about the working point, and the group's elements fix the difference, other candidates not
    # (a thin band's y -> 2c - y about its middle is no candidate about a centre on the x axis)
    shift = None
    if origin is not None and centre_info.get("centre") is not None:
        shift = ((torch.tensor(centre_info["centre"], dtype=torch.float64) - origin) / unit).to(pts.device)
    undecided = _undecided(results, group, judged, cal, atol, n, shift)
    if frame is not None:
        for e in elements:
            err = frame["fit"].element_stderr(torch.tensor(e["matrix"], dtype=torch.float64))
            e["stderr"] = err if math.isfinite(err) else None  # JSON has no infinity
    params["centre"] = centre_info
    return SymmetryReport("calibrated", d, given.shape[0], params, [r for _, r in results],
                          elements, group, timings, point_sample(given, gen), undecided)


def _nearly_full(res: FamilyResult) -> bool:
    """Rejected on at most ``_FULL_REJECTED`` of the circle (each of thousands of angles is
    rejected by chance at rate ALPHA)."""
    return float((~(res.accepted | res.undecided)).double().mean()) <= _FULL_REJECTED


# A turn taking the frame of the found axes to one no shape's symmetry axes are likely to share:
# about (1, phi, phi^2) by 1 radian (phi the golden ratio), both generic
_PHI = (1 + math.sqrt(5)) / 2
_GENERIC_TURN = rotation_3d(torch.tensor([1.0, _PHI, _PHI**2], dtype=torch.float64), [1.0])[0]


def _spherical(conts, test, threshold: float) -> Group | None:
    """SO(3) or O(3) when rotations about two different axes were accepted over the whole circle
    and the rotations of the octahedral group each pass in a frame turned generically away from
    those axes; O(3) when its improper coset passes too. ``None`` otherwise (one axis at most).

    The frame matters although SO(3) has no preferred one: in the frame of the axes found, the
    octahedral rotations are a cube's own symmetries, and a small buffer of a cube, whose
    rotations about its axes are undecided between the quarter turns (so "nearly full"), would
    pass them and come out O(3)."""
    axes = [a for _, a in conts if a is not True]
    pair = next(((a, b) for i, a in enumerate(axes) for b in axes[:i] if abs(float(a @ b)) < 0.9), None)
    if pair is None:
        return None
    a0, a1 = (a.detach().double().cpu() for a in pair)
    a0 = a0 / a0.norm()
    a1 = a1 - (a1 @ a0) * a0
    a1 = a1 / a1.norm()
    frame = torch.stack([a0, a1, torch.linalg.cross(a0, a1)], 1) @ _GENERIC_TURN
    full = frame @ Group.o3().discretize(24).elements @ frame.T  # Oh: the identity first, then O's rest
    proper = torch.linalg.det(full) > 0
    if not bool((test(full[proper][1:]) >= threshold).all()):
        return None
    return Group.o3() if bool((test(full[~proper]) >= threshold).all()) else Group.so3()


def _bounds(j: Judgement) -> torch.Tensor:
    return torch.stack([j.confidence, j.lower, j.upper], 1).double().cpu()


def _decision_params(cal: Calibration, judged) -> dict:
    """What the report states about the decision: its margin, error rates and power."""
    if cal.z == 0:  # a user's fixed threshold: no interval, no guarantee
        return {"margin": None, "alpha": None, "decisions": len(judged.seen)}
    # under the floor variance (a Bernoulli excess of the margin), a candidate whose excess is
    # margin + 2 z se is rejected with probability 1 - ALPHA: the smallest excess the buffer refutes
    se = math.sqrt(cal.margin * (1 - cal.margin) * max(cal.deff, 1.0) / cal.num_tests)
    return {"margin": cal.margin, "alpha": ALPHA, "z": cal.z,
            "support_baseline": cal.support_baseline, "support_effective_tests": cal.effective_tests,
            "detectable_excess": cal.margin + 2 * cal.z * se, "decisions": len(judged.seen)}


_MAX_UNDECIDED = 12


def _undecided(results, group, judged, cal: Calibration, atol: float, n: int,
               shift: torch.Tensor | None = None) -> list[dict]:
    """The candidates outside ``group`` that the buffer neither accepts nor rejects.

    The peaks of every family's confidence over its not-rejected angles (a run of undecided
    angles can cover most of the circle on a small buffer: its centre means nothing, its peaks
    are where elements would be), outside the group, judged again as matrices: those whose own
    interval straddles the threshold, and those accepted alone whose closure with the group was
    not (an element of it undecided). Each with the points that would decide it
    (:meth:`Calibration.tests_needed`, scaled from tests to points). ``shift``: the stated centre
    minus the working one (the buffer's coordinates, scaled): each candidate is judged about it.
    """
    if cal.z == 0:
        return []

    def bounds(m):  # (confidence, lower, upper) of one matrix, about the stated centre
        if shift is None or not bool(shift.any()):
            return judged(m[None])[0].tolist()
        eye = torch.eye(m.shape[-1], dtype=torch.float64, device=shift.device)
        return _bounds(cal.judge(m[None].to(shift.device), ((eye - m.to(shift.device)) @ shift)[None]))[0].tolist()

    mats = []
    if group.is_finite:
        members = group.elements
        member_upper = judged(members)[:, 2]
    for fam, res in results:
        for i in _peaks(res.confidence, res.accepted | res.undecided).tolist():
            m = res.matrices[i].double()
            if fam is not None and fam.kind == "rotation" and min(i, res.confidence.numel() - i) <= _PEAK_WINDOW:
                continue  # the identity's own neighbourhood
            if not group.is_finite:
                if not group.contains(m, atol=_NEAR):
                    mats.append(m)
                continue
            # a shoulder of an element's band: near it and no better than it can be
            dist = (members - m).abs().amax(dim=(1, 2))
            j = int(dist.argmin())
            if float(dist[j]) < _NEAR and float(res.confidence[i]) <= float(member_upper[j]):
                continue
            mats.append(m)
    out: list[dict] = []
    for m in mats:
        if any(float((m - torch.tensor(o["matrix"], dtype=torch.float64)).abs().max()) < 1e-6 for o in out):
            continue
        c, lo, hi = bounds(m)
        if hi < cal.threshold:
            continue  # rejected as a matrix (a band centre between two undecided angles)
        verdict = Judgement(torch.tensor([c]), torch.tensor([lo]), torch.tensor([hi]), cal.threshold)
        tests = float(cal.tests_needed(verdict)[0]) if bool(verdict.undecided[0]) else None
        points = None if tests is None or not math.isfinite(tests) else math.ceil(tests * n / cal.num_tests)
        out.append({**describe_matrix(m), "confidence": c, "lower": lo, "upper": hi, "matrix": m.tolist(),
                    "decision": "undecided" if tests is not None else "closure undecided",
                    "points_needed": points})
    out.sort(key=lambda e: -e["upper"])
    return out[:_MAX_UNDECIDED]


_NEAR = math.sin(math.radians(20))  # max-abs entries: 10 degrees of a mirror line, 20 of a rotation
_PEAK_WINDOW = 4  # grid angles each side: a peak is the best in its window (about two tolerance widths)


def _peaks(conf: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Indices of the circular local maxima of ``conf`` within ``mask``, best first (a plateau:
    its first index)."""
    n = conf.numel()
    if n == 0 or not bool(mask.any()):
        return torch.zeros(0, dtype=torch.long)
    w = min(_PEAK_WINDOW, (n - 1) // 2)
    c = conf.double()
    padded = torch.cat([c[n - w:], c, c[:w]]) if w else c
    best = padded.unfold(0, 2 * w + 1, 1).max(dim=1).values if w else c
    earlier = torch.stack([torch.roll(c, k) == c for k in range(1, w + 1)]).any(0) if w else torch.zeros_like(mask)
    peak = mask & (c >= best) & ~earlier
    idx = peak.nonzero().flatten()
    return idx[torch.argsort(c[idx], descending=True)]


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
