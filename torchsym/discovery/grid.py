"""Exact "is there a buffer point within epsilon?" for many queries, through uniform grids.

A *fine* grid (cell side ``epsilon / (3 sqrt(d))``, coarser where that would be far more cells
than points) settles almost every query with one lookup:
from the occupied cells, two separable min-plus passes (a distance transform on the cell
lattice) mark

* the cells every point of which lies within ``epsilon`` of every point of some occupied cell —
  a query there is a **sure hit**;
* the cells with no occupied cell within ``epsilon`` at all — a query there is a **sure miss**;

and only the queries in between, a thin band about ``epsilon`` from the buffer's boundary (about
5 % of them on a dense buffer), are checked point by point. For that the buffer is also sorted
into *columns* (cells of side ``epsilon`` in the first ``d - 1`` coordinates, sorted by slices of
the last one inside each): a query reads, in each of its ``3^(d-1)`` neighbouring columns, only
the slab of the last coordinate that the ``epsilon``-ball reaches there — two table lookups per
column.
"""

from __future__ import annotations

import functools
import math

import torch

from .membership import (
    radius_levels,
    scaled_nn_distance,
    segment_pairs,
    slice_starts,
    sort_ids,
    sort_keys,
)
from .scratch import scratch

__all__ = ["BallGrid", "Columns", "RadiusGrid", "MISS", "MAYBE", "HIT"]

MISS, MAYBE, HIT = 0, 1, 2
"""The states :meth:`BallGrid.classify` returns."""

# lookup cells of side epsilon / (m sqrt d), the finest m whose grid is small enough: finer cells
# settle more lookups without a distance, coarser ones build faster, and m = 3 is the balance
# benchmarks/discovery_speed.py finds; building a grid of far more cells than points costs more
# than the lookups save
_RESOLUTIONS = (3, 2, 1)
_MAX_CELLS = {3: 1 << 22, 2: 1 << 22, 1: 1 << 24}
_CELLS_PER_POINT = 64
_COLUMNS_PER_POINT = 16  # beyond it the column index bisects instead of keeping a slice table
_SPLIT_LOADS = (6000, 50000)  # points in a query's box above which the column index splits its columns by 2, 3
# (a split column costs a second bisection per query and saves scanning the part of the box it cuts
# away: it pays only once a box holds thousands of points, i.e. on buffers of several 1e5 points)


def _lattice_min(f: torch.Tensor, weights: dict[int, int], far: int) -> torch.Tensor:
    """``min_o f[x + o] + sum_i w(o_i)`` over offsets ``|o_i| <= max(weights)``: one pass per axis.

    Values are saturated at ``far`` ("out of reach") after each pass, so that ``far`` plus any
    weight fits ``f``'s small integer dtype.

    Each pass shifts the flattened (contiguous) lattice by ``k`` times the axis's stride: one
    contiguous range per offset, which reads faster than the strided ranges of the innermost axes. A
    shift past the end of an axis reads the neighbouring row's far end, so ``f`` must hold
    ``far`` in its outer ``max(|k|)`` layers on every side (the lookup grid's empty margins): the
    passes along the other axes keep them ``far``, and ``far`` plus a weight never wins a minimum.
    """
    if 0 not in weights:  # not even the zero offset is allowed
        return torch.full_like(f, far)
    shape = f.shape
    strides = [math.prod(shape[i + 1 :]) for i in range(len(shape))]
    flat = f.reshape(-1)
    size = flat.numel()
    for dim in range(f.dim()):
        out = flat + weights[0]  # the zero offset has its weight too
        for k in sorted({abs(k) for k in weights if 0 < abs(k) < shape[dim]}):
            shift, sums = k * strides[dim], {}
            for sign in (1, -1):  # out[x] vs f[x + k] and f[x - k]: one sum where they weigh alike
                w = weights.get(sign * k)
                if w is None:
                    continue
                if w not in sums:
                    sums[w] = flat + w if w else flat
                src = sums[w]
                dst, src = (out[: size - shift], src[shift:]) if sign > 0 else (out[shift:], src[: size - shift])
                torch.minimum(dst, src, out=dst)
        flat = out.clamp_max_(far)
    return flat.view(shape)


class BallGrid:
    """Index of ``buffer`` for membership within ``epsilon`` (a float, or a radius per point).

    With per-point radii a query is a hit iff ``|q - b| <= epsilon[b]`` for some ``b``; the
    grid is laid out for the largest radius and its sure hits use the smallest, so it pays when
    they are close (:class:`RadiusGrid` splits a wide range into such levels).

    Raises ``ValueError`` when even the coarsest lookup grid would be too large (epsilon tiny
    next to the buffer's extent); callers then fall back to a direct scan.
    """

    def __init__(self, buffer: torch.Tensor, epsilon):
        self.radius = epsilon if isinstance(epsilon, torch.Tensor) and epsilon.dim() == 1 else None
        self.eps = float(self.radius.max()) if self.radius is not None else float(epsilon)
        self.eps_lo = float(self.radius.min()) if self.radius is not None else self.eps
        self.buffer = buffer
        self.dim = buffer.shape[1]
        lo, hi = torch.aminmax(buffer, dim=0)
        self._lookup(buffer, lo, hi)
        self.columns = Columns(buffer, self.eps, bounds=(lo, hi))
        sq = None if self.radius is None else self.radius.to(buffer.dtype) ** 2
        self.sorted_sq_radius = None if sq is None else sq[self.columns.order]

    def _lookup(self, buffer, lo, hi):
        d = self.dim
        for m in _RESOLUTIONS:
            h = self.eps / (m * math.sqrt(d)) * (1 - 1e-7)
            reach = int(1 + self.eps / h)  # no offset beyond it reaches within epsilon (near stencil)
            origin = lo - (reach + 1) * h
            shape = torch.floor((hi - origin) / h).long() + reach + 2
            budget = _MAX_CELLS[m] if m == 1 else min(_MAX_CELLS[m], max(1 << 16, _CELLS_PER_POINT * len(buffer)))
            if int(torch.prod(shape.double())) <= budget:
                break
        else:
            raise ValueError("grid too fine for this epsilon")
        coords = torch.floor((buffer - origin) / h).long()
        # offsets o in units of h: every point of cell c is within epsilon of every point of c + o
        # iff sum_i (|o_i| + 1)^2 <= (eps / h)^2; some point is iff sum_i max(|o_i| - 1, 0)^2 <= it
        bound, sure_bound = (self.eps / h) ** 2, (self.eps_lo / h) ** 2
        # squared offsets in cells, small integers saturated just above the bound: uint8 (a quarter
        # of float32's memory traffic) while far + the largest weight fits
        far = int(bound) + 1
        dtype = torch.uint8 if 2 * far <= 255 else torch.int16
        dims = shape.tolist()
        strides = [math.prod(dims[i + 1 :]) for i in range(d)]
        occ = torch.full(dims, far, dtype=dtype, device=buffer.device)
        occ.view(-1).index_fill_(0, _flat_index(coords.unbind(1), strides), 0)  # (a flat index: one kernel, not a tuple index's gather)
        span = range(-reach, reach + 1)
        sure = _lattice_min(occ, {k: (abs(k) + 1) ** 2 for k in span
                                  if (abs(k) + 1) ** 2 <= sure_bound}, far) <= int(sure_bound)
        near = _lattice_min(occ, {k: max(abs(k) - 1, 0) ** 2 for k in span
                                  if max(abs(k) - 1, 0) ** 2 <= bound}, far) <= int(bound)  # integers
        state = near.to(torch.uint8) + sure.to(torch.uint8)  # MISS 0, MAYBE 1, HIT 2 (a sure hit is near)
        # the outermost layer of cells is more than reach * h > epsilon from every buffer point:
        # a true miss, whatever the (conservative) lattice bound said. A query outside the grid
        # is clamped onto that layer, so classify needs no inside test
        for dim in range(d):
            state.narrow(dim, 0, 1).fill_(MISS)
            state.narrow(dim, int(shape[dim]) - 1, 1).fill_(MISS)
        self.state = state.reshape(-1)
        self.h = h
        # per axis, as Python numbers (shift, last cell, stride): scalar arithmetic on one
        # coordinate plane at a time is several times faster here than broadcasting (d,)-tensors
        self._scale = 1 / h
        self._axes = [(float(-origin[i] / h), float(dims[i] - 1), float(strides[i])) for i in range(d)]

    def classify(self, queries: torch.Tensor) -> torch.Tensor:
        """``(..., d) -> (...)`` uint8: :data:`HIT`, :data:`MISS`, or :data:`MAYBE` (check exactly)."""
        return self.classify_planes(queries.to(self.buffer.dtype).unbind(-1))

    def classify_planes(self, planes) -> torch.Tensor:
        """:meth:`classify` for queries given as ``d`` coordinate tensors of one shape (or a
        ``(d, ...)`` tensor), the layout a batched rotation produces most cheaply."""
        return self._states(plane.to(self.buffer.dtype) * self._scale for plane in planes)

    def classify_images(self, mats: torch.Tensor, points: torch.Tensor, into: torch.Tensor | None = None) -> torch.Tensor:
        """``(K, d, d)`` maps and ``(T, d)`` points -> ``(T, K)`` states of ``mats[k] @ points[t]``;
        with leading batch dims, ``(F, K, d, d)`` and ``(F, T, d)`` -> ``(F, T, K)``, the
        images of each batch's points under its own maps.

        One matrix product gives every image's coordinates in cells (the cell scale folded into
        it), laid out ``(..., T, d, K)`` so that each coordinate plane is read contiguously; a
        coordinate that all the maps compute alike is left out of it and computed once a point.
        ``into``: a contiguous uint8 tensor of the result's shape to write the states into.
        """
        dtype = self.buffer.dtype
        k, d = mats.shape[-3], self.dim
        m = mats.to(dtype)
        pts = points.to(dtype)
        if m.dim() == 3 and k > 1:
            # coordinates that every map gives the same row (a rotation about a coordinate axis
            # keeps that coordinate) are computed once per point, not once per image
            same = (m == m[:1]).all(0).all(1).tolist()
        else:
            same = [False] * d
        rows = [i for i in range(d) if not same[i]] or list(range(d))
        # w[..., j, r k + n] = m[..., n, rows[r], j]
        w = m[..., rows, :].movedim(-3, -1).transpose(-3, -2).reshape(*m.shape[:-3], d, len(rows) * k) * self._scale
        out = scratch("images", pts.shape[:-1].numel() * len(rows) * k, dtype, pts.device)
        prod = torch.matmul(pts, w, out=out.view(*pts.shape[:-1], len(rows) * k))
        planes = dict(zip(rows, prod.view(*points.shape[:-1], len(rows), k).unbind(-2)))
        for i in range(d):
            if i not in planes:  # (..., T, 1): broadcast over the maps
                planes[i] = (pts @ (m[0, i] * self._scale))[..., None]
        return self._states([planes[i] for i in range(d)], into)

    def _states(self, scaled, into: torch.Tensor | None = None) -> torch.Tensor:
        """States from coordinate planes already in cell units (each a temporary: changed in place;
        a plane of shape ``(T, 1)`` is broadcast against the others)."""
        scaled = list(scaled)
        # the full-size planes first: the cell index is built in the first one's shape
        order = sorted(range(len(scaled)), key=lambda i: scaled[i].dim() > 1 and scaled[i].shape[-1] == 1)
        cell = None
        for i in order:
            shift, top, stride = self._axes[i]
            c = scaled[i].add_(shift).floor_().clamp_(0, top)
            if cell is None:  # exact: < 2^24 cells
                cell = torch.mul(c, stride, out=scratch("cells", c.numel(), c.dtype, c.device).view(c.shape))
            else:
                cell.add_(c, alpha=stride)
        index = scratch("cell index", cell.numel(), torch.int32, cell.device).copy_(cell.reshape(-1))
        if into is not None:
            return torch.index_select(self.state, 0, index, out=into.view(-1)).view(cell.shape)
        return self.state.index_select(0, index).reshape(cell.shape)

    def hits(self, queries: torch.Tensor) -> torch.Tensor:
        """``(..., d) -> (...)`` bool: some buffer point within epsilon of the query."""
        shape = queries.shape[:-1]
        q = queries.reshape(-1, self.dim).to(self.buffer.dtype)
        state = self.classify(q)
        out = state == HIT
        todo = (state == MAYBE).nonzero().flatten()
        if todo.numel():
            out[todo] = self.exact(q[todo])
        return out.reshape(shape)

    def exact(self, q: torch.Tensor) -> torch.Tensor:
        """``(M, d) -> (M,)`` bool, point by point against the candidates of :class:`Columns`
        (valid for any query)."""
        found = torch.zeros(q.shape[0], dtype=torch.int32, device=q.device)
        planes = q.T.contiguous()
        for qi, bi in self.columns.pairs(q, reuse=True):
            limit = self.eps**2 if self.sorted_sq_radius is None else self.sorted_sq_radius.index_select(0, bi)
            found.index_add_(0, qi, (self.columns.sq_distance(planes, qi, bi) <= limit).to(torch.int32))
        return found > 0


class Columns:
    """The buffer sorted into columns (cells of side ``reach / split`` in the first ``d - 1``
    coordinates, sorted by slices of the last one inside each; by the last one itself where
    columns far outnumber points), for the candidates within ``reach`` of a query: in each of its
    ``(2 split + 1)^(d-1)`` neighbouring columns that the ``reach``-ball meets, the slab of the
    last coordinate that it leaves there, found by two table lookups (two bisections where
    columns far outnumber points).

    ``split`` (default: from the buffer's density) trades columns for candidates: a query reads
    a box of ``(3 reach)^(d-1)`` laterally with ``split = 1``, about ``(2 reach)^(d-1)`` (its
    corner columns trimmed) with finer columns, which pays where the boxes hold thousands of
    points (from about 3e5 points in the benchmark's half-ball; see ``_SPLIT_LOADS``).
    """

    def __init__(self, buffer: torch.Tensor, reach: float, split: int | None = None, bounds=None):
        """``bounds``: the buffer's ``(min, max)`` per coordinate, when the caller has them."""
        d = self.dim = buffer.shape[1]
        self.reach = reach = float(reach)
        lo, hi = torch.aminmax(buffer, dim=0) if bounds is None else bounds
        if split is None:
            split = _column_split(buffer.shape[0], (hi - lo).tolist(), reach)
        self.split = split
        self.side = side = reach / split
        self.origin = lo[: d - 1] - 2 * reach
        self.shape = torch.floor((hi[: d - 1] - self.origin) / side).long() + 2 * split + 1
        self.strides = torch.tensor([int(torch.prod(self.shape[i + 1 :])) for i in range(d - 1)],
                                    device=buffer.device)
        self.z_lo = float(lo[-1]) - 2 * reach
        self.z_span = float(hi[-1] - lo[-1]) + 4 * reach + 1.0
        # per lateral axis as Python numbers (origin, lowest and highest query column kept, stride):
        # the slab lookup's arithmetic on plain scalars and (M, 2 split + 1) tensors, one axis at a time
        self._lateral = [(float(self.origin[i]), split, int(self.shape[i]) - 1 - split, int(self.strides[i]))
                         for i in range(d - 1)]
        col = _flat_index([torch.floor((buffer[:, i] - origin) / side).long()
                           for i, (origin, *_) in enumerate(self._lateral)], [a[3] for a in self._lateral])
        z = buffer[:, -1].double() - self.z_lo
        # slabs by table, not bisection: each column's z range cut into `buckets` equal slices,
        # start[c * buckets + s] = the first sorted point of column c at or above slice s. A slab
        # then reads whole slices (a few points more than it needs, about a quarter at each end)
        # with two lookups (instead of a bisection per query); the points need only
        # be sorted by (column, slice), an integer radix sort
        # (a reach tiny next to the extent makes far more columns than points: bisection then,
        # on the points sorted by column and z)
        self.n_cols = n_cols = int(torch.prod(self.shape.double()))
        self.start = self.keys = None
        if n_cols <= _COLUMNS_PER_POINT * buffer.shape[0] + 1024:
            self.buckets = max(1, min(1024, 4 * buffer.shape[0] // n_cols))
            self.z_step = (self.z_span - 1.0) / self.buckets
            ids = torch.floor(z / self.z_step).long().clamp_(0, self.buckets - 1).add_(col, alpha=self.buckets)
            self.order = sort_ids(ids, n_cols * self.buckets)
            self.start = slice_starts(ids.index_select(0, self.order), n_cols * self.buckets)
        else:
            self.keys, self.order = sort_keys(col.double() * self.z_span + z)
        self.points = buffer.index_select(0, self.order)
        self.planes = self.points.T.contiguous()  # (d, N): a coordinate gathers contiguously
        self.offsets = _neighbour_offsets(d - 1, split, str(buffer.device))
        self._steps = _column_steps(split, buffer.dtype, str(buffer.device))

    def sq_distance(self, planes: torch.Tensor, qi: torch.Tensor, bi: torch.Tensor) -> torch.Tensor:
        """``|q[qi] - points[bi]|^2`` for queries given as ``(d, M)`` planes (``q.T``), one
        coordinate at a time (``index_select`` on a plane: several times faster than row indexing)."""
        out = None
        for i in range(self.dim):
            diff = planes[i].index_select(0, qi) - self.planes[i].index_select(0, bi)
            out = diff * diff if out is None else out.addcmul_(diff, diff)
        return out

    def pairs(self, q: torch.Tensor, reuse: bool = False):
        """Yield ``(query index, sorted-buffer index)`` chunks covering every buffer point within
        ``reach`` of each query (and some a little beyond); ``reuse``: as
        :func:`~.membership.segment_pairs`'s."""
        if self.start is None:
            yield from self._bisected_pairs(q, reuse)
            return
        lo, lengths = self._slabs(q)
        owner = torch.arange(q.shape[0], device=q.device).repeat_interleave(lengths.shape[0] // max(1, q.shape[0]))
        yield from segment_pairs(owner, lo, lengths, reuse=reuse)

    def _slabs(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The slab of every neighbouring column of each query, by the slice table: ``(M C,)``
        starts and lengths (query-major; ``C = (2 split + 1)^(d-1)``).

        Conservative in the queries' dtype: the reach is widened by a millionth and each slab by a
        thousandth of a slice, far beyond rounding, so a point within reach is never cut (points a
        little beyond only cost a distance each). A query column is clamped to the ones whose
        neighbours exist: a query clamped there is beyond ``reach`` of every buffer point, so
        whatever it reads, the distances reject it.
        """
        m, work = q.shape[0], q.dtype if q.dtype in (torch.float32, torch.float64) else torch.float32
        q = q.to(work)
        gap_a, gap_b, steps = (t.to(work) if t.dtype.is_floating_point else t for t in self._steps)
        col = gap2 = None
        for i, (origin, first, last, stride) in enumerate(self._lateral):
            u = (q[:, i] - origin) * (1.0 / self.side)  # the query's column coordinate
            c = u.floor().clamp_(first, last)
            # lateral gap to the column at offset o, in columns: o - f (o > 0), |o| - 1 + f (o < 0)
            g = torch.addcmul(gap_a, u.sub_(c)[:, None], gap_b)
            g = g * g
            ci = (c.long()[:, None] + steps) * stride
            col, gap2 = (ci, g) if col is None else (col[:, :, None] + ci[:, None, :], gap2[:, :, None] + g[:, None, :])
        col, gap2 = col.reshape(-1), gap2.reshape(-1)
        reach = self.reach * (1 + 1e-6)
        rest = torch.mul(gap2, -self.side * self.side).add_(reach * reach)
        reached = rest >= 0
        half = rest.clamp_min_(0).sqrt_().mul_(1.0 / self.z_step).view(m, -1)
        z = ((q[:, -1] - self.z_lo) * (1.0 / self.z_step))[:, None]
        top = self.buckets - 1
        s_lo = (z - half).sub_(1e-3).floor_().clamp_(0, top).long().view(-1)
        s_hi = (z + half).add_(1e-3).floor_().clamp_(0, top).long().view(-1).add_(1)
        base = col.mul_(self.buckets)
        lo = self.start.index_select(0, s_lo.add_(base))
        hi = self.start.index_select(0, s_hi.add_(base))
        return lo, hi.sub_(lo).mul_(reached)

    def _bisected_pairs(self, q: torch.Tensor, reuse: bool):
        """:meth:`pairs` where columns far outnumber points: each slab by two bisections."""
        d, reach, side = self.dim, self.reach, self.side
        lat = q[:, : d - 1]
        # (M, C, d-1): the C = (2 split + 1)^(d-1) neighbouring columns of each query
        cols = torch.floor((lat - self.origin) / side).long()[:, None, :] + self.offsets
        valid = ((cols >= 0) & (cols < self.shape)).all(-1)
        # lateral distance from the query to each column's box, and the slab it leaves
        box_lo = self.origin + cols.to(q.dtype) * side
        gap = (box_lo - lat[:, None]).clamp_min(0) + (lat[:, None] - box_lo - side).clamp_min(0)
        rest = reach * reach - (gap * gap).sum(-1)
        valid &= rest >= 0
        half = rest.clamp_min(0).sqrt().double()
        col = (cols * self.strides).sum(-1)
        z = q[:, -1:].double() - self.z_lo
        z_min, z_max = z - half - 1e-9, z + half + 1e-9
        # a slab clamped to the buffer's z range reads no other column
        base = col.double() * self.z_span
        lo = torch.searchsorted(self.keys, (base + z_min.clamp(0, self.z_span)).reshape(-1), side="left")
        hi = torch.searchsorted(self.keys, (base + z_max.clamp(0, self.z_span)).reshape(-1), side="right")
        lengths = (hi - lo) * valid.reshape(-1)
        owner = torch.arange(q.shape[0], device=q.device).repeat_interleave(cols.shape[1])
        yield from segment_pairs(owner, lo, lengths, reuse=reuse)


def _flat_index(coords, strides) -> torch.Tensor:
    """``sum_i coords[i] * strides[i]`` for integer coordinate tensors and plain-int strides."""
    flat = coords[0] * strides[0]
    for c, stride in zip(coords[1:], strides[1:]):
        flat.add_(c, alpha=stride)
    return flat


@functools.lru_cache(maxsize=16)
def _column_steps(split: int, dtype: torch.dtype, device: str):
    """Per column offset ``o`` in ``-split..split``: the lateral gap ``a + b f`` (in columns) from
    a query at fraction ``f`` of its column, and ``o`` itself (built once: read-only; plain
    tensors even when first asked for inside inference mode)."""
    with torch.inference_mode(False):
        o = torch.arange(-split, split + 1, device=device)
        a = torch.where(o > 0, o, (-o - 1).clamp_min(0)).to(dtype)
        b = torch.sign(o).neg().to(dtype)
        return a, b, o


@functools.lru_cache(maxsize=16)
def _neighbour_offsets(k: int, split: int, device: str) -> torch.Tensor:
    """The offsets in ``{-split, ..., split}^k``, ``((2 split + 1)^k, k)`` (built once: read-only;
    a plain tensor even when first asked for inside inference mode)."""
    with torch.inference_mode(False):
        steps = torch.arange(-split, split + 1, device=device)
        return torch.stack(torch.meshgrid(*[steps] * k, indexing="ij"), -1).reshape(-1, k)


def _column_split(n: int, extent: list[float], reach: float) -> int:
    """Columns of ``reach / split``: 1 unless a query's ``split = 1`` box would hold thousands of
    points (the buffer spread evenly over its bounding box)."""
    d = len(extent)
    volume = math.prod(max(e, reach) for e in extent)
    load = n * 2 * reach * (3 * reach) ** (d - 1) / volume  # points in one query's candidate box
    return 1 if load < _SPLIT_LOADS[0] else 2 if load < _SPLIT_LOADS[1] else 3


class RadiusGrid:
    """Membership with a radius per buffer point: ``|q - b| <= radius[b]`` for some ``b``.

    The points are split by radius into levels within a factor of 2 (the calibrated mode's
    density-adaptive radii span a factor of ten or more), each indexed by its own
    :class:`BallGrid`; a level whose grid would be too large is scanned directly.
    """

    def __init__(self, buffer: torch.Tensor, radius: torch.Tensor):
        if radius.shape != buffer.shape[:1] or bool((radius <= 0).any()):
            raise ValueError("radius must be positive, one per buffer point")
        self.levels = []
        for rows in radius_levels(radius):
            pts, rad = buffer[rows], radius[rows]
            try:
                self.levels.append(BallGrid(pts, rad).hits)
            except ValueError:
                self.levels.append(_scan(pts, rad))

    def hits(self, queries: torch.Tensor) -> torch.Tensor:
        """``(..., d) -> (...)`` bool."""
        shape = queries.shape[:-1]
        q = queries.reshape(-1, queries.shape[-1])
        out = torch.zeros(q.shape[0], dtype=torch.bool, device=q.device)
        for level in self.levels:
            todo = (~out).nonzero().flatten()
            if todo.numel() == 0:
                break
            out[todo] = level(q[todo])
        return out.reshape(shape)


def _scan(points: torch.Tensor, radius: torch.Tensor):
    return lambda q: scaled_nn_distance(q, points, radius) <= 1
