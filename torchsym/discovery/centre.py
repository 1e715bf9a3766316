"""The symmetry centre: the point a buffer's isometries fix, estimated from its convex hull.

Every isometry of a set maps its convex hull onto itself, and with it the hull's centroid (of
area in 2-D, of volume in 3-D): that centroid is a fixed point of every symmetry of the support,
whatever the group, and it does not move with the density (the points' mean does: an explorer
that lingers on one side pulls it there). The buffer's hull is the support's up to sampling, so
its centroid estimates the centre to a fraction of the point spacing; its error comes from the
centroids of disjoint parts at two sizes (:mod:`.parts`), as the frame's does.

A trajectory buffer (``split="blocks"``) can be different: its extremes come in runs (an
explorer that went far out once), and its hull may be lopsided (InvertedPendulum's explored hull
centroid sits 0.06-0.12 off the cart's centre on two seeds of three, and the mirror about it
fails). The points' mean is the fixed point of every symmetry of the *density* (what the
calibrated test checks), with a block-clustered covariance (the ``BLOCKS`` row blocks of the
split) and the Hotelling region of its ``G - 1`` degrees of freedom at level ``MEAN_LEVEL`` (a
mean's error is Gaussian), but it is coarse: on Reacher's explored annulus it is 1-2 standard
errors (0.01) off, more than the test's tolerance, and the rotations about it fail. So the
hull's centroid (its error from parts of whole blocks) is taken when it agrees with the mean
within their errors, the mean when it does not.

The decision, before the group is known: when the origin lies within ``ORIGIN_DISTANCE``
standard errors of the estimate (Mahalanobis) the buffer is taken about the origin exactly (a
buffer centred by construction stays exactly as it is); otherwise about the estimate. The
centroid's error is heavy-tailed (a few hull vertices move it; parts of one buffer share them),
so the usual Gaussian or Hotelling region is too small: over 100 seeds each of eight demo clouds
(square at 300 and 2000 points, triangle, annulus, pinwheel, box, cylinder, cube; seeds
93000-93099) the true centre's distance had its median at 0.8-1.7 (as a correct error gives)
but reached 8.3 (the pinwheel, whose centroid hangs on four arm tips), and a Hotelling region at
level 1e-3 refused the origin on 0-10 % of the buffers. ``ORIGIN_DISTANCE`` sits above all of
them; an offset of that many standard errors (a fraction of the point spacing at thousands of
points) is what the buffer can tell from the origin. On 800 further runs (seeds
95000-95099) none was refused; the largest distance was 7.9.

After the group is known only the directions its elements move are identified (a mirror x -> -x fixes nothing
about y): the centre reported is the point of the group's fixed set nearest the origin,
``P c`` with ``P`` the projector onto the span of the ranges of ``I - g``, snapped onto the
origin when that lies within the same distance in those directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .calibration import BLOCKS as _BLOCKS
from .frame import f_quantile
from .parts import parts_error

__all__ = ["CENTRES", "check_centre", "MEAN_LEVEL", "ORIGIN_DISTANCE", "CentreFit", "centre_params", "fit_centre", "hull_centroid",
           "locate_centre", "moved_directions", "taken_about"]

ORIGIN_DISTANCE = 9.0  # standard errors (Mahalanobis) within which the origin is kept (docstring)
MEAN_LEVEL = 1e-3  # the trajectory mean's region: Hotelling's at this level
# (parts k, partitions) at two sizes: the centroid of a part is one hull, cheap in 2-D and 3-D
_PARTS = (((4, 4), (8, 2)), ((2, 8), (4, 4)))


def hull_centroid(points: np.ndarray) -> np.ndarray | None:
    """The centroid of the convex hull of ``(n, d)`` points (``None`` when it is flat)."""
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415 - see frame.hull_vertices

    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    if points.shape[1] == 2:  # the vertices come in counter-clockwise order
        v = points[hull.vertices]
        x, y = v[:, 0], v[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        area = cross.sum() / 2
        return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)
    apex = points[hull.vertices].mean(axis=0)  # inside the hull: every facet's cone from it
    tri = points[hull.simplices]  # (F, 3, 3)
    vol = np.abs(np.einsum("fi,fi->f", tri[:, 0] - apex, np.cross(tri[:, 1] - apex, tri[:, 2] - apex))) / 6
    return (vol[:, None] * (tri.sum(axis=1) + apex) / 4).sum(axis=0) / vol.sum()


def moved_directions(elements: torch.Tensor) -> torch.Tensor:
    """``(d, r)`` orthonormal basis of the directions the ``(K, d, d)`` elements move: the span
    of the ranges of ``I - g`` (the orthogonal complement of the common fixed subspace)."""
    d = elements.shape[-1]
    if elements.shape[0] == 0:
        return torch.zeros(d, 0, dtype=torch.float64)
    eye = torch.eye(d, dtype=torch.float64)
    stacked = (eye - elements.detach().double().cpu()).reshape(-1, d)  # (K d, d)
    _, s, vh = torch.linalg.svd(stacked, full_matrices=False)
    return vh[s > max(1e-6 * float(s.max()), 1e-300)].T  # (d, 0) when nothing moves


def _inside(delta: torch.Tensor, cov: torch.Tensor, dof: int, kind: str) -> tuple[bool, float]:
    """Whether zero is within the estimate ``delta``'s region (``kind`` ``"hull"``:
    :data:`ORIGIN_DISTANCE` standard errors; ``"mean"``: Hotelling's at :data:`MEAN_LEVEL` with
    ``dof`` degrees of freedom), and its Mahalanobis distance."""
    r = delta.numel()
    if r == 0:
        return True, 0.0
    if dof == 0 or not bool(torch.isfinite(cov).all()):
        return True, 0.0  # no error estimate: the buffer cannot tell the origin from anything
    cov = cov + torch.eye(r, dtype=cov.dtype) * (1e-12 * float(torch.trace(cov)) / r + 1e-300)
    dist = float((delta @ torch.linalg.solve(cov, delta)).clamp_min(0)) ** 0.5
    if kind == "hull":
        return dist <= ORIGIN_DISTANCE, dist
    if dof <= r:
        return True, dist
    limit2 = dof * r / (dof - r + 1) * f_quantile(1 - MEAN_LEVEL, r, dof - r + 1)
    return dist**2 <= limit2, dist


@dataclass
class CentreFit:
    """The hull centroid of a buffer and its error.

    Attributes:
        estimate: ``(d,)`` the centroid (``None`` for a flat buffer: no hull).
        kind: ``"hull"`` (the hull's centroid) or ``"mean"`` (the points' mean, a trajectory buffer).
        covariance: ``(d, d)`` its covariance (``inf`` when the buffer was too small to cut).
        dof: degrees of freedom of the covariance (0 without one).
        origin_inside: the origin lies within the estimate's region (module docstring).
        distance: the origin's Mahalanobis distance from the estimate.
    """

    estimate: torch.Tensor | None
    covariance: torch.Tensor
    dof: int
    origin_inside: bool
    distance: float
    kind: str = "hull"

    def settle(self, elements: torch.Tensor) -> dict:
        """The centre of the group ``elements`` (``(K, d, d)``): ``{"centre", "stderr", "snapped",
        "distance", "directions"}``, ``centre`` the point of the fixed set nearest the origin
        (a list), ``stderr`` per moved direction (``None`` without an estimate)."""
        basis = moved_directions(elements)
        d = self.covariance.shape[0]
        out = {"centre": [0.0] * d, "stderr": None, "snapped": True, "distance": 0.0, "directions": basis.shape[1]}
        if self.estimate is None or basis.shape[1] == 0:
            return out
        c = basis.T @ self.estimate
        cov = basis.T @ self.covariance @ basis
        inside, dist = _inside(c, cov, self.dof, self.kind)
        se = torch.diagonal(cov).clamp_min(0).sqrt()
        out["stderr"] = [float(v) for v in se] if bool(torch.isfinite(se).all()) else None
        out["distance"] = dist
        if not inside:
            out.update(centre=(basis @ c).tolist(), snapped=False)
        return out


def _hull_fit(pts: torch.Tensor, generator: torch.Generator, blocks: torch.Tensor | None) -> CentreFit | None:
    """The hull's centroid and its error from parts (whole blocks with ``blocks``), computed on
    the buffer moved to its mean and scaled to unit RMS radius (Qhull's tolerances are absolute)."""
    n, d = pts.shape
    mean = pts.mean(dim=0)
    scale = float((pts - mean).pow(2).sum(dim=1).mean().sqrt())
    if not scale > 0:
        return None
    arr = ((pts - mean) / scale).numpy()
    est = hull_centroid(arr)
    if est is None:
        return None

    def part(rows):
        c = hull_centroid(arr[rows.numpy()])
        return None if c is None else torch.from_numpy(c)

    err = parts_error(n, _PARTS, part, d, generator=generator, blocks=blocks, min_rows=4 * d)
    estimate = mean + scale * torch.from_numpy(est)
    cov = err.covariance * scale**2
    return CentreFit(estimate, cov, err.dof, *_inside(estimate, cov, err.dof, "hull"))


def _mean_fit(pts: torch.Tensor, blocks: torch.Tensor) -> CentreFit | None:
    """The points' mean with its block-clustered covariance (``G - 1`` degrees of freedom)."""
    n, d = pts.shape
    ids, inv = torch.unique(blocks.cpu(), return_inverse=True)
    g = ids.numel()
    if g < d + 2:
        return None
    sums = torch.zeros(g, d, dtype=torch.float64).index_add_(0, inv, pts)
    counts = torch.zeros(g, dtype=torch.float64).index_add_(0, inv, torch.ones(n, dtype=torch.float64))
    mean = sums.sum(dim=0) / n
    resid = sums - counts[:, None] * mean  # per block: sum of (x - mean)
    cov = g / (g - 1) * resid.T @ resid / n**2
    return CentreFit(mean, cov, g - 1, *_inside(mean, cov, g - 1, "mean"), "mean")


def fit_centre(points: torch.Tensor, *, generator: torch.Generator, blocks: torch.Tensor | None = None) -> CentreFit:
    """The centre estimate of the ``(n, d)`` buffer and whether the origin lies within its region.

    Without ``blocks``: the hull's centroid. With ``blocks`` (``(n,)`` block of each row of a
    trajectory buffer): the hull's centroid when it agrees with the block-clustered mean (the
    two estimates' difference inside the mean's region, with both covariances), else the mean (a
    lopsided hull: module docstring). Reported in the buffer's own coordinates.
    """
    pts = points.detach().double().cpu()
    d = pts.shape[1]
    none = CentreFit(None, torch.full((d, d), float("inf"), dtype=torch.float64), 0, True, 0.0)
    hull = _hull_fit(pts, generator, blocks)
    if blocks is None:
        return hull or none
    mean = _mean_fit(pts, blocks)
    if mean is None or hull is None:
        return hull or mean or none
    if hull.dof and _inside(hull.estimate - mean.estimate, hull.covariance + mean.covariance, mean.dof, "mean")[0]:
        return hull
    return mean


CENTRES = ("auto",)  # besides None (the origin) and a point


def locate_centre(points: torch.Tensor, centre, seed: int, split: str) -> tuple[CentreFit | None, torch.Tensor | None]:
    """``(fit, origin)``: the centre fit (``centre="auto"``, else ``None``) and the point the
    buffer is taken about (``None``: the origin, the points left exactly as they are).

    The fit draws from its own generator (seeded from ``seed``), so that a buffer taken about the
    origin sees the same random draws, and gives the same report, as without the centre step.
    """
    if centre is None:
        return None, None
    if not isinstance(centre, str):
        return None, torch.as_tensor(centre, dtype=torch.float64)
    gen = torch.Generator().manual_seed((seed ^ 0x63656E74) % 2**63)
    n = points.shape[0]
    blocks = torch.arange(n) * _BLOCKS // n if split == "blocks" and n >= 2 * _BLOCKS else None
    fit = fit_centre(points, generator=gen, blocks=blocks)
    return fit, (None if fit.estimate is None or fit.origin_inside else fit.estimate)


def taken_about(points: torch.Tensor, origin: torch.Tensor | None) -> torch.Tensor:
    """``points - origin`` in the points' own dtype and device (the points themselves for ``None``)."""
    if origin is None:
        return points
    return (points.double() - origin.to(points.device)).to(points.dtype)


def centre_params(centre, fit: CentreFit | None, origin: torch.Tensor | None, group) -> dict:
    """The report's ``params["centre"]``: ``mode`` (``"auto"``, ``"given"``, ``"origin"``),
    ``centre`` (a list; ``None`` for the trivial group), and for ``"auto"`` the ``estimate``, its
    ``stderr`` per direction the group moves, ``snapped`` (onto the origin) and ``distance``."""
    d = group.dim
    trivial = group.is_finite and group.order == 1
    if centre is None:
        return {"mode": "origin", "centre": None if trivial else [0.0] * d}
    if fit is None:
        return {"mode": "given", "centre": None if trivial else origin.tolist()}
    out = {"mode": "auto", "estimator": fit.kind, "estimate": None if fit.estimate is None else fit.estimate.tolist(),
           "origin_inside": fit.origin_inside, "working": [0.0] * d if origin is None else origin.tolist()}
    if trivial:
        return {**out, "centre": None, "stderr": None, "snapped": False, "distance": None, "directions": 0}
    elements = group.elements if group.is_finite else group.discretize(8).elements
    settled = fit.settle(elements)
    if origin is None:  # tested about the origin, which the estimate allowed: the centre is the origin
        settled.update(centre=[0.0] * d, snapped=True)
    return {**out, **settled}


def check_centre(centre, d: int):
    """``"auto"``, ``None`` or a finite ``(d,)`` float64 tensor; anything else is refused."""
    if centre is None or (isinstance(centre, str) and centre in CENTRES):
        return centre
    if isinstance(centre, str):
        raise ValueError(f"centre must be one of {CENTRES}, None or a point of {d} numbers, got {centre!r}")
    try:
        c = torch.as_tensor(centre, dtype=torch.float64).detach().cpu()
    except (TypeError, ValueError, RuntimeError):
        raise TypeError(f"centre must be one of {CENTRES}, None or a point of {d} numbers, got {centre!r}") from None
    if c.shape != (d,):
        raise ValueError(f"centre must be a point of {d} numbers for a {d}-D buffer, got shape {tuple(c.shape)}")
    if not bool(torch.isfinite(c).all()):
        raise ValueError(f"centre must be finite, got {c.tolist()}")
    return c
