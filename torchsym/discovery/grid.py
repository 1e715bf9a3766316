"""Exact "is there a buffer point within epsilon?" for many queries, through a uniform grid.

The cell side is ``epsilon / sqrt(d)``, so a query whose cell holds a buffer point is a hit at
once; a query with no occupied cell among its ``5^d`` neighbours is a miss at once; only the
others (near the buffer's boundary) are checked point by point, against the points of their
neighbouring cells. On a dense buffer almost every query is settled by one lookup, so the cost
grows with the number of queries, not with the buffer size.
"""

from __future__ import annotations

import math

import torch

__all__ = ["BallGrid"]

_MAX_CELLS = 1 << 24
_PAIR_BUDGET = 1 << 22


class BallGrid:
    """Index of ``buffer`` for membership within a fixed ``epsilon``.

    Raises ``ValueError`` when the grid would be too large (epsilon tiny next to the buffer's
    extent); callers then fall back to a direct scan.
    """

    def __init__(self, buffer: torch.Tensor, epsilon: float):
        self.eps = float(epsilon)
        self.buffer = buffer
        d = buffer.shape[1]
        self.dim = d
        self.h = self.eps / math.sqrt(d) * (1 - 1e-7)
        pad = 4  # queries up to 2 cells (> epsilon) outside the buffer's box still see their neighbours
        self.origin = buffer.min(dim=0).values - pad * self.h
        shape = torch.floor((buffer.max(dim=0).values - self.origin) / self.h).long() + pad + 1
        if int(torch.prod(shape.double())) > _MAX_CELLS:
            raise ValueError("grid too fine for this epsilon")
        self.shape = shape
        self.strides = torch.tensor([int(torch.prod(shape[i + 1 :])) for i in range(d)], device=buffer.device)
        cell = self._cells(buffer)
        order = torch.argsort(cell)
        self.sorted_points = buffer[order]
        sorted_cells = cell[order]
        n_cells = int(torch.prod(shape))
        counts = torch.bincount(sorted_cells, minlength=n_cells)
        self.starts = torch.cumsum(counts, 0) - counts
        self.counts = counts
        occ = (counts > 0).float().reshape(1, 1, *shape.tolist())
        pool = torch.nn.functional.max_pool3d if d == 3 else torch.nn.functional.max_pool2d
        self.near = pool(occ, kernel_size=5, stride=1, padding=2).reshape(-1) > 0
        self.occupied = counts > 0

    def _coords(self, pts: torch.Tensor) -> torch.Tensor:
        return torch.floor((pts - self.origin) / self.h).long()

    def _cells(self, pts: torch.Tensor) -> torch.Tensor:
        return (self._coords(pts) * self.strides).sum(-1)

    def hits(self, queries: torch.Tensor) -> torch.Tensor:
        """``(..., d) -> (...)`` bool: some buffer point within epsilon of the query."""
        shape = queries.shape[:-1]
        q = queries.reshape(-1, self.dim).to(self.buffer.dtype)
        coords = self._coords(q)
        inside = ((coords >= 2) & (coords < self.shape - 2)).all(dim=1)
        cell = (coords.clamp(min=0) * self.strides).sum(-1).clamp(max=self.occupied.numel() - 1)
        out = torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
        sure = inside & self.occupied[cell]
        out |= sure
        todo = (inside & ~sure & self.near[cell]).nonzero().flatten()
        if todo.numel():
            out[todo] = self._exact(q[todo], coords[todo])
        return out.reshape(shape)

    def _exact(self, q: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
        d = self.dim
        # rows of 5 consecutive cells along the last axis: 5^(d-1) contiguous ranges per query
        offs = torch.stack(torch.meshgrid(*[torch.arange(-2, 3, device=q.device)] * (d - 1), indexing="ij"),
                           -1).reshape(-1, d - 1)
        first = coords[:, None, :].repeat(1, offs.shape[0], 1)
        first[..., : d - 1] += offs
        first[..., d - 1] -= 2
        start_cell = (first * self.strides).sum(-1)
        lo = self.starts[start_cell]
        hi = self.starts[start_cell + 4] + self.counts[start_cell + 4]
        lengths = (hi - lo).reshape(-1)
        owner = torch.arange(q.shape[0], device=q.device).repeat_interleave(offs.shape[0])
        lo = lo.reshape(-1)
        result = torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
        cum = torch.cumsum(lengths, 0).cpu()
        start, n = 0, lengths.shape[0]
        eps2 = self.eps**2
        while start < n:
            base = int(cum[start - 1]) if start > 0 else 0
            stop = int(torch.searchsorted(cum, torch.tensor(base + _PAIR_BUDGET, dtype=cum.dtype), side="right"))
            stop = min(max(stop, start + 1), n)
            ln = lengths[start:stop]
            total = int(ln.sum())
            if total:
                qi = owner[start:stop].repeat_interleave(ln)
                offsets = torch.cumsum(ln, 0) - ln
                bi = lo[start:stop].repeat_interleave(ln) + torch.arange(total, device=q.device) \
                    - torch.repeat_interleave(offsets, ln)
                close = ((q[qi] - self.sorted_points[bi]) ** 2).sum(-1) <= eps2
                result.index_fill_(0, qi[close], True)
            start = stop
        return result
