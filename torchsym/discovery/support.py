"""The support check: a group must map the buffer's convex hull into (nearly) itself.

The calibrated test weighs each test point by the density of the buffer around it; a shape
whose points crowd into a symmetric core (a square with 90 % of them in a central disc) can
pass it with the core's symmetry while the sparse rim refutes it, and the rim's points are too
few and too far apart for the point test to see. Their convex hull sees them: under a true
symmetry the copies ``g X`` of the buffer are samples of the same support, so the hull of all
of them grows only by what the buffer's own hull falls short of the support (more samples
reach further); under a false one they stick out of it.

The statistic: ``excess = vol(hull(X u g1 X u ...)) / vol(hull(X)) - 1`` over the group's
elements (a continuous group's discretised, :data:`TURNS`), against ``sampling = vol(hull(X)) /
mean vol(hull(half of X)) - 1``, how much the hull grows from half of the buffer to all of it
(:data:`SPLITS` random splits in two). With n points the hull's shortfall scales
like ``log n / n`` (polygons) to ``n^(-2/3)`` (smooth shapes), so a true group's excess, the
growth from n to ``|G| n`` samples, stays below about 1.7 times ``sampling`` for large n. Small
buffers spread wider: over 728 runs of the thirteen demo clouds with a known group (200 to 4000
points, axis-aligned and turned, seeds no test uses) the largest ratio of the group found was
4.6 (a 200-point band) and none exceeded :data:`LIMIT` (a false refusal rate below about 0.4 %
at 95 % confidence, by the rule of three). A group whose ratio exceeds it is refused: the result
is the trivial group, reported as not conclusive. A square with 90 % of its 2000 points in a
central disc gives ratios of 6 to 13 for the disc's O(2); with 97 % (60 rim points) 2 to 6,
mostly not refused.

Only for i.i.d. buffers (``split="random"``): a trajectory buffer's extremes come in runs (an
explorer that went far out once), and its ratio has a heavier tail (InvertedPendulum's true
mirror reached 4.0 on one of 60 explored buffers, with halves of row blocks as the sampling
estimate).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from torchsym.groups import Group

from .frame import hull_vertices, union_volume

__all__ = ["LIMIT", "MAX_POINTS", "SPLITS", "TURNS", "support_check"]

LIMIT = 5.0  # ratio of the hull's growth under the group to its growth from half the buffer
SPLITS = 8  # random halves (pairs) for the sampling estimate
TURNS = 16  # a continuous group's rotations per coset in the check
MAX_POINTS = 20_000  # a larger buffer is checked on a random subset of this many points (hulls cost n log n)


def _volume(points: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415 - see frame.hull_vertices

    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def _halves(n: int, generator: torch.Generator) -> list[np.ndarray]:
    out = []
    for _ in range(SPLITS):
        perm = torch.randperm(n, generator=generator).numpy()
        out += [perm[: n // 2], perm[n // 2 :]]
    return out


def support_check(group: Group, points: torch.Tensor, *, generator: torch.Generator) -> dict | None:
    """``{"excess", "sampling", "ratio", "limit", "passed"}`` of ``group`` on the ``(n, d)``
    buffer, or ``None`` when there is nothing to check (the trivial group, a flat buffer)."""
    if group.is_finite and group.order == 1:
        return None
    pts = points.detach().double().cpu()
    if pts.shape[0] > MAX_POINTS:
        pts = pts[torch.randperm(pts.shape[0], generator=generator)[:MAX_POINTS]]
    hull = hull_vertices(pts)
    if hull is None:
        return None
    elements = (group if group.is_finite else group.discretize(TURNS)).elements[1:].numpy()
    volume = _volume(hull)
    halves = [_volume(pts.numpy()[rows]) for rows in _halves(pts.shape[0], generator)]
    half = float(np.mean(halves)) if halves else 0.0
    if not (volume > 0 and half > 0):
        return None
    excess = union_volume(hull, elements, np.eye(pts.shape[1])) / volume - 1
    sampling = max(volume / half - 1, 1e-12)
    ratio = excess / sampling
    return {"excess": excess, "sampling": sampling, "ratio": ratio if math.isfinite(ratio) else None,
            "limit": LIMIT, "passed": bool(ratio <= LIMIT)}
