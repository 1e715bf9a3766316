"""The orientation of a found group, refined jointly from the buffer's boundary, with its error.

Once discovery knows *which* group maps the buffer into itself, only its orientation is left to
estimate: every element of ``G = R G0 R^T`` moves with one rotation ``R`` (one angle in 2-D, an
axis-angle vector in 3-D). The per-element density test measures orientation badly on filled
shapes: only points near the boundary leave the buffer under a small turn. Orientation lives in
the boundary, so the fit looks at the convex hull. A sample never reaches outside its shape, so
the copies ``g X`` of a buffer under its true group all lie (up to sampling) in one hull, while
under a frame turned by ``delta`` they stick out of each other's by about ``delta`` times the
shape's size. The frame minimises the volume (area in 2-D) of the hull of the union of the
copies: for a uniform density on a G-symmetric convex support that is the maximum-likelihood
frame (the likelihood is ``vol^-N`` on any support that contains the points). The minimum is
V-shaped: a turn makes the copies' flat faces stick out by thin wedges whose volume grows
linearly with it, so a sample pins the frame to about the spacing of the points *along a face's
normal* (``~ L / N`` for ``N`` uniform points), far finer than the density overlap of one
element. (The hull's mean width, or a least-squares fit of support functions, grow only
quadratically there and lose most of it.) A shape whose hull is rounder than its group (a
symmetry carried by the density alone) gives the fit nothing: it then reports a large error
and is not snapped.

Standard error: the estimator is an extreme-value statistic, whose rate is not ``N^(-1/2)``
(``N^(-1)`` on flat faces, slower on curved ones) and whose bootstrap is inconsistent. So the
error comes from fits on *disjoint parts at two sizes* (:mod:`.parts`): quarters and
eighths in 2-D, halves and quarters in 3-D, each part fitted on its own; the parts of one
buffer share its extremes, so small parts matter. On 100 axis-aligned 2000-point squares
and rectangles the 99th percentile of ``error / sigma_N`` is 3.4-4.5 from quarters and
eighths, 6.7-10.9 from halves and quarters.

Snapping: the exact frames near the refined one (axes and mirrors along coordinate axes and
their diagonals; in 2-D mirror lines at multiples of 45 degrees) are offered, and the nearest
is taken when it lies inside the fit's confidence region at level ``1 - SNAP_LEVEL``: a true
exact frame is refused with probability ``SNAP_LEVEL`` for a Gaussian error, about 1 in 100
on 2000-point squares and rectangles, whose error has a heavier tail (BENCHMARKS.md). The
variance comes from a few parts, so the region is Hotelling's: ``|delta|^2 / sigma^2`` against
``r F(r, r nu)`` for ``r`` identified directions and ``nu`` degrees of freedom of the parts'
spread (a Student-t interval in 2-D), not the chi-square one that a known variance would
give. The density test cannot make this call: its resolution is its tolerance (degrees), so it
could not refuse to snap a cloud turned by one degree.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import torch

from ..groups import Group
from ..transforms import describe_matrix, rotation_2d, rotation_3d
from .parts import parts_error

__all__ = ["FrameFit", "f_quantile", "fit_frame", "hull_vertices", "orient_group", "snap_frame", "union_volume"]

SNAP_LEVEL = 1e-3  # the snap region's level (module docstring: what it refuses in practice)
# (parts k, partitions) at two sizes, the first plan the buffer (or its blocks) allows: the
# buffer cut this many times into k disjoint parts (small parts: see the module docstring).
# 2-D searches are cheap (12 + 14 degrees of freedom); a 3-D evaluation costs a 3-D hull.
_PARTS = {2: (((4, 4), (8, 2)), ((2, 8), (4, 4))), 3: (((2, 2), (4, 1)),)}

_MAX_COPIES = {2: 16, 3: 8}  # copies in the union: a 3-D hull's cost grows with them
_MAX_POLLS = 40
# radians: the search's last step (a 2-D evaluation is cheap; 3-D ones cost a 3-D hull each,
# and 2e-5 rad is a small fraction of a 4000-point box's error)
_TOL = {2: 1e-6, 3: 2e-5}
# a part's estimate is needed to a fraction of the parts' spread (>= 5e-4 rad in 2-D at 2000
# points, >= 1e-3 rad in 3-D at 4000); it is also the stated error's floor (fit_frame)
_PART_TOL = {2: 1e-5, 3: 1e-4}


def _generators(d: int, dtype, device) -> torch.Tensor:
    """The basis of so(d): ``(1, 2, 2)`` or ``(3, 3, 3)`` skew matrices."""
    if d == 2:
        return torch.tensor([[[0.0, -1.0], [1.0, 0.0]]], dtype=dtype, device=device)
    k = torch.zeros(3, 3, 3, dtype=dtype, device=device)
    for a, (i, j) in enumerate(((2, 1), (0, 2), (1, 0))):
        k[a, i, j], k[a, j, i] = 1.0, -1.0
    return k


def _log(r: torch.Tensor) -> torch.Tensor:
    """Axis-angle vector (3-D) or angle (2-D, shape (1,)) of a rotation matrix."""
    if r.shape[-1] == 2:
        return torch.atan2(r[1, 0], r[0, 0]).reshape(1)
    info = describe_matrix(r)
    if info["kind"] == "identity":
        return torch.zeros(3, dtype=r.dtype, device=r.device)
    ang = info["angle"]
    if ang > math.pi:
        ang -= 2 * math.pi
    return torch.tensor(info["axis"], dtype=r.dtype, device=r.device) * ang


def _moving(elements: torch.Tensor) -> torch.Tensor:
    """The elements a change of frame moves (not +-I; in 2-D only the mirrors)."""
    d = elements.shape[-1]
    eye = torch.eye(d, dtype=elements.dtype, device=elements.device)
    central = ((elements - eye).abs().amax(dim=(1, 2)) < 1e-9) | ((elements + eye).abs().amax(dim=(1, 2)) < 1e-9)
    keep = ~central
    if d == 2:
        keep &= torch.linalg.det(elements) < 0
    return elements[keep]


def _identified(elements: torch.Tensor) -> torch.Tensor:
    """``(d_so, r)`` orthonormal basis of the frame directions that change the group.

    A turn ``exp(delta)`` leaves ``G`` unchanged to first order when ``[K_delta, g] = 0`` for
    every element ``g`` (e.g. a turn about a single mirror's normal): those directions carry no
    information and are projected out.
    """
    d = elements.shape[-1]
    gens = _generators(d, elements.dtype, elements.device)
    if elements.shape[0] == 0:
        return torch.zeros(gens.shape[0], 0, dtype=elements.dtype, device=elements.device)
    comm = gens[:, None] @ elements[None] - elements[None] @ gens[:, None]  # (a, K, d, d)
    c = comm.reshape(gens.shape[0], -1).T  # (K d d, a)
    _, s, vh = torch.linalg.svd(c, full_matrices=False)
    return vh[s > 1e-6 * max(float(s.max()), 1e-300)].T


@dataclass
class FrameFit:
    """The refined orientation of a group: ``elements = rotation @ start @ rotation.T``.

    Attributes:
        elements: ``(K, d, d)`` the group's elements in the refined frame.
        rotation: ``(d, d)`` the change of frame applied to the starting elements.
        covariance: ``(a, a)`` covariance of the frame's small-angle vector (radians squared;
            ``a = 1`` in 2-D, 3 in 3-D; isotropic in the directions that change the group, zero
            in the others).
        basis: ``(a, r)`` the directions that change the group (the rest are not estimated).
        rate: the estimated rate ``beta`` of the error, ``sigma ~ N^(-beta)``.
        dof: degrees of freedom of the variance, per identified direction.
    """

    elements: torch.Tensor
    rotation: torch.Tensor
    covariance: torch.Tensor
    basis: torch.Tensor
    rate: float
    dof: int = 0

    @property
    def stderr(self) -> float:
        """The frame's standard error in radians, per identified direction (``inf`` when the
        buffer was too small to cut into parts)."""
        if not bool(torch.isfinite(self.covariance).all()):
            return float("inf")
        return float(torch.linalg.eigvalsh(self.covariance).max().clamp_min(0).sqrt())

    def element_stderr(self, element: torch.Tensor) -> float:
        """Standard error (radians) of an element's axis or mirror normal (2-D: mirror line)."""
        if not math.isfinite(self.stderr):
            return float("inf")
        info = describe_matrix(element)
        d = element.shape[-1]
        if d == 2 or info["axis"] is None:
            return self.stderr if d == 2 and info["kind"] == "reflection" else 0.0
        u = torch.tensor(info["axis"], dtype=self.covariance.dtype)
        proj = torch.eye(3, dtype=u.dtype) - torch.outer(u, u)  # a turn about the axis leaves it
        return float(torch.trace(proj @ self.covariance.cpu() @ proj).clamp_min(0).sqrt())


def hull_vertices(points: torch.Tensor) -> np.ndarray | None:
    """The vertices of the convex hull of ``points`` (``None`` when it is flat: no volume)."""
    # imported here: scipy.spatial's import is a large share of a first call, which every
    # `import torchsym` would pay for a fit that only the calibrated mode's finite and 3-D groups run
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415

    p = points.detach().cpu().numpy()
    try:
        return p[ConvexHull(p).vertices]
    except QhullError:
        return None


def union_volume(hull: np.ndarray, moving: np.ndarray, rot: np.ndarray) -> float:
    """Area (2-D) or volume (3-D) of the hull of ``X`` and its copies ``g X``, ``g = R m R^T``."""
    from scipy.spatial import ConvexHull  # noqa: PLC0415 - see hull_vertices

    g = rot @ moving @ rot.T  # (K, d, d)
    copies = np.concatenate([hull[None], hull[None] @ g.transpose(0, 2, 1)]).reshape(-1, hull.shape[1])
    return float(ConvexHull(copies).volume)


def _turn(omega: np.ndarray) -> np.ndarray:
    """``exp`` of a small-angle vector in numpy (the search's inner loop; torch's per-call
    overhead would dominate these 2 x 2 and 3 x 3 products)."""
    if omega.shape[0] == 1:
        c, s = math.cos(omega[0]), math.sin(omega[0])
        return np.array([[c, -s], [s, c]])
    angle = float(np.linalg.norm(omega))
    if angle < 1e-15:
        return np.eye(3)
    x, y, z = omega / angle
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _search(hull: np.ndarray, moving: np.ndarray, basis: torch.Tensor, step: float,
            tol: float | None = None) -> torch.Tensor:
    """Pattern search for the rotation minimising :func:`_union_volume` in the span of ``basis``:
    the ``2 r`` moves of size ``step`` along the basis are tried; the best improving one is taken,
    else the step is halved, down to ``tol`` radians, in at most ``_MAX_POLLS`` rounds (a
    curved hull's shallow minimum would otherwise take hundreds of small moves). (The objective
    is piecewise smooth with a V-shaped minimum: gradients say little there.)"""
    d = hull.shape[1]
    tol = _TOL[d] if tol is None else tol
    b = basis.numpy()
    moves = np.concatenate([b.T, -b.T])  # (2r, a)
    rot = np.eye(d)
    best = union_volume(hull, moving, rot)
    polls = 0
    while step > tol and polls < _MAX_POLLS:
        cands = [_turn(step * mv) @ rot for mv in moves]
        vals = [union_volume(hull, moving, c) for c in cands]
        polls += 1
        i = int(np.argmin(vals))
        if vals[i] < best:
            rot, best = cands[i], vals[i]
        else:
            step /= 2
    return torch.from_numpy(rot)


def fit_frame(points: torch.Tensor, elements: torch.Tensor, *, generator: torch.Generator,
              span: float = 0.05, blocks: torch.Tensor | None = None) -> FrameFit | None:
    """Refine the orientation of the group ``elements`` (``(K, d, d)``) on ``points`` (``(N, d)``).

    ``None`` when no change of frame moves the group (C1, Ci, 2-D rotations only) or the buffer
    has no volume. The fit is local: ``elements`` must be within about ``span`` radians of the
    truth (what the sweep finds is within a few degrees).

    ``blocks`` (``(N,)`` integer block of each row, e.g. the episodes of a buffer in trajectory
    order) makes the parts of the error estimate whole blocks: the extremes of a trajectory
    buffer come in runs (a walk that reached a corner puts many points there), so parts cut
    across trajectories would share them and understate the error.
    """
    pts = points.detach().to(torch.float64).cpu()
    els = elements.detach().to(torch.float64).cpu()
    d = pts.shape[1]
    moving = _moving(els)
    basis = _identified(moving)
    hull = hull_vertices(pts)
    if basis.shape[1] == 0 or hull is None:
        return None
    if moving.shape[0] > _MAX_COPIES[d]:  # an even spread of the elements
        moving = moving[torch.linspace(0, moving.shape[0] - 1, _MAX_COPIES[d]).round().long()]
    rot = _search(hull, moving.numpy(), basis, span / 4)
    refined = (rot @ moving @ rot.T).numpy()
    # the spread of estimates on disjoint parts at two sizes: the error and its rate (parts.py)
    def estimate(rows):
        sub = hull_vertices(pts.index_select(0, rows))
        return None if sub is None else basis.T @ _log(_search(sub, refined, basis, span / 16, _PART_TOL[d]))

    r = basis.shape[1]
    err = parts_error(pts.shape[0], _PARTS[d], estimate, r, generator=generator, blocks=blocks, min_rows=4 * d)
    beta = err.rate
    if err.dof == 0:
        cov_r = err.covariance
    else:
        # isotropic in the identified directions: a few parts cannot estimate a 3 x 3 covariance;
        # no finer than the parts' search resolves: parts that all stop at their start (a thin
        # band's error is below their tolerance) have no spread, not a zero error
        var = max(float(torch.trace(err.covariance)) / r, _PART_TOL[d] ** 2)
        cov_r = torch.eye(r, dtype=torch.float64) * var
    cov = basis @ cov_r @ basis.T
    return FrameFit(rot @ els @ rot.T, rot, cov, basis, beta, err.dof)


# --------------------------------------------------------------------------- snapping

def _simple_axes(dtype) -> torch.Tensor:
    v = torch.tensor([p for p in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(p)], dtype=dtype)
    return v / v.norm(dim=1, keepdim=True)


def _snap_rotation_2d(elements: torch.Tensor) -> torch.Tensor | None:
    """The smallest turn putting one of the group's mirror lines on a coordinate axis or a
    diagonal (multiples of 45 degrees); ``None`` for a group without mirrors (a rotation group
    of the plane has no frame). Only these frames are offered: every axis-aligned regular
    polygon has a mirror on one, and each extra exact frame is another place where a generic
    turn within the fit's error gets snapped."""
    mirrors = elements[torch.linalg.det(elements) < 0]
    if mirrors.shape[0] == 0:
        return None
    step = math.pi / 4
    turns = [round(p / step) * step - p for p in (describe_matrix(m)["angle"] for m in mirrors)]
    best = min(turns, key=abs)
    return rotation_2d(torch.tensor([best], dtype=elements.dtype), dtype=elements.dtype)[0]


def _snap_rotation_3d(elements: torch.Tensor) -> torch.Tensor | None:
    """The rotation taking every element's axis (or mirror normal) onto the nearest simple
    direction at once (a least-squares fit of the axes, Kabsch), if that makes all of them exact;
    else ``None``."""
    simple = _simple_axes(elements.dtype)
    axes = [torch.tensor(i["axis"], dtype=elements.dtype) for i in map(describe_matrix, elements)
            if i["axis"] is not None]
    if not axes:
        return None
    a = torch.stack(axes)  # (K, 3)
    cos = a @ simple.T
    t = simple[cos.abs().argmax(dim=1)]
    t = t * torch.sign((t * a).sum(dim=1, keepdim=True))  # the target on the axis's side
    u, _, vh = torch.linalg.svd(t.T @ a)
    q = u @ torch.diag(torch.tensor([1.0, 1.0, float(torch.linalg.det(u @ vh))], dtype=a.dtype)) @ vh
    if float((a @ q.T - t).abs().max()) > 0.05:  # the axes are not one turn away from simple ones
        return None
    return q


def _rotation_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    axis = torch.linalg.cross(a, b)
    s, c = float(axis.norm()), float(a @ b)
    if s < 1e-15:
        return torch.eye(3, dtype=a.dtype)
    return rotation_3d(axis / s, torch.tensor([math.atan2(s, c)], dtype=a.dtype))[0]


def snap_frame(fit: FrameFit) -> tuple[torch.Tensor, float] | None:
    """The exact frame nearest the refined one, if the fit cannot tell them apart.

    Returns ``(Q, distance)`` with ``Q @ fit.elements @ Q.T`` the snapped group and ``distance``
    the Mahalanobis distance in standard errors, or ``None`` when the nearest exact frame lies
    farther than the fit's ``1 - SNAP_LEVEL`` confidence region reaches (or there is none).
    """
    els = fit.elements.cpu()
    d = els.shape[-1]
    q = _snap_rotation_2d(els) if d == 2 else _snap_rotation_3d(els)
    if q is None:
        return None
    return _within_error(fit, q)


def f_quantile(p: float, d1: float, d2: float) -> float:
    """The ``p`` quantile of Fisher's F distribution with ``(d1, d2)`` degrees of freedom.

    ``x = d1 F / (d1 F + d2)`` is Beta(d1/2, d2/2); its upper tail is integrated numerically
    (Simpson, in ``u = 1 - x`` where the density is smooth for the tails asked for here) and
    the quantile found by bisection. Written here because importing ``scipy.stats`` takes longer
    than a whole 2-D discovery.
    """
    a, b = d1 / 2, d2 / 2
    log_beta = math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)

    def upper(x: float) -> float:  # P(X > x)
        u = np.linspace(0.0, 1.0 - x, 4001)
        dens = np.exp((a - 1) * np.log1p(-np.minimum(u, 1 - 1e-300)) + (b - 1) * np.log(np.maximum(u, 1e-300))
                      - log_beta)
        h = (1.0 - x) / 4000
        return float(h / 3 * (dens[0] + dens[-1] + 4 * dens[1:-1:2].sum() + 2 * dens[2:-1:2].sum()))

    lo, hi = 0.0, 1.0
    for _ in range(60):  # bisection on x in (0, 1)
        mid = 0.5 * (lo + hi)
        if upper(mid) > 1 - p:
            lo = mid
        else:
            hi = mid
    x = 0.5 * (lo + hi)
    return d2 * x / (d1 * (1 - x))


def _within_error(fit: FrameFit, q: torch.Tensor) -> tuple[torch.Tensor, float] | None:
    """``(q, distance)`` when the turn ``q`` lies inside the fit's confidence region, else ``None``."""
    delta = fit.basis.T @ _log(q)  # the identified part of the snapping turn
    cov = fit.basis.T @ fit.covariance @ fit.basis
    # a floor of 1e-9 rad: a noise-free buffer still allows the snap of round-off
    cov = cov + torch.eye(cov.shape[0], dtype=cov.dtype) * 1e-18
    dist = float((delta @ torch.linalg.solve(cov, delta)).clamp_min(0).sqrt())
    r = delta.numel()
    if fit.dof == 0 or dist**2 > r * f_quantile(1 - SNAP_LEVEL, r, r * fit.dof):
        return None
    return q, dist


# --------------------------------------------------------------------------- the group's frame

_CONTINUOUS_TURNS = 4  # a continuous group is fitted through this many rotations per coset


def _passes(test, threshold: float, mats: torch.Tensor) -> bool:
    return mats.shape[0] == 0 or bool((test(mats) >= threshold).all())


def orient_group(group: Group, points: torch.Tensor, test, threshold: float, *,
                 generator: torch.Generator, blocks: torch.Tensor | None = None,
                 bounds=None) -> tuple[Group, dict | None]:
    """Refine the found ``group``'s orientation on ``points`` and snap it where the fit allows.

    The refined (and the snapped) group must still pass the calibrated ``test`` on every element,
    else the previous one is kept. Returns the group and a summary: ``stderr`` (radians, per
    identified direction), ``rate``, ``refined``, ``snapped``, ``snap_distance`` (standard errors
    in the Mahalanobis sense; ``None`` when nothing was near) and ``fit`` (the :class:`FrameFit`,
    not serialised); ``None`` when the group has no orientation to fit. ``blocks``: as
    :func:`fit_frame`. ``bounds``: the three-way decision's ``(M, d, d) -> (M, 2)`` lower and
    upper bounds; with it a group passes when none of its elements is rejected and at least half
    are accepted (the assembly's closure rule), instead of every element passing ``test``.
    """
    if group.is_finite and group.order == 1:
        return group, None
    if not group.is_finite and group.axis is None:
        return group, None  # every rotation about the origin (2-D; SO(3), O(3)): no orientation
    els = group.elements if group.is_finite else group.discretize(_CONTINUOUS_TURNS).elements
    fit = fit_frame(points, els, generator=generator, blocks=blocks)
    if fit is None:
        return group, None
    info = {"stderr": fit.stderr, "rate": fit.rate, "refined": False, "snapped": False,
            "snap_distance": None, "fit": fit}

    def rebuild(rot: torch.Tensor) -> Group | None:
        try:
            if group.is_finite:
                return Group.from_matrices(rot @ group.elements @ rot.T, atol=1e-6)
            reps = group.coset_representatives
            return Group.continuous(axis=rot @ group.axis, extra=rot @ reps[1:] @ rot.T if reps.shape[0] > 1
                                    else None, dim=3, atol=1e-6)
        except ValueError:
            return None

    def checked(candidate: Group | None) -> bool:
        if candidate is None:
            return False
        mats = candidate.elements if candidate.is_finite else candidate.discretize(_CONTINUOUS_TURNS).elements
        if bounds is not None:
            b = bounds(mats[1:])
            return bool((b[:, 1] >= threshold).all()) and float((b[:, 0] >= threshold).double().mean()) >= 0.5
        return _passes(test, threshold, mats[1:])

    refined = rebuild(fit.rotation)
    if not checked(refined):
        return group, info
    info["refined"] = True
    snap = snap_frame(fit) if group.is_finite else _snap_axis(fit, group.axis)
    if snap is not None:
        q, info["snap_distance"] = snap
        snapped = rebuild(q @ fit.rotation)
        if checked(snapped):
            info["snapped"] = True
            return snapped, info
    return refined, info


def _snap_axis(fit: FrameFit, axis: torch.Tensor) -> tuple[torch.Tensor, float] | None:
    """:func:`snap_frame` for a continuous group: its (refined) axis onto the nearest simple one."""
    u = fit.rotation @ axis.to(fit.rotation.dtype)
    simple = _simple_axes(u.dtype)
    s = simple[int(torch.argmax(simple @ u))]
    q = _rotation_between(u, s)
    return _within_error(fit, q)
