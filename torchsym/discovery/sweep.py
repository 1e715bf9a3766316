"""Confidence of every rotation about one axis from one pass over (test, buffer) pairs.

For a rotation :math:`R_\\theta` about a unit axis :math:`u`, write a test point :math:`a` and a
buffer point :math:`b` in cylindrical coordinates about :math:`u` (radius :math:`r`, azimuth
:math:`\\phi`, height :math:`z`). Then

.. math::
    |R_\\theta a - b|^2 = r_a^2 + r_b^2 - 2 r_a r_b \\cos(\\theta + \\phi_a - \\phi_b) + (z_a - z_b)^2,

so :math:`|R_\\theta a - b| \\le \\varepsilon` holds exactly on the arc
:math:`\\theta \\in [\\phi_b - \\phi_a - \\alpha, \\phi_b - \\phi_a + \\alpha]` with
:math:`\\cos\\alpha = (r_a^2 + r_b^2 + \\Delta z^2 - \\varepsilon^2) / (2 r_a r_b)`. A test point is a
hit at grid angle :math:`\\theta_k` iff some pair's arc covers it; the arcs of all pairs are
accumulated with a difference array over the angle grid. Only pairs with
:math:`|\\Delta z| \\le \\varepsilon` (3-D) or :math:`|\\Delta r| \\le \\varepsilon` (2-D) can have an
arc; they are found by sorting the buffer once and bisecting.

Other families reuse the same sweep on pre-transformed test points: a reflection across the
line at angle :math:`\\theta/2` is :math:`R_\\theta F`, so sweeping the points :math:`F a` covers
every mirror line at once (likewise rotoreflections and mirror planes that contain :math:`u`).

With a ``need`` mask (the (test, angle) entries a lookup grid could not settle, see
:mod:`~torchsym.discovery.grid`), only the pairs whose arc can reach a wanted entry are formed:
azimuth windows per run of wanted angles in a buffer sorted by (z, r, azimuth) cells
(:func:`_windowed_segments`). With per-point radii the buffer is swept in levels of similar
radius where that prunes more pairs (:func:`_radius_levels`).

Several axes are swept in one pass (:func:`sweep_axes`): each axis's cylindrical coordinates
form their own block of cells, so no pair mixes two axes, and the sweep's few hundred small
tensor operations run once for all of them.
"""

from __future__ import annotations

import math

import torch

from ..transforms import vec_cross, vec_dot, vec_perpendicular
from .membership import radius_levels, segment_pairs, slice_starts, sort_keys, sort_small
from .scratch import ones, scratch

__all__ = ["sweep_hits", "sweep_axes", "angle_grid"]

_CHUNK = 1 << 17  # pairs per chunk of the accumulation: its ~30 temporaries of a chunk's size stay
# small enough to be reused (fresh large tensors page-fault, see scratch.py) and large enough for
# torch's threads to share; 2^17 rather than 2^16 keeps a 2-D benchmark buffer's pairs (about
# 1e5) in one chunk
_SLICES, _MIN_SLICES = 1024, 128  # azimuth slices per cell of the windowed sweep's slice table
_DENSE = 100  # estimated points per eps-cell window above which eps / 2 cells pay (the estimate
# runs 3-4x the pairs formed: 25 and 150 on the 7500-point half-balls of radius 0.5 and 0.25)


def angle_grid(increment: float, count: int, *, dtype=torch.float64, device=None) -> torch.Tensor:
    return torch.arange(count, dtype=dtype, device=device) * increment


def _frames(axes: torch.Tensor) -> torch.Tensor:
    """``(K, 3)`` unit axes -> ``(K, 3, 3)`` orthonormal frames, rows ``(e1, e2, u)`` with ``e1``
    the cross product of ``u`` and its least-aligned coordinate axis (plain floats: a few tiny
    tensor operations per axis cost more than the arithmetic)."""
    rows = []
    for u in axes.tolist():
        norm = math.sqrt(vec_dot(u, u))
        u = [x / norm for x in u]
        e1 = vec_perpendicular(u)
        rows.append([e1, vec_cross(u, e1), u])
    return torch.tensor(rows, dtype=axes.dtype, device=axes.device)


def _cylindrical(points: torch.Tensor, frames: torch.Tensor | None):
    """``(K, M, d)`` points (or ``(M, d)``: the same for every frame) -> ``(r, phi, z)``, each
    ``(K, M)``, about each frame's axis (``frames`` ``None``: 2-D, the axis normal to the plane)."""
    if frames is None:
        pts = points if points.dim() == 3 else points[None]
        x, y = pts[..., 0], pts[..., 1]
        z = torch.zeros_like(x)
    else:
        x, y, z = torch.matmul(frames, points.transpose(-1, -2)).unbind(1)  # (K, M) each
    return torch.hypot(x, y), torch.atan2(y, x), z


def sweep_hits(tests: torch.Tensor, buffer: torch.Tensor, axis: torch.Tensor | None, increment: float,
               count: int, radius, need: torch.Tensor | None = None) -> torch.Tensor:
    """Which test points land within the radius of a buffer point, at every grid angle: the
    one-axis case of :func:`sweep_axes`.

    Args:
        tests: ``(T, d)`` test points (already pre-transformed for non-rotation families).
        axis: unit 3-vector (3-D) or ``None`` (2-D).
        need: optional ``(T, count)`` bool: only these (test, angle) entries are wanted.
        buffer, increment, count, radius: as for :func:`sweep_axes`.

    Returns:
        ``(T, count)`` bool tensor: ``hits[i, k]`` iff ``R(k * increment) tests[i]`` is within
        ``radius`` of some buffer point (and, with ``need``, ``need[i, k]``).
    """
    axes = None if axis is None else axis.reshape(1, -1)
    return sweep_axes(tests[None], buffer, axes, increment, count, radius,
                      None if need is None else need[None])[0]


def sweep_axes(
    tests: torch.Tensor,
    buffer: torch.Tensor,
    axes: torch.Tensor | None,
    increment: float,
    count: int,
    radius,
    need: torch.Tensor | None = None,
) -> torch.Tensor:
    """:func:`sweep_hits` for ``K`` axes at once, each with its own test points, in one pass.

    Args:
        tests: ``(K, T, d)``: test points of each axis.
        buffer: ``(N, d)`` buffer points (the same for every axis).
        axes: ``(K, 3)`` axes (3-D; normalised here) or ``None`` (2-D, ``K = 1``).
        increment: grid step in radians; the grid is ``k * increment`` for ``k < count``, all
            in ``[0, 2*pi)``.
        count: number of grid angles.
        radius: a positive float, or an ``(N,)`` tensor of per-buffer-point radii.
        need: optional ``(K, T, count)`` bool: only these (test, angle) entries are wanted (the
            others are ``False`` in the result). Only the pairs whose arc can reach a wanted
            angle are formed: with a grid lookup settling most entries first
            (:meth:`~torchsym.discovery.grid.BallGrid.classify`) this is a small share.

    Returns:
        ``(K, T, count)`` bool tensor.
    """
    device = tests.device
    work = torch.float64 if tests.dtype == torch.float64 else torch.float32
    tests, buffer = tests.to(work), buffer.to(work)
    k, t = tests.shape[:2]
    if axes is None and k != 1:
        raise ValueError(f"a 2-D sweep has one axis, got tests for {k}")
    frames = None if axes is None else _frames(axes.to(device=device, dtype=work))
    per_point = isinstance(radius, torch.Tensor) and radius.dim() == 1
    rad = radius.to(device=device, dtype=work) if per_point else None
    a = tuple(v.reshape(-1) for v in _cylindrical(tests, frames))  # (K T,) each
    a_rows = torch.stack(a)
    b_all = _cylindrical(buffer, frames)  # (K, N) each
    flat_need = None if need is None else need.to(device).reshape(k * t, count)
    hits = None
    # per-point radii: the candidate pairs are pruned by the largest radius, so sweep the buffer
    # in levels of radii within a factor of 2 (each pruned by its own largest) and join the hits
    for rows in _radius_levels(rad, axes is None):
        b = b_all if rows is None else tuple(v[:, rows] for v in b_all)
        r = None if rad is None else (rad if rows is None else rad[rows])
        eps_max = float(radius) if r is None else float(r.max())
        if need is None:
            order, lo, hi, owner = _all_segments(a, b, eps_max, axes is None, t)
        else:
            order, lo, hi, owner = _windowed_segments(a, b, eps_max, axes is None, flat_need, increment, count, t)
        # (index_select rather than tensor indexing throughout: a plain gather, without the
        # advanced-indexing machinery)
        b_rows = torch.stack(b).reshape(3, -1).index_select(1, order)
        part = _accumulate(a_rows, b_rows, None if r is None else r.repeat(k).index_select(0, order), eps_max,
                           lo, hi, owner, increment, count)
        hits = part if hits is None else hits | part
    hits = hits if need is None else hits & flat_need
    return hits.view(k, t, count)


def _radius_levels(rad: torch.Tensor | None, planar: bool):
    """Row sets of radii within a factor of 2 of each other (``[None]``: all rows, one level).

    Split only where it pays: a point's candidate pairs grow with the pruning radius (2-D: the
    r window) or its square (3-D: the (z, r) window), so the levels must bring that sum below
    60 % of one sweep's.
    """
    if rad is None or float(rad.max()) <= 2 * float(rad.min()):
        return [None]
    rows = radius_levels(rad)
    power = 1 if planar else 2
    split = sum(r.numel() * float(rad[r].max()) ** power for r in rows)
    return rows if split < 0.6 * rad.numel() * float(rad.max()) ** power else [None]


def _all_segments(a, b, eps_max, planar, per_axis):
    """Every candidate pair: ``|r_b - r_a| <= eps`` and (3-D) ``z_b`` within about ``eps`` of ``z_a``.

    The buffer is sorted by (axis, z bin, r) with bins of ``eps / 2``, so the candidates of each
    of the five nearest z bins form one contiguous range, found by bisection (``a``: flat ``(K
    per_axis,)`` tests' coordinates, ``b``: ``(K, n)`` the buffer's about each axis).
    """
    (ra, _, za), (rb, _, zb) = a, b
    k = rb.shape[0]
    if planar:
        key_b = rb.reshape(-1)
        seg_lo_key, seg_hi_key = (ra - eps_max)[:, None], (ra + eps_max)[:, None]
    else:
        bin_w = eps_max / 2
        span = float(rb.max()) + 4 * eps_max + 1.0  # r range per bin, with room either side
        zbin_b = torch.floor(zb / bin_w)
        z0 = float(zbin_b.min()) - 3  # every axis's bins from 0, with room for the tests' offsets
        n_z = float(zbin_b.max()) - z0 + 3
        zbin_b = zbin_b - z0
        if k > 1:  # one block of bins per axis
            zbin_b = zbin_b + torch.arange(k, dtype=zb.dtype, device=zb.device)[:, None] * n_z
        key_b = (zbin_b * span + rb).reshape(-1)
        offsets = torch.arange(-2, 3, device=ra.device, dtype=ra.dtype)
        zbin_a = torch.floor(za / bin_w)[:, None] + (offsets - z0)
        if k > 1:
            zbin_a = (zbin_a.view(k, per_axis, 5) + torch.arange(k, dtype=za.dtype, device=za.device)[:, None, None]
                      * n_z).view(-1, 5)
        seg_lo_key = zbin_a * span + (ra - eps_max)[:, None]
        seg_hi_key = zbin_a * span + (ra + eps_max)[:, None]
    key_b, order = sort_keys(key_b)
    lo = torch.searchsorted(key_b, seg_lo_key.reshape(-1).contiguous(), side="left")
    hi = torch.searchsorted(key_b, seg_hi_key.reshape(-1).contiguous(), side="right")
    owner = torch.arange(ra.shape[0], device=ra.device).repeat_interleave(seg_lo_key.shape[1])
    return order, lo, hi, owner


def _windowed_segments(a, b, eps_max, planar, need, increment, count, per_axis):
    """The candidate pairs whose arc can reach an angle ``need`` asks for (``a``: flat ``(K
    per_axis,)`` tests' coordinates, ``b``: ``(K, n)`` the buffer's about each of the ``K`` axes,
    ``need``: ``(K per_axis, count)``).

    The buffer is sorted by (z bin, r bin, azimuth), bins of ``eps`` (``eps / 2`` on a dense
    buffer, see below). A pair's arc is
    centred at ``phi_b - phi_a``; in a (z, r) cell at (z, r)-distance ``gap`` from the test its
    half-width is at most ``2 asin(sqrt(eps^2 - gap^2) / (2 sqrt(r_a r_min)))`` (from
    ``|R a - b|^2 = dr^2 + dz^2 + 4 r_a r_b sin^2(d / 2)``, with ``r_min`` the least ``r_b`` of the
    cell that can be within ``eps``). So for a run of wanted angles ``[k1, k2]`` only the buffer
    points with azimuth in ``phi_a + [k1 inc - arc, k2 inc + arc]`` matter: one contiguous range
    of the sorted buffer per (run, cell). Runs of one test closer than twice its widest arc are
    merged first, so that windows do not overlap and no pair is formed twice.

    Finer cells give tighter windows but more of them: the ``eps / 2`` cells are used where the
    ``eps`` cells' windows would hold over ``_DENSE`` points on average (estimated from the points
    per cell, spread evenly in azimuth, before the buffer is sorted).
    """
    ra, pb = a[0], b[1]
    device, n_tests = ra.device, ra.shape[0]
    # runs of wanted angles per test, in one pass: where need switches on and off
    pad = torch.zeros(n_tests, 1, dtype=torch.bool, device=device)
    flips = torch.cat([pad, need, pad], 1)
    edges = (flips[:, 1:] != flips[:, :-1]).nonzero()  # per row: on, off, on, off, ...
    run_t, k_lo, k_hi = edges[0::2, 0], edges[0::2, 1], edges[1::2, 1] - 1
    # merge runs of a test whose windows would overlap (an upper bound on the arc's half-width,
    # 2 asin(eps / (2 sqrt(r_a (r_a - eps))))): no pair is then formed twice in a row
    ratio = eps_max / (2 * torch.sqrt(ra * (ra - eps_max).clamp_min(0)))
    widest = torch.where(ratio < 1, 2 * torch.asin(ratio.clamp(max=1)), math.pi).double()
    new = torch.ones_like(run_t, dtype=torch.bool)
    new[1:] = (run_t[1:] != run_t[:-1]) | ((k_lo[1:] - k_hi[:-1]).double() * increment > 2 * widest[run_t[1:]])
    head = new.nonzero().flatten()
    tail = torch.cat([head[1:] - 1, head.new_tensor([new.numel() - 1])]) if head.numel() else head
    runs = (run_t.index_select(0, head), k_lo.index_select(0, head).double() * increment,
            k_hi.index_select(0, tail).double() * increment)

    cells = _windows(a, b, eps_max, planar, runs, 1, dense=_DENSE)
    cell_b, win, owner, block = cells if cells is not None else _windows(a, b, eps_max, planar, runs, 2)
    cell, lo_ang, hi_ang = win
    k = b[0].shape[0]
    slices = min(_SLICES, 65535 // block)
    if slices >= _MIN_SLICES:
        # a slice table instead of two bisections per window (two lookups, no search): the points sorted by (cell, azimuth slice), each window reads its cell's slices
        # from the one holding its start to the one holding its end (a few points too many,
        # whose arcs are exact: they add no hit where none is). Slice ids fit 16 bits within an
        # axis's block of cells, which numpy sorts by radix, block by block.
        scale = slices / (2 * math.pi)
        ids = cell_b * slices + torch.floor((pb.double() + math.pi) * scale).clamp_(0, slices - 1)  # (K, n)
        order = sort_small(ids)
        if k > 1:  # the blocks' ids after one another
            ids = ids + torch.arange(k, dtype=ids.dtype, device=ids.device)[:, None] * (block * slices)
            cell = cell + torch.div(owner, per_axis, rounding_mode="floor").to(cell.dtype) * block
        start = slice_starts(ids.reshape(-1), k * block * slices, torch.int32)
        first = cell * slices + torch.floor(lo_ang * scale).clamp_(0, slices - 1)
        last = cell * slices + torch.floor(hi_ang * scale).clamp_(0, slices - 1) + 1
        lo, hi = start.index_select(0, first.long()).long(), start.index_select(0, last.long()).long()
        return order, lo, hi, owner
    if k > 1:
        cell_b = cell_b + torch.arange(k, dtype=cell_b.dtype, device=cell_b.device)[:, None] * block
        cell = cell + torch.div(owner, per_axis, rounding_mode="floor").to(cell.dtype) * block
    key_b, order = sort_keys((cell_b * 8 + (pb.double() + math.pi)).reshape(-1))  # keys: cell * 8 + (phi + pi)
    lo = torch.searchsorted(key_b, (cell * 8 + lo_ang).contiguous(), side="left")
    hi = torch.searchsorted(key_b, (cell * 8 + hi_ang).contiguous(), side="right")
    return order, lo, hi, owner


def _windows(a, b, eps_max, planar, runs, split, dense=None):
    """The azimuth windows per (run, cell), cells of ``eps / split``: the buffer's cells ``(K,
    n)``, the windows' ``(cell, lo, hi)`` (ranges of ``phi + pi``), their tests and the cells of
    one axis (``block``); cells are numbered within each axis's block. ``None`` (before the
    windows are built) where ``dense`` is given and the windows would hold more than ``dense``
    points each on average."""
    (ra, pa, za), (rb, _, zb) = a, b
    run_t, run_lo, run_hi = runs
    device, two_pi = ra.device, 2 * math.pi
    bin_w = eps_max / split
    zbin_b, rbin_b = torch.floor(zb / bin_w), torch.floor(rb / bin_w)
    z0 = float(zbin_b.min()) - split - 1
    n_r = float(rbin_b.max()) + 2 * split
    n_z = float(zbin_b.max()) - z0 + 2 * split
    block = int(n_z * n_r)
    cell_b = ((zbin_b - z0) * n_r + rbin_b).double()
    # (z, r) cells near each test: (2 split + 1)^2 bins (2 split + 1 in 2-D), those within eps of
    # (z_a, r_a), each with its own widest arc: 4 r_a r_b sin^2(d / 2) <= eps^2 - gap^2, with
    # r_b >= max(cell, r_a - eps)
    offs = torch.arange(-split, split + 1, device=device, dtype=ra.dtype)
    if planar:
        dz, dr = torch.zeros_like(offs), offs
    else:
        dz, dr = (o.reshape(-1) for o in torch.meshgrid(offs, offs, indexing="ij"))
    zc = torch.floor(za / bin_w)[:, None] + dz
    rc = torch.floor(ra / bin_w)[:, None] + dr
    gz = (zc * bin_w - za[:, None]).clamp_min(0) + (za[:, None] - (zc + 1) * bin_w).clamp_min(0)
    gr = (rc * bin_w - ra[:, None]).clamp_min(0) + (ra[:, None] - (rc + 1) * bin_w).clamp_min(0)
    room = eps_max * eps_max - (gz * gz + gr * gr)
    ok = (room >= 0) & (rc >= 0) & (rc < n_r) & (zc - z0 >= 0) & (zc - z0 < n_z)
    rb_min = torch.maximum(rc * bin_w, ra[:, None] - eps_max).clamp_min(0)
    sine = room.clamp_min(0).sqrt() / (2 * torch.sqrt(ra[:, None] * rb_min))
    arc = torch.where(sine < 1, 2 * torch.asin(sine.clamp(max=1)), math.pi).double() + 1e-4  # slack
    cell = ((zc - z0) * n_r + rc).double()  # (T, C)

    # azimuth windows of buffer points per (run, cell): phi_a + [lo - arc, hi + arc], split at pi
    # (the (run, cell) pairs by index: one nonzero, not a boolean mask per array)
    n_c = ok.shape[1]
    pick = ok.index_select(0, run_t).reshape(-1).nonzero().squeeze(1)
    seg_run = torch.div(pick, n_c, rounding_mode="floor")
    seg_t = run_t.index_select(0, seg_run)
    flat = seg_t * n_c + (pick - seg_run * n_c)  # (test, cell)
    seg_arc = arc.reshape(-1).index_select(0, flat)
    lo_ang = run_lo.index_select(0, seg_run) - seg_arc
    length = (run_hi - run_lo).index_select(0, seg_run).add_(seg_arc, alpha=2)
    seg_cell = cell.reshape(-1).index_select(0, flat)
    if dense is not None:
        # the expected points in the windows, as if every axis's points were spread like all of
        # them (an estimate: it only picks the cell size)
        per_cell = torch.bincount(cell_b.reshape(-1).long(), minlength=block).double() / cell_b.shape[0]
        load = float((per_cell.index_select(0, seg_cell.long()) * length.clamp(0, two_pi)).sum()) / two_pi
        if load > dense * max(1, seg_cell.numel()):
            return None  # dense: the caller asks for finer cells (the windows are not built)
    first = torch.remainder(pa.index_select(0, seg_t).double() + lo_ang + math.pi, two_pi) - math.pi
    last = first + length
    every = length >= two_pi
    a1 = torch.where(every, -math.pi, first)
    b1 = torch.where(every, math.pi, last.clamp(max=math.pi))
    b2 = torch.where(every | (last <= math.pi), -2 * math.pi, last - two_pi)  # the wrapped part
    # per window: its cell and its range of phi + pi, in [0, 2 pi]
    lo_win = torch.cat([a1 + math.pi, torch.zeros_like(a1)])
    hi_win = torch.cat([b1 + math.pi, b2 + math.pi])
    keep = (hi_win >= lo_win).nonzero().squeeze(1)
    seg = torch.remainder(keep, max(1, seg_cell.numel()))  # the window's segment: either half
    win = seg_cell.index_select(0, seg), lo_win.index_select(0, keep), hi_win.index_select(0, keep)
    return cell_b, win, seg_t.index_select(0, seg), block


def _accumulate(a, b, rad, eps_max, lo, hi, owner, increment, count):
    """Arcs of the pairs ``(owner[s], lo[s]:hi[s])`` summed on a difference array per test.

    ``a``, ``b``: ``(3, T)`` and ``(3, N)`` rows ``(r, phi, z)`` of the tests and the (sorted) buffer.
    """
    device, n_tests = a.device, a.shape[1]
    lengths = (hi - lo).clamp_min(0)
    width = 2 * count + 1
    # reused scratch, zeroed: a fresh 1.5 MB array page-faults after other work freed memory
    diff = scratch("diff", n_tests * width, torch.int32, device).zero_()
    period = 2 * math.pi / increment  # the circle, in grid steps
    # per point, not per pair, as rows of one (M, 5) gather a side (a row gather is about half
    # the cost of column gathers): r (doubled on the buffer's side), azimuth in grid steps, z,
    # r^2 (negated on the tests' side, so that one subtraction gives r_a^2 + r_b^2 - eps^2 with
    # the other differences) and each test's first slot in the difference array, where the work
    # dtype holds it exactly (float32: below 2^24 slots; past that it is added in int64 below)
    eps2 = rad * rad if rad is not None else eps_max**2
    exact = n_tests * width < (1 << 24 if a.dtype == torch.float32 else 1 << 53)
    start = torch.arange(n_tests, device=device, dtype=a.dtype) * (width if exact else 0)
    rows_a = torch.stack([a[0], a[1] / increment, a[2], -a[0] * a[0], -start], 1)
    rows_b = torch.stack([2 * b[0], b[1] / increment, b[2], b[0] * b[0] - eps2, torch.zeros_like(b[0])], 1)
    for ti, bi in segment_pairs(owner, lo, lengths, _CHUNK, reuse=True):
        # in place or into reused scratch tensors: each fresh tensor of a chunk's size costs
        # more than the arithmetic on it (see scratch.py)
        m, f = ti.numel(), a.dtype
        pa = torch.index_select(rows_a, 0, ti, out=scratch("pa", 5 * m, f, device).view(m, 5))
        pb = torch.index_select(rows_b, 0, bi, out=scratch("pb", 5 * m, f, device).view(m, 5))
        work = torch.mul(pa[:, 0], pb[:, 0], out=scratch("work", m, f, device))  # 2 r_a r_b
        diffs = pb.sub_(pa)  # (2 r_b - r_a, u_b - u_a, z_b - z_a, r_a^2 + r_b^2 - eps^2, row start)
        du, dz, num, base = diffs.unbind(1)[1:]
        # cos(alpha) = (r1^2 + r2^2 + dz^2 - eps^2) / (2 r1 r2); a radius of 0 gives +-inf (no arc /
        # the whole circle) or 0 / 0 (exactly eps away at every angle: the whole circle)
        cos_a = torch.addcmul(num, dz, dz, out=scratch("cos", m, f, device)).div_(work)
        cos_a.nan_to_num_(nan=-2.0, posinf=2.0, neginf=-2.0)
        whole = torch.le(cos_a, -1, out=scratch("whole", m, torch.bool, device))
        # half-width in grid steps; negative for a pair with no arc (cos > 1), which then ends
        # with an empty range below (arithmetic rather than torch.where, the slower of the two here)
        beyond = torch.sub(cos_a, 1, out=work).clamp_min_(0)
        half = cos_a.clamp_(-1.0, 1.0).acos_().div_(increment).sub_(beyond)
        # branch-free: each pair adds one range [k0, k1) of slots on a doubled circle (folded
        # below: slots 0..count-1 hold the grid angles, slots count+j the angles 2 pi + j * increment;
        # an angle covered twice is still one hit)
        k0 = torch.sub(du, half, out=work).remainder_(period)  # the arc's start
        k1 = half.mul_(2).add_(k0)  # its end
        k1.add_(torch.ge(k1, period, out=scratch("wrap", m, torch.bool, device)), alpha=count - period)
        k1.floor_().add_(1)
        k0.ceil_().clamp_max_(count)
        # at least [k0, k0): nothing; the whole circle (cos <= -1) at least [k0, k0 + count)
        least = torch.add(k0, whole, alpha=count, out=scratch("least", m, f, device))
        torch.maximum(k1, least, out=k1).clamp_max_(2 * count)
        # +1 at k0, -1 at k1 in the test's row
        if exact:  # int32 indices: less traffic than int64
            k0 = scratch("k0", m, torch.int32, device).copy_(k0.add_(base))
            k1 = scratch("k1", m, torch.int32, device).copy_(k1.add_(base))
        else:
            k0, k1 = k0.long().add_(ti, alpha=width), k1.long().add_(ti, alpha=width)
        one = ones(m, torch.int32, device)
        diff.index_add_(0, k0, one)
        diff.index_add_(0, k1, one, alpha=-1)
    # in place, int32: torch promotes an int32 cumsum with a fresh output to int64 (twice the memory, a slower kernel)
    run = diff.view(n_tests, width).cumsum_(1)
    head = run[:, :count].add_(run[:, count : 2 * count])  # folded in place: no 0.7 MB temporary to fault
    return head > 0
