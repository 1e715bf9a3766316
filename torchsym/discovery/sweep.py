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
"""

from __future__ import annotations

import math

import torch

from ..transforms import perpendicular

__all__ = ["sweep_hits", "angle_grid"]

_PAIR_BUDGET = 1 << 22


def angle_grid(increment: float, count: int, *, dtype=torch.float64, device=None) -> torch.Tensor:
    return torch.arange(count, dtype=dtype, device=device) * increment


def _cylindrical(points: torch.Tensor, axis: torch.Tensor | None):
    if axis is None:  # 2-D: the axis is normal to the plane
        x, y = points[:, 0], points[:, 1]
        z = torch.zeros_like(x)
    else:
        e1 = perpendicular(axis)
        e2 = torch.linalg.cross(axis, e1)
        x, y, z = points @ e1, points @ e2, points @ axis
    return torch.hypot(x, y), torch.atan2(y, x), z


def sweep_hits(
    tests: torch.Tensor,
    buffer: torch.Tensor,
    axis: torch.Tensor | None,
    increment: float,
    count: int,
    radius,
) -> torch.Tensor:
    """Which test points land within the radius of a buffer point, at every grid angle.

    Args:
        tests: ``(T, d)`` test points (already pre-transformed for non-rotation families).
        buffer: ``(N, d)`` buffer points.
        axis: unit 3-vector (3-D) or ``None`` (2-D).
        increment: grid step in radians; the grid is ``k * increment`` for ``k < count``, all
            in ``[0, 2*pi)``.
        count: number of grid angles.
        radius: a positive float, or an ``(N,)`` tensor of per-buffer-point radii.

    Returns:
        ``(T, count)`` bool tensor: ``hits[i, k]`` iff ``R(k * increment) tests[i]`` is within
        ``radius`` of some buffer point.
    """
    device = tests.device
    work = torch.float64 if tests.dtype == torch.float64 else torch.float32
    tests, buffer = tests.to(work), buffer.to(work)
    if axis is not None:
        axis = axis.to(device=device, dtype=work)
        axis = axis / axis.norm()
    per_point = isinstance(radius, torch.Tensor) and radius.dim() == 1
    rad = radius.to(device=device, dtype=work) if per_point else None
    eps_max = float(rad.max()) if per_point else float(radius)

    ra, pa, za = _cylindrical(tests, axis)
    rb, pb, zb = _cylindrical(buffer, axis)
    # candidates for a test: |r_b - r_a| <= eps and (3-D) z_b within eps of z_a. The buffer is
    # sorted by (z bin, r) with bins of eps / 2, so the candidates of each of the five nearest
    # z bins form one contiguous range, found by bisection.
    if axis is None:
        key_b = rb
        seg_lo_key, seg_hi_key = (ra - eps_max)[:, None], (ra + eps_max)[:, None]
    else:
        bin_w = eps_max / 2
        span = float(rb.max()) + 4 * eps_max + 1.0  # r range per bin, with room either side
        zbin_b = torch.floor(zb / bin_w)
        key_b = zbin_b * span + rb
        offsets = torch.arange(-2, 3, device=device, dtype=work)
        zbin_a = torch.floor(za / bin_w)[:, None] + offsets
        seg_lo_key = zbin_a * span + (ra - eps_max)[:, None]
        seg_hi_key = zbin_a * span + (ra + eps_max)[:, None]
    key_b, order = torch.sort(key_b)
    rb, pb, zb = rb[order], pb[order], zb[order]
    if per_point:
        rad = rad[order]
    n_tests = tests.shape[0]
    n_seg = seg_lo_key.shape[1]
    lo = torch.searchsorted(key_b, seg_lo_key.reshape(-1).contiguous(), side="left")
    hi = torch.searchsorted(key_b, seg_hi_key.reshape(-1).contiguous(), side="right")
    lengths = (hi - lo).clamp_min(0)
    owner = torch.arange(n_tests, device=device).repeat_interleave(n_seg)

    width = 2 * count + 1
    diff = torch.zeros(n_tests * width, dtype=torch.int32, device=device)
    two_pi = 2 * math.pi
    # chunk the segments so that each chunk holds at most _PAIR_BUDGET pairs
    cum = torch.cumsum(lengths, 0).cpu()
    n_all = lengths.shape[0]
    bounds, start = [], 0
    while start < n_all:
        base = int(cum[start - 1]) if start > 0 else 0
        stop = int(torch.searchsorted(cum, torch.tensor(base + _PAIR_BUDGET, dtype=cum.dtype), side="right"))
        stop = max(stop, start + 1)
        bounds.append((start, min(stop, n_all)))
        start = stop
    for s, e in bounds:
        ln = lengths[s:e]
        total = int(ln.sum())
        if total == 0:
            continue
        ti = torch.repeat_interleave(owner[s:e], ln)
        offsets = torch.cumsum(ln, 0) - ln
        within = torch.arange(total, device=device) - torch.repeat_interleave(offsets, ln)
        bi = lo[s:e].repeat_interleave(ln) + within

        r1, r2 = ra[ti], rb[bi]
        eps2 = (rad[bi] ** 2) if per_point else eps_max**2
        num = r1 * r1 + r2 * r2 + (za[ti] - zb[bi]) ** 2 - eps2
        den = 2 * r1 * r2
        # branch-free: each pair adds one range [k0, k1) on a doubled circle (0 to 4 pi, folded
        # below); pairs with no arc get an empty range, a whole-circle arc gets [0, count)
        cos_a = torch.where(den > 0, num / den.clamp_min(1e-30), torch.where(num <= 0, -2.0, 2.0))
        alpha = torch.acos(cos_a.clamp(-1.0, 1.0))
        arc_lo = torch.remainder(pb[bi] - pa[ti] - alpha, two_pi)
        arc_hi = arc_lo + 2 * alpha
        # slots 0..count-1 hold the grid angles, slots count+j the angles 2 pi + j * increment
        k0 = torch.ceil(arc_lo / increment).clamp_max(count)
        k1 = torch.where(arc_hi < two_pi, torch.floor(arc_hi / increment) + 1,
                         count + torch.floor((arc_hi - two_pi) / increment) + 1).clamp(max=2 * count)
        k0 = torch.where(cos_a <= -1, 0.0, k0)
        k1 = torch.where(cos_a <= -1, float(count), torch.where(cos_a > 1, k0, torch.maximum(k1, k0)))
        rows = ti * width
        ones = torch.ones_like(rows, dtype=torch.int32)
        diff.index_add_(0, torch.cat([rows + k0.long(), rows + k1.long()]), torch.cat([ones, -ones]))
    run = torch.cumsum(diff.view(n_tests, width), dim=1)
    return (run[:, :count] + run[:, count : 2 * count]) > 0
