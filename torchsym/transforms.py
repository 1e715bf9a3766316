"""Orthogonal transformations of the plane and of space, batched.

Every function returns a ``(K, d, d)`` tensor for ``K`` parameters, so that a whole family of
candidates is built in one call. Angles are in radians. Conventions:

* 2-D rotation by :math:`\\theta`: :math:`R_\\theta = [[\\cos\\theta, -\\sin\\theta],
  [\\sin\\theta, \\cos\\theta]]`.
* 2-D reflection across the line through the origin at angle :math:`\\psi` from the x-axis:
  :math:`S_\\psi = R_{2\\psi} F` with :math:`F = \\mathrm{diag}(1, -1)`; its unit normal is
  :math:`(-\\sin\\psi, \\cos\\psi)`.
* 3-D rotation about the unit axis :math:`u` (right-handed, Rodrigues).
* 3-D reflection across the plane with unit normal :math:`n`: :math:`I - 2 n n^\\top`.
* 3-D rotoreflection about :math:`u`: :math:`R_u(\\theta)(I - 2 u u^\\top)`; at
  :math:`\\theta = \\pi` it is the inversion :math:`-I`.
"""

from __future__ import annotations

import math

import torch

__all__ = [
    "rotation_2d",
    "reflection_2d",
    "rotation_3d",
    "reflection_3d",
    "rotoreflection_3d",
    "describe_matrix",
    "element_label",
    "perpendicular",
    "vec_perpendicular",
    "vec_dot",
    "vec_cross",
    "mat_det",
]


def _angles(angles, like: torch.Tensor | None = None, dtype=None, device=None) -> torch.Tensor:
    if like is not None:
        dtype, device = like.dtype, like.device
    if dtype is None and isinstance(angles, torch.Tensor) and angles.is_floating_point():
        dtype = angles.dtype
    t = torch.as_tensor(angles, dtype=dtype or torch.get_default_dtype(), device=device)
    return t.reshape(-1)


def rotation_2d(angles, *, dtype=None, device=None) -> torch.Tensor:
    """Planar rotations, ``(K,) -> (K, 2, 2)``."""
    a = _angles(angles, dtype=dtype, device=device)
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)


def reflection_2d(line_angles, *, dtype=None, device=None) -> torch.Tensor:
    """Reflections across lines through the origin at the given angles, ``(K,) -> (K, 2, 2)``."""
    a = 2 * _angles(line_angles, dtype=dtype, device=device)
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([torch.stack([c, s], -1), torch.stack([s, -c], -1)], -2)


def _unit(v: torch.Tensor, name: str) -> torch.Tensor:
    norm = v.norm(dim=-1, keepdim=True)
    if bool((norm <= 0).any()):
        raise ValueError(f"{name} must be non-zero vectors")
    return v / norm


def rotation_3d(axes, angles) -> torch.Tensor:
    """Rotations about unit axes, ``axes (K, 3) or (3,)``, ``angles (K,)`` -> ``(K, 3, 3)``."""
    axes = torch.as_tensor(axes)
    if not axes.is_floating_point():
        axes = axes.to(torch.get_default_dtype())
    a = _angles(angles, like=axes)
    u = _unit(axes.reshape(-1, 3), "axes").expand(a.shape[0], 3) if axes.dim() == 1 else _unit(axes, "axes")
    k = torch.zeros(u.shape[0], 3, 3, dtype=u.dtype, device=u.device)
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -u[:, 2], u[:, 1], -u[:, 0]
    k = k - k.transpose(1, 2)
    s, c = torch.sin(a)[:, None, None], torch.cos(a)[:, None, None]
    eye = torch.eye(3, dtype=u.dtype, device=u.device)
    return eye + s * k + (1 - c) * (k @ k)


def reflection_3d(normals) -> torch.Tensor:
    """Reflections across planes through the origin, ``normals (K, 3) or (3,)`` -> ``(K, 3, 3)``."""
    n = torch.as_tensor(normals)
    if not n.is_floating_point():
        n = n.to(torch.get_default_dtype())
    n = _unit(n.reshape(-1, 3), "normals")
    return torch.eye(3, dtype=n.dtype, device=n.device) - 2 * n[:, :, None] * n[:, None, :]


def rotoreflection_3d(axes, angles) -> torch.Tensor:
    """Rotation about ``u`` composed with the reflection across the plane normal to ``u``."""
    rot = rotation_3d(axes, angles)
    u = torch.as_tensor(axes, dtype=rot.dtype, device=rot.device).reshape(-1, 3)
    return rot @ reflection_3d(u.expand(rot.shape[0], 3))


def perpendicular(u: torch.Tensor) -> torch.Tensor:
    """A unit vector perpendicular to the unit 3-vector ``u`` (deterministic choice)."""
    u = u / u.norm()
    helper = torch.zeros_like(u)
    helper[int(torch.argmin(u.abs()))] = 1.0
    v = torch.linalg.cross(u, helper)
    return v / v.norm()


def vec_dot(a, b) -> float:
    """The dot product of two vectors given as sequences of floats (plain Python: for the few
    small vectors of group construction, a tensor call costs more than the arithmetic)."""
    return sum(x * y for x, y in zip(a, b))


def vec_perpendicular(u) -> list[float]:
    """A unit vector perpendicular to the 3-vector ``u`` (a sequence of floats, any length): ``u``
    crossed with its least-aligned coordinate axis, normalised (plain Python; the same choice as
    :func:`perpendicular`)."""
    i = min(range(3), key=lambda j: abs(u[j]))
    e = vec_cross(u, [1.0 if j == i else 0.0 for j in range(3)])
    norm = math.sqrt(vec_dot(e, e))
    return [x / norm for x in e]


def vec_cross(a, b) -> list[float]:
    """The cross product of two 3-vectors given as sequences of floats (plain Python)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def mat_det(rows) -> float:
    """The determinant of a 2 x 2 or 3 x 3 matrix given as nested sequences of floats (plain Python)."""
    if len(rows) == 2:
        (a, b), (c, e) = rows
        return a * e - b * c
    (a, b, c), (p, q, r), (x, y, z) = rows
    return a * (q * z - r * y) - b * (p * z - r * x) + c * (p * y - q * x)


def _close_to(rows: list[list[float]], sign: float, atol: float) -> bool:
    """``torch.allclose(m, sign * I, atol=atol)`` on nested lists (its rtol 1e-5 included)."""
    return all(abs(x - (sign if i == j else 0.0)) <= atol + (1e-5 if i == j else 0.0)
               for i, row in enumerate(rows) for j, x in enumerate(row))


def describe_matrix(m: torch.Tensor, atol: float = 1e-6) -> dict:
    """Classify one orthogonal matrix.

    Returns ``{"kind", "axis", "angle"}`` where ``kind`` is one of ``"identity"``, ``"rotation"``,
    ``"reflection"``, ``"rotoreflection"``, ``"inversion"``. ``axis`` is the rotation axis (3-D
    rotations and rotoreflections), the mirror's unit normal (reflections), or ``None`` (2-D
    rotations, identity, inversion). ``angle`` is in ``[0, 2*pi)`` for rotations (about the
    sign-normalised axis), in ``[0, pi)`` for 2-D mirror lines (the line's angle), and 0 for 3-D
    reflections.
    """
    # plain Python floats: a dozen tiny tensor ops cost more than the arithmetic, and groups describe every element
    rows = torch.as_tensor(m, dtype=torch.float64).cpu().tolist()
    d = len(rows)
    det = mat_det(rows)
    if _close_to(rows, 1.0, atol):
        return {"kind": "identity", "axis": None, "angle": 0.0}
    if d == 2:
        if det > 0:
            ang = math.atan2(rows[1][0], rows[0][0]) % (2 * math.pi)
            return {"kind": "rotation", "axis": None, "angle": ang}
        psi = (0.5 * math.atan2(rows[1][0], rows[0][0])) % math.pi
        normal = [-math.sin(psi), math.cos(psi)]
        return {"kind": "reflection", "axis": normal, "angle": psi}
    if det < 0 and _close_to(rows, -1.0, atol):
        return {"kind": "inversion", "axis": None, "angle": math.pi}
    s = 1.0 if det > 0 else -1.0
    proper = [[s * v for v in row] for row in rows]  # -m is a rotation by (angle + pi) about the same axis
    skew = [proper[2][1] - proper[1][2], proper[0][2] - proper[2][0], proper[1][0] - proper[0][1]]
    cos_a = max(-1.0, min(1.0, (proper[0][0] + proper[1][1] + proper[2][2] - 1) / 2))
    norm = math.sqrt(vec_dot(skew, skew))
    if norm > 1e-6:
        axis = [v / norm for v in skew]
    else:  # angle 0 or pi: axis from the symmetric part
        diag = [(proper[i][i] + 1) / 2 for i in range(3)]
        k = diag.index(max(diag))
        row = [(proper[k][j] + (1.0 if j == k else 0.0)) / 2 for j in range(3)]
        length = math.sqrt(vec_dot(row, row))
        axis = [v / length for v in row]
    sin_a = vec_dot(skew, axis) / 2
    ang = math.atan2(sin_a, cos_a)
    # sign-normalise the axis: its first clearly non-zero component positive
    lead = next((v for v in axis if abs(v) > 1e-6), 1.0)
    if lead < 0:
        axis, ang = [-v for v in axis], -ang
    ang %= 2 * math.pi
    if det > 0:
        return {"kind": "rotation", "axis": axis, "angle": ang}
    ang = (ang + math.pi) % (2 * math.pi)  # m = -proper = R(angle+pi) * (-I); -I = R(pi) F_u
    if abs(ang) < 1e-6 or abs(ang - 2 * math.pi) < 1e-6:
        return {"kind": "reflection", "axis": axis, "angle": 0.0}
    return {"kind": "rotoreflection", "axis": axis, "angle": ang}


def element_label(m: torch.Tensor) -> str:
    """A short human label of an orthogonal matrix, e.g. ``"rotation 90 deg"`` or
    ``"mirror line 0 deg"`` (2-D), ``"mirror normal (+0, +1, +0)"`` (3-D)."""
    d = describe_matrix(m)
    kind, axis, deg = d["kind"], d["axis"], math.degrees(d["angle"])
    ax = "" if axis is None else "(" + ", ".join(f"{c:+.2g}" for c in axis) + ")"
    if kind in ("identity", "inversion"):
        return kind
    if kind == "rotation":
        return f"rotation {deg:.4g} deg" + (f" about {ax}" if ax else "")
    if kind == "reflection":
        return f"mirror line {deg:.4g} deg" if len(axis) == 2 else f"mirror normal {ax}"
    return f"rotoreflection {deg:.4g} deg about {ax}"
