"""Snapping: an approximate orthogonal matrix rebuilt exactly from its rounded (kind, axis, angle).

:meth:`Group.from_matrices <torchsym.groups.Group.from_matrices>` takes measured matrices (a few
1e-4 off); their products only close into a finite group once each is moved onto the exact
element it approximates: the angle to the nearest :math:`2\\pi k/n` with the smallest ``n``, the
3-D axis to a coordinate, diagonal, icosahedral or in-plane multiple-of-:math:`\\pi/12` axis.
"""

from __future__ import annotations

import itertools
import math

import torch

from torchsym.groups.matrices import DTYPE
from torchsym.transforms import describe_matrix, reflection_2d, reflection_3d
from torchsym.transforms import rotation_2d, rotation_3d, rotoreflection_3d


def snap_angle(theta: float, atol: float, max_order: int) -> tuple[float, bool]:
    """Nearest ``2 pi k / n`` with the smallest ``n <= max_order`` within ``atol``."""
    two_pi = 2 * math.pi
    theta %= two_pi
    for n in range(1, max_order + 1):
        cand = two_pi * round(theta * n / two_pi) / n
        if abs(theta - cand) <= atol:
            return cand % two_pi, True
    return theta, False


def _build_candidate_axes() -> torch.Tensor:
    """Unit axes worth snapping to, both signs: entries in {0, +-1}, icosahedral, in-plane pi/12."""
    vecs: list[tuple[float, float, float]] = []
    vecs += [v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(v)]
    phi = (1 + 5**0.5) / 2
    for base in ((0.0, 1.0, phi), (0.0, 1.0, phi * phi), (1.0, phi, phi * phi)):
        for perm in itertools.permutations(base):
            for signs in itertools.product((-1.0, 1.0), repeat=3):
                vecs.append(tuple(s * c for s, c in zip(signs, perm)))
    for i, j in ((0, 1), (1, 2), (0, 2)):
        for k in range(24):
            v = [0.0, 0.0, 0.0]
            v[i], v[j] = math.cos(math.pi * k / 12), math.sin(math.pi * k / 12)
            vecs.append(tuple(v))
    t = torch.tensor(vecs, dtype=DTYPE)
    t = t / t.norm(dim=1, keepdim=True)
    return torch.unique(torch.round(t, decimals=12), dim=0)


_CANDIDATE_AXES = _build_candidate_axes()


def snap_axis(axis: torch.Tensor, atol: float) -> tuple[torch.Tensor, bool]:
    best = int(torch.argmax(_CANDIDATE_AXES @ axis))
    cand = _CANDIDATE_AXES[best]
    if float((cand - axis).abs().max()) <= atol:
        return cand.clone(), True
    return axis, False


def snap_matrix(
    m: torch.Tensor, atol: float, max_order: int, snap_axes: bool
) -> tuple[torch.Tensor, dict]:
    """Rebuild one orthogonal matrix from its snapped (kind, axis, angle)."""
    d = m.shape[-1]
    info = describe_matrix(m, atol=1e-12)
    kind = info["kind"]
    out = {"kind": kind, "angle": None, "angle_snapped": True, "axis_snapped": False}
    eye = torch.eye(d, dtype=DTYPE)
    if kind == "identity":
        return eye, out
    if d == 2:
        if kind == "rotation":
            a, ok = snap_angle(info["angle"], atol, max_order)
            out.update(angle=info["angle"], angle_snapped=ok)
            return rotation_2d([a], dtype=DTYPE)[0], out
        two_psi, _ = snap_angle(2 * info["angle"], atol, max_order)
        return reflection_2d([two_psi / 2], dtype=DTYPE)[0], out
    if kind == "inversion":
        return -eye, out
    axis = torch.tensor(info["axis"], dtype=DTYPE)
    if snap_axes:
        axis, out["axis_snapped"] = snap_axis(axis, atol)
    if kind == "reflection":
        return reflection_3d(axis)[0], out
    a, ok = snap_angle(info["angle"], atol, max_order)
    out.update(angle=info["angle"], angle_snapped=ok)
    if kind == "rotation":
        return rotation_3d(axis, [a])[0], out
    if a == 0.0:
        return reflection_3d(axis)[0], out
    if abs(a - math.pi) < 1e-15:
        return -eye, out
    return rotoreflection_3d(axis, [a])[0], out
