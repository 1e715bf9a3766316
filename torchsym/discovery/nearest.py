"""The nearest buffer point of many queries in the scaled distance ``|q - b| / scale[b]``, exactly.

Candidates come from :class:`~torchsym.discovery.grid.Columns` within ``reach = max(scale)``:
a point beyond that is at scaled distance above ``reach / max(scale) = 1``, so a query whose
best candidate is nearer than that has its exact nearest point; the others (misses, at most a
few tenths of the tests of a candidate worth refining) are answered by a full scan. Refinement
asks this of every test at every step, so it must beat the scan: the columns settle most tests
from a few candidates each.
"""

from __future__ import annotations

import math

import torch

from .grid import Columns
from .membership import nearest_scan

__all__ = ["ScaledNearest"]

_REACH = 1.0  # in units of the largest scale: the least reach that makes a hit exact (more adds candidates)


class ScaledNearest:
    """``q -> (min_b |q - b| / scale[b], argmin_b)`` for ``(M, d)`` queries against ``buffer``.

    Args:
        buffer: ``(N, d)`` points.
        scale: a positive float, or ``(N,)`` per-point scales.
    """

    def __init__(self, buffer: torch.Tensor, scale):
        self.buffer = buffer
        self.per_point = isinstance(scale, torch.Tensor) and scale.dim() == 1
        self.scale = scale.to(device=buffer.device, dtype=buffer.dtype) if self.per_point else float(scale)
        s_max = float(self.scale.max()) if self.per_point else self.scale
        self.columns = Columns(buffer, _REACH * s_max)
        self.inv_sq = (1.0 / self.scale[self.columns.order] ** 2) if self.per_point else 1.0 / s_max**2

    def __call__(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        m = q.shape[0]
        best = torch.full((m,), math.inf, dtype=q.dtype, device=q.device)
        chunks = []
        planes = q.T.contiguous()
        for qi, bi in self.columns.pairs(q):
            inv = self.inv_sq.index_select(0, bi) if self.per_point else self.inv_sq
            v = self.columns.sq_distance(planes, qi, bi) * inv
            best.scatter_reduce_(0, qi, v, "amin")
            chunks.append((qi, bi, v))
        index = torch.zeros(m, dtype=torch.long, device=q.device)
        for qi, bi, v in chunks:
            hit = v == best[qi]
            index[qi[hit]] = self.columns.order[bi[hit]]
        far = (best > _REACH**2).nonzero().flatten()  # the candidates may have missed its nearest point
        if far.numel():
            d, i = nearest_scan(q[far], self.buffer, self.scale)
            best[far], index[far] = d * d, i
        return best.sqrt(), index
