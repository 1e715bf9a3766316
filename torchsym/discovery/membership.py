"""Is a transformed point in the buffer? Nearest-neighbour scans, batched and chunked.

The paper's test asks whether a point lies within ``epsilon`` of *some* buffer point. The
calibrated mode asks the same with a radius per buffer point (``radius[b]``), which makes the
tolerance adapt to the local sampling density. Both are answered here from one quantity, the
*scaled* distance ``min_b |x - b| / radius[b]`` (``radius`` a scalar gives the plain distance over
epsilon): ``x`` counts as a hit iff it is ``<= 1``.
"""

from __future__ import annotations

import torch

__all__ = ["scaled_nn_distance", "knn_distance"]

_PAIR_BUDGET = 1 << 22  # distance entries per chunk (~16 MB in float32)


def scaled_nn_distance(queries: torch.Tensor, buffer: torch.Tensor, radius) -> torch.Tensor:
    """``min_b |q - b| / radius[b]`` for every query.

    Args:
        queries: ``(..., d)`` points.
        buffer: ``(N, d)`` points.
        radius: a positive float or an ``(N,)`` tensor of per-point radii.

    Returns:
        ``(...)`` tensor of scaled distances (differentiable in ``queries`` almost everywhere).
    """
    shape = queries.shape[:-1]
    q = queries.reshape(-1, queries.shape[-1])
    per_point = isinstance(radius, torch.Tensor) and radius.dim() == 1
    chunk = max(1, _PAIR_BUDGET // max(1, buffer.shape[0]))
    values, index = [], []
    with torch.no_grad():
        for start in range(0, q.shape[0], chunk):
            dist = torch.cdist(q[start : start + chunk].detach(), buffer)
            if per_point:
                dist = dist / radius
            best = dist.min(dim=1)
            values.append(best.values)
            index.append(best.indices)
    if not values:
        return q.new_zeros(shape)
    if q.requires_grad:  # differentiate through each query's nearest point only: cheap, exact a.e.
        idx = torch.cat(index)
        res = (q - buffer[idx]).norm(dim=-1)
        res = res / radius[idx] if per_point else res / radius
    else:
        res = torch.cat(values)
        if not per_point:
            res = res / radius
    return res.reshape(shape)


def knn_distance(points: torch.Tensor, k: int) -> torch.Tensor:
    """Distance from each point to its ``k``-th nearest other point, ``(N, d) -> (N,)``."""
    n = points.shape[0]
    k = min(k, n - 1)
    chunk = max(1, _PAIR_BUDGET // max(1, n))
    out = []
    for start in range(0, n, chunk):
        dist = torch.cdist(points[start : start + chunk], points)
        out.append(dist.topk(k + 1, dim=1, largest=False).values[:, k])
    return torch.cat(out)
