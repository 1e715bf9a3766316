"""The working set of the calibrated test: a buffer's distinct rows, at most ``max_points`` of them.

Duplicates carry nothing the test needs (it is about where the buffer is, not how often a place
was visited) and would land on both sides of the reference / held-out split, where the identity
matches them exactly and the tolerance shrinks. Past :data:`MAX_POINTS` distinct rows, more
points no longer change the decision (at ``1e5`` uniform points every element is already fixed
to a small fraction of a degree and the test's margin is set by its held-out points, at most
2048), while the sweep's cost keeps growing with the buffer: the test then runs on a uniform
random subset, kept in buffer order so that a ``"blocks"`` split still cuts contiguous stretches
of the stream. ``benchmarks/large_buffers.py`` checks that the capped answer is the full one.
"""

from __future__ import annotations

import torch

__all__ = ["MAX_POINTS", "distinct_rows", "working_set"]

MAX_POINTS = 100_000
"""Default cap on the distinct rows the calibrated test runs on (``discover(max_points=)``)."""

# odd 64-bit multipliers (as signed int64) that mix the coordinates' bit patterns into one key
_MIX = (-7046029254386353131, -4417276706812531889, 1609587929392839161)


def distinct_rows(pts: torch.Tensor) -> torch.Tensor:
    """Indices of the distinct rows of ``pts`` (finite, ``d <= 3``), in order of first occurrence.

    One sort of a 64-bit key per row (the coordinates' bit patterns mixed), not a lexicographic
    sort of the rows (``torch.unique(dim=0)`` takes seconds at a million rows). Rows that share a
    key are compared whole; a collision between different rows (about ``n^2 / 2^64``) falls back
    to the exact row sort.
    """
    n = pts.shape[0]
    if n == 0:
        return torch.zeros(0, dtype=torch.long, device=pts.device)
    # + 0.0 turns -0.0 into 0.0, so that equal coordinates have one bit pattern
    bits = (pts.double() + 0.0).contiguous().view(torch.int64)
    mix = torch.tensor(_MIX[: pts.shape[1]], dtype=torch.int64, device=pts.device)
    key = (bits * mix).sum(dim=1)  # wraps modulo 2^64: a hash, not a number
    order = key.argsort(stable=True)  # stable: each run of equal keys starts at its first row
    sorted_key = key[order]
    starts = torch.ones(n, dtype=torch.bool, device=pts.device)
    starts[1:] = sorted_key[1:] != sorted_key[:-1]
    first = order[starts]
    if not bool((pts[order] == pts[first[starts.cumsum(0) - 1]]).all()):
        _, inverse = torch.unique(pts, dim=0, return_inverse=True)
        first = torch.full((int(inverse.max()) + 1,), n, dtype=torch.long, device=pts.device)
        first = first.scatter_reduce(0, inverse, torch.arange(n, device=pts.device), reduce="amin")
    return first.sort().values


def working_set(pts: torch.Tensor, max_points: int | None, generator: torch.Generator) -> tuple[torch.Tensor, int]:
    """``(rows the test runs on, number of distinct rows)``: the distinct rows in buffer order, or a
    uniform random ``max_points`` of them (drawn from ``generator``, only when there are more)."""
    keep = distinct_rows(pts)
    distinct = int(keep.shape[0])
    if max_points is not None and distinct > max_points:
        pick = torch.randperm(distinct, generator=generator)[:max_points].sort().values
        keep = keep.index_select(0, pick.to(keep.device))
    return pts.index_select(0, keep), distinct
