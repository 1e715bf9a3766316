"""A buffer that keeps coverage: subsample a point stream to ``k`` points spread over its extent.

The paper (Sec. III-A) holds that "a well crafted subset with wide coverage" serves discovery
better than storing everything: an exploration stream is dense where the agent lingers (near
the reset pose) and sparse at the edges of the workspace, and the membership test only asks
whether an image lies *near some* buffer point. Two tools:

* :func:`voxel_downsample` keeps the first point of each occupied voxel (de-duplication: a
  cluster of near-identical points becomes one);
* :func:`farthest_point_subsample` greedily adds the point farthest from those already kept
  (the classic 2-approximation of the ``k``-centre problem): it keeps the extremes and
  minimises the covering radius.

:func:`coverage_subsample` combines them (what :func:`torchsym.envs.collect` uses) and
:func:`coverage` reports how well a buffer covers its bounding box / a reference stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

__all__ = [
    "voxel_downsample",
    "farthest_point_subsample",
    "coverage_subsample",
    "coverage",
    "Coverage",
]

# Above this many kept points the O(N k) greedy farthest-point pass gets slow (seconds);
# coverage_subsample then uses a voxel grid sized to give about k occupied voxels instead.
FPS_MAX_POINTS = 20_000


def _as_2d(points) -> torch.Tensor:
    pts = torch.as_tensor(points)
    if pts.dim() != 2 or pts.shape[0] == 0:
        raise ValueError(f"points must have shape (N, d) with N >= 1, got {tuple(pts.shape)}")
    if not pts.is_floating_point():
        pts = pts.to(torch.get_default_dtype())
    return pts


def _voxel_keys(pts: torch.Tensor, voxel: float) -> torch.Tensor:
    """``(N,)`` voxel id of each point (ids are dense: 0 .. occupied - 1)."""
    cells = torch.floor((pts - pts.amin(0)) / voxel).to(torch.int64)
    sizes = cells.amax(0) + 1
    if float(torch.prod(sizes.double())) < 2.0 ** 62:  # one int64 key a point: a fast 1-D unique
        strides = torch.cumprod(torch.cat([sizes.new_ones(1), sizes[:-1]]), 0)
        return torch.unique((cells * strides).sum(1), return_inverse=True)[1]
    return torch.unique(cells, dim=0, return_inverse=True)[1]


def voxel_downsample(points, voxel: float) -> torch.Tensor:
    """Indices (ascending) of the first point in each occupied cubic voxel of side ``voxel``.

    Args:
        points: ``(N, d)`` points.
        voxel: voxel side, > 0, in the points' units; the grid starts at the bounding box's
            low corner.

    Returns:
        ``(M,)`` int64 indices into ``points``, ``M`` = the number of occupied voxels.
    """
    pts = _as_2d(points)
    if not (isinstance(voxel, (int, float)) and voxel > 0 and math.isfinite(voxel)):
        raise ValueError(f"voxel must be a finite number > 0, got {voxel!r}")
    inverse = _voxel_keys(pts, float(voxel))
    n = pts.shape[0]
    first = torch.full((int(inverse.max()) + 1,), n, dtype=torch.int64)
    first.scatter_reduce_(0, inverse, torch.arange(n), reduce="amin")
    return torch.sort(first).values


def farthest_point_subsample(points, k: int) -> torch.Tensor:
    """Indices of ``k`` points chosen by greedy farthest-point sampling.

    Starts from the point farthest from the centroid (deterministic, no randomness), then
    repeatedly adds the point whose distance to the kept set is largest. After ``k`` picks
    every input point lies within the covering radius ``r_k`` of a kept point, and ``r_k`` is at
    most twice the best possible for ``k`` centres. Cost ``O(N k)``.

    Returns:
        ``(min(k, N),)`` int64 indices in pick order.
    """
    pts = _as_2d(points).to(torch.float64)
    n = pts.shape[0]
    if not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    k = min(k, n)
    picked = torch.empty(k, dtype=torch.int64)
    start = int(((pts - pts.mean(0)) ** 2).sum(1).argmax())
    picked[0] = start
    dist = ((pts - pts[start]) ** 2).sum(1)
    for i in range(1, k):
        nxt = int(dist.argmax())
        picked[i] = nxt
        torch.minimum(dist, ((pts - pts[nxt]) ** 2).sum(1), out=dist)
    return picked


def coverage_subsample(points, k: int, *, generator: torch.Generator | None = None) -> torch.Tensor:
    """``k`` of ``points`` (or all, if there are fewer) with wide coverage, as a tensor.

    Exact duplicates are dropped first; for ``k <= FPS_MAX_POINTS`` the rest are chosen by
    :func:`farthest_point_subsample`; above that a voxel grid is sized by bisection to hold at
    least ``k`` occupied voxels, one point per voxel is kept and ``k`` of those are drawn at
    random (``generator``). Rows keep their stream order.
    """
    pts = _as_2d(points)
    if not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    if pts.shape[0] <= k:
        return pts.clone()
    _, inverse = torch.unique(pts, dim=0, return_inverse=True)
    first = torch.full((int(inverse.max()) + 1,), pts.shape[0], dtype=torch.int64)
    first.scatter_reduce_(0, inverse, torch.arange(pts.shape[0]), reduce="amin")
    uniq = torch.sort(first).values
    if uniq.numel() <= k:
        return pts[uniq].clone()
    cand = pts[uniq]
    if k <= FPS_MAX_POINTS:
        keep = farthest_point_subsample(cand, k)
    else:
        extent = float((cand.amax(0) - cand.amin(0)).max())
        lo, hi = 0.0, max(extent, 1e-12)  # voxel = hi -> 1 voxel; voxel -> 0 -> all points
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if voxel_downsample(cand, mid).numel() >= k:
                lo = mid
            else:
                hi = mid
        vox = voxel_downsample(cand, lo) if lo > 0 else torch.arange(cand.shape[0])
        keep = vox[torch.randperm(vox.numel(), generator=generator)[:k]]
    return cand[torch.sort(keep).values].clone()


@dataclass(frozen=True)
class Coverage:
    """How well a buffer covers space.

    Attributes:
        num_points: rows in the buffer.
        low, high: the bounding box, ``(d,)`` each.
        bins: cells per axis of the occupancy grid (1 on an axis of zero extent).
        occupied_fraction: occupied grid cells / all cells of the bounding box.
        occupied_cells: the number of occupied cells.
        covering_radius: ``max over reference points of the distance to the nearest buffer
            point`` (``None`` without a reference): every reference point is that close to the
            buffer.
        mean_nn_distance: mean distance from a buffer point to its nearest other buffer point.
    """

    num_points: int
    low: tuple
    high: tuple
    bins: tuple
    occupied_fraction: float
    occupied_cells: int
    covering_radius: float | None
    mean_nn_distance: float


def _min_dist(a: torch.Tensor, b: torch.Tensor, *, exclude_self: bool = False) -> torch.Tensor:
    """``(len(a),)`` distance from each row of ``a`` to its nearest row of ``b`` (to its nearest
    *other* row when ``a is b`` and ``exclude_self``): a k-d tree (scipy) if installed, else
    chunked ``torch.cdist``."""
    try:
        from scipy.spatial import cKDTree
    except ImportError:
        cKDTree = None
    if cKDTree is not None:
        d, _ = cKDTree(b.numpy()).query(a.numpy(), k=2 if exclude_self else 1)
        return torch.from_numpy(d[:, 1] if exclude_self else d)
    out = torch.empty(a.shape[0], dtype=a.dtype)
    chunk = 2048
    for s in range(0, a.shape[0], chunk):
        d = torch.cdist(a[s:s + chunk], b)
        if exclude_self:
            idx = torch.arange(s, min(s + chunk, a.shape[0]))
            d[idx - s, idx] = math.inf
        out[s:s + chunk] = d.min(1).values
    return out


def coverage(points, *, bins: int = 20, reference=None) -> Coverage:
    """Coverage report of a buffer.

    Args:
        points: ``(N, d)`` buffer.
        bins: cells per axis of the occupancy grid over the bounding box (``bins ** d`` cells).
        reference: optional ``(M, d)`` stream the buffer was taken from (e.g. the raw
            exploration points); gives the covering radius.
    """
    pts = _as_2d(points).to(torch.float64)
    if not isinstance(bins, int) or bins < 1:
        raise ValueError(f"bins must be an int >= 1, got {bins!r}")
    low, high = pts.amin(0), pts.amax(0)
    extent = high - low
    per_axis = torch.where(extent > 0, torch.full_like(extent, bins), torch.ones_like(extent))
    per_axis = per_axis.to(torch.int64)
    scaled = (pts - low) / torch.where(extent > 0, extent, torch.ones_like(extent))
    cells = torch.minimum((scaled * per_axis).to(torch.int64), per_axis - 1)
    occupied = int(torch.unique(cells, dim=0).shape[0])
    total = int(torch.prod(per_axis))
    radius = None
    if reference is not None:
        ref = _as_2d(reference).to(torch.float64)
        if ref.shape[1] != pts.shape[1]:
            raise ValueError(f"reference has d = {ref.shape[1]}, points have d = {pts.shape[1]}")
        radius = float(_min_dist(ref, pts).max())
    nn_mean = float(_min_dist(pts, pts, exclude_self=True).mean()) if pts.shape[0] > 1 else 0.0
    return Coverage(
        num_points=int(pts.shape[0]),
        low=tuple(low.tolist()),
        high=tuple(high.tolist()),
        bins=tuple(per_axis.tolist()),
        occupied_fraction=occupied / total,
        occupied_cells=occupied,
        covering_radius=radius,
        mean_nn_distance=nn_mean,
    )
