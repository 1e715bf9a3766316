"""Is a transformed point in the buffer? Nearest-neighbour scans, batched and chunked.

The paper's test asks whether a point lies within ``epsilon`` of *some* buffer point. The
calibrated mode asks the same with a radius per buffer point (``radius[b]``), which makes the
tolerance adapt to the local sampling density. Both are answered here from one quantity, the
*scaled* distance ``min_b |x - b| / radius[b]`` (``radius`` a scalar gives the plain distance over
epsilon): ``x`` counts as a hit iff it is ``<= 1``.
"""

from __future__ import annotations

import numpy as np
import torch

from .scratch import arange, ones, scratch

__all__ = ["scaled_nn_distance", "nearest_scan", "knn_distance", "radius_levels", "segment_pairs", "slice_starts",
           "sort_ids", "sort_keys", "sort_small"]

_PAIR_BUDGET = 1 << 22  # distance entries per chunk (~16 MB in float32)


def nearest_scan(queries: torch.Tensor, buffer: torch.Tensor, radius) -> tuple[torch.Tensor, torch.Tensor]:
    """``(M, d) -> (min_b |q - b| / radius[b], argmin_b)``, each ``(M,)``, by a full chunked scan
    (no gradient)."""
    per_point = isinstance(radius, torch.Tensor) and radius.dim() == 1
    chunk = max(1, _PAIR_BUDGET // max(1, buffer.shape[0]))
    values, index = [], []
    with torch.no_grad():
        for start in range(0, queries.shape[0], chunk):
            dist = torch.cdist(queries[start : start + chunk].detach(), buffer)
            if per_point:
                dist = dist / radius
            best = dist.min(dim=1)
            values.append(best.values)
            index.append(best.indices)
    if not values:
        return queries.new_zeros(0), torch.zeros(0, dtype=torch.long, device=queries.device)
    res = torch.cat(values)
    return (res if per_point else res / radius), torch.cat(index)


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
    res, idx = nearest_scan(q, buffer, radius)
    if q.requires_grad and q.shape[0]:  # differentiate through each query's nearest point only
        res = (q - buffer[idx]).norm(dim=-1)
        per_point = isinstance(radius, torch.Tensor) and radius.dim() == 1
        res = res / radius[idx] if per_point else res / radius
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


def radius_levels(radius: torch.Tensor) -> list[torch.Tensor]:
    """Row sets of per-point radii within a factor of 2 of each other (levels of ``log2``)."""
    level = torch.floor(torch.log2(radius / radius.min())).long()
    return [(level == v).nonzero().flatten() for v in torch.unique(level).tolist()]


def segment_pairs(owner: torch.Tensor, lo: torch.Tensor, lengths: torch.Tensor, budget: int = _PAIR_BUDGET,
                  reuse: bool = False):
    """Expand segments ``(owner[s], lo[s] : lo[s] + lengths[s])`` into ``(owner index, index)``
    pairs, yielded in chunks of at most ``budget`` pairs (a longer single segment is one chunk).

    ``reuse=True`` yields :mod:`~.scratch` tensors, overwritten by the next chunk: for callers
    that are done with a chunk before they ask for the next (no fresh tensors, no page faults).
    """
    cum = torch.cumsum(lengths, 0)
    n = lengths.shape[0]
    total = int(cum[-1]) if n else 0
    if total <= budget:  # one chunk (the usual case): no search for the cuts
        if total:
            yield _expand(owner, lo, lengths, cum, total, reuse)
        return
    cum_cpu = cum.cpu()
    start = 0
    while start < n:
        done = int(cum_cpu[start - 1]) if start > 0 else 0
        stop = int(torch.searchsorted(cum_cpu, torch.tensor(done + budget, dtype=cum_cpu.dtype), side="right"))
        stop = min(max(stop, start + 1), n)
        total = int(cum_cpu[stop - 1]) - done
        if total:
            yield _expand(owner[start:stop], lo[start:stop], lengths[start:stop], cum[start:stop] - done, total, reuse)
        start = stop


def _expand(owner, lo, ln, ends, total, reuse):
    """One chunk of :func:`segment_pairs` (``ends``: the segments' cumulative lengths in it)."""
    if not reuse:  # output_size given: repeat_interleave otherwise sums the lengths first (a sync on CUDA)
        return (owner.repeat_interleave(ln, output_size=total),
                torch.repeat_interleave(lo - (ends - ln), ln, output_size=total) + torch.arange(total, device=lo.device))
    # each pair's segment = how many segments end at or before it: marks at the ends, summed
    device = lo.device
    marks = scratch("segment marks", total + 1, torch.long, device).zero_()
    marks.index_add_(0, ends[:-1], ones(ends.shape[0] - 1, torch.long, device))
    seg = torch.cumsum(marks[:total], 0, out=scratch("segment of pair", total, torch.long, device))
    first = lo - (ends - ln)  # the pairs' index, less their place in the chunk
    qi = torch.index_select(owner, 0, seg, out=scratch("pair owner", total, torch.long, device))
    bi = torch.index_select(first, 0, seg, out=scratch("pair index", total, torch.long, device))
    return qi, bi.add_(arange(total, device))


def sort_keys(keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``torch.sort(keys)`` (values and order) of a 1-D tensor; on the CPU through numpy's
    introsort, which beats torch's CPU sort at the sizes discovery sorts (ties in either order)."""
    if keys.device.type != "cpu":
        return torch.sort(keys)
    order = torch.from_numpy(np.argsort(keys.detach().numpy()))
    return keys.index_select(0, order), order


def sort_small(ids: torch.Tensor) -> torch.Tensor:
    """The order sorting ``ids`` (integers below 2^16, as floats), row by row for a ``(K, n)``
    tensor: flat indices into it, row 0's sorted first (numpy's radix sort on the CPU)."""
    if ids.device.type != "cpu":
        if ids.dim() == 1:
            return torch.sort(ids).indices
        rows = torch.arange(ids.shape[0], device=ids.device, dtype=ids.dtype)[:, None] * 65536
        return torch.sort((ids + rows).reshape(-1)).indices
    order = np.argsort(ids.numpy().astype(np.uint16), axis=-1, kind="stable")
    if ids.dim() == 2 and ids.shape[0] > 1:
        order += np.arange(0, ids.numel(), ids.shape[1], dtype=order.dtype)[:, None]
    return torch.from_numpy(order.reshape(-1))


def sort_ids(ids: torch.Tensor, size: int) -> torch.Tensor:
    """The order sorting the integer ``ids`` (each ``< size``) of a 1-D tensor, ties in any order;
    on the CPU by numpy's radix sort over 16-bit digits (one or two linear passes instead of a
    comparison sort of the same keys as floats)."""
    if size <= 1 << 16:
        return sort_small(ids)
    if ids.device.type != "cpu":
        return torch.sort(ids).indices
    a = ids.numpy()
    if size > 1 << 32:
        return torch.from_numpy(np.argsort(a, kind="stable"))
    order = np.argsort((a & 0xFFFF).astype(np.uint16), kind="stable")  # low digit first, then
    high = (a[order] >> 16).astype(np.uint16)  # a stable pass on the high one keeps it within ties
    return torch.from_numpy(order[np.argsort(high, kind="stable")])


def slice_starts(ids: torch.Tensor, size: int, dtype=torch.long) -> torch.Tensor:
    """``start[j]`` = how many of the integer ``ids`` (each ``< size``) are below ``j``, for ``j <=
    size``: where slice ``j`` begins among the ids sorted (counted at ``j + 1``, summed in place)."""
    start = torch.zeros(size + 1, dtype=dtype, device=ids.device)
    start.index_add_(0, ids.long() + 1, torch.ones(ids.shape[0], dtype=dtype, device=ids.device))
    return start.cumsum_(0)
