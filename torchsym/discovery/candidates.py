"""Candidate families: one-parameter sets of orthogonal maps scored by one angular sweep.

Every family is ``g(theta) = R_u(theta) @ P`` for a sweep axis ``u`` (2-D: the plane's normal),
a fixed pre-map ``P`` and ``theta`` on a grid over ``[0, 2*pi)``. With ``P`` chosen well these
families cover O(2) and O(3):

===================  ==========================  =============================================
family               ``P``                        ``g(theta)``
===================  ==========================  =============================================
``rotation``         ``I``                        rotation by ``theta`` about ``u``
``reflection``       ``F = diag(1, -1)`` (2-D)    reflection across the line at ``theta / 2``
``mirror``           ``I - 2 v v^T``, ``v ⟂ u``   reflection across the plane containing ``u``
                                                  with normal ``R_u(theta / 2) v``
``rotoreflection``   ``I - 2 u u^T``              rotoreflection about ``u`` (``theta = 0``: the
                                                  mirror normal to ``u``; ``pi``: inversion)
``flip``             ``R_w(pi)``, ``w = u × v``   half-turn about the axis ``R_u(theta / 2) w``
                                                  perpendicular to ``u``
===================  ==========================  =============================================

A 3-D symmetry ``g`` of a cloud whose second-moment matrix has a non-degenerate eigenvector
``u`` maps ``u`` to ``±u`` (``g`` commutes with the moment matrix), and one of a cloud with a
non-zero centroid fixes the centroid's direction, so the four 3-D families about such a ``u``
contain *every* symmetry of the cloud (see :func:`symmetry_axis`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..transforms import perpendicular, reflection_3d, rotation_2d, rotation_3d

__all__ = ["ANGLE_INCREMENT", "Family", "planar_families", "spatial_families", "grid_count", "symmetry_axis"]


ANGLE_INCREMENT = 0.034
"""The default step of the angle grid (the paper's): 185 angles in [0, 2 pi)."""


def grid_count(increment: float) -> int:
    """Number of grid angles ``k * increment`` in ``[0, 2*pi)`` (the paper's while-loop)."""
    return int(math.ceil(2 * math.pi / increment - 1e-12))


@dataclass
class Family:
    """A one-parameter family ``g(theta) = R_axis(theta) @ pre`` (see the module docstring)."""

    name: str
    kind: str  # rotation | reflection | mirror | rotoreflection | flip
    axis: torch.Tensor | None  # unit 3-vector, None in 2-D
    pre: torch.Tensor  # (d, d)
    aux: torch.Tensor | None = None  # the fixed perpendicular v (3-D mirror / flip families)

    @property
    def dim(self) -> int:
        return self.pre.shape[0]

    def rotations(self, thetas: torch.Tensor) -> torch.Tensor:
        thetas = thetas.to(self.pre.dtype)
        if self.axis is None:
            return rotation_2d(thetas, dtype=self.pre.dtype, device=self.pre.device)
        return rotation_3d(self.axis.expand(thetas.shape[0], 3), thetas)

    def matrices(self, thetas: torch.Tensor) -> torch.Tensor:
        """``(K,) -> (K, d, d)``."""
        return self.rotations(thetas) @ self.pre

    def describe(self, thetas: torch.Tensor) -> list[dict]:
        """Kind, unit axis/normal and angle of each member, in the report's vocabulary."""
        thetas = thetas.to(self.pre.dtype)
        values = thetas.tolist()  # plain floats: iterating a tensor makes one tensor per entry
        out = []
        if self.kind == "rotation":
            ax = None if self.axis is None else self.axis.tolist()
            return [{"kind": "rotation", "axis": ax, "angle": t} for t in values]
        if self.kind == "reflection":  # 2-D mirror line at theta / 2
            for t in values:
                psi = t / 2
                out.append({"kind": "reflection", "axis": [-math.sin(psi), math.cos(psi)], "angle": psi})
            return out
        if self.kind == "rotoreflection":
            return [{"kind": "rotoreflection", "axis": self.axis.tolist(), "angle": t} for t in values]
        # mirror / flip: a direction that turns with theta / 2 about the axis
        base = self.aux if self.kind == "mirror" else torch.linalg.cross(self.axis, self.aux)
        dirs = rotation_3d(self.axis.expand(thetas.shape[0], 3), thetas / 2) @ base
        kind = "reflection" if self.kind == "mirror" else "rotation"
        for t, v in zip(values, dirs.tolist()):
            angle = t / 2 if kind == "reflection" else math.pi
            out.append({"kind": kind, "axis": v, "angle": angle})
        return out


def planar_families(*, dtype=torch.float64, device=None, reflections: bool = True) -> list[Family]:
    eye = torch.eye(2, dtype=dtype, device=device)
    fams = [Family("rotation", "rotation", None, eye)]
    if reflections:
        flip = torch.diag(torch.tensor([1.0, -1.0], dtype=dtype, device=device))
        fams.append(Family("reflection", "reflection", None, flip))
    return fams


def _axis_label(u: torch.Tensor) -> str:
    names = {0: "x", 1: "y", 2: "z"}
    nz = (u.abs() > 1e-9).nonzero().flatten().tolist()
    if len(nz) == 1:
        return names[nz[0]]
    return "(" + ", ".join(f"{float(c):+.3f}" for c in u) + ")"


def spatial_families(axis: torch.Tensor, kinds=("rotation", "mirror", "rotoreflection", "flip")) -> list[Family]:
    """The 3-D families about one unit axis."""
    u = axis / axis.norm()
    v = perpendicular(u)
    label = _axis_label(u)
    eye = torch.eye(3, dtype=u.dtype, device=u.device)
    pres = {
        "rotation": eye,
        "mirror": reflection_3d(v)[0],
        "rotoreflection": reflection_3d(u)[0],
        "flip": rotation_3d(torch.linalg.cross(u, v), torch.tensor([math.pi], dtype=u.dtype))[0],
    }
    titles = {
        "rotation": f"rotation about {label}",
        "mirror": f"mirror planes containing {label}",
        "rotoreflection": f"rotoreflection about {label}",
        "flip": f"half-turns perpendicular to {label}",
    }
    return [Family(titles[k], k, u, pres[k], aux=v) for k in kinds]


def _gaps(vals: torch.Tensor) -> torch.Tensor:
    """Distance of each eigenvalue to the nearest other one, ``(..., 3) -> (..., 3)``."""
    d = (vals[..., :, None] - vals[..., None, :]).abs()
    d = d.masked_fill(torch.eye(3, dtype=torch.bool, device=vals.device), float("inf"))
    return d.min(dim=-1).values


def _spread(u: torch.Tensor, boot: torch.Tensor) -> float:
    """RMS angle between ``u`` and its bootstrap replicates ``boot`` (sign-free)."""
    return float(torch.acos((boot @ u).abs().clamp(max=1.0)).pow(2).mean().sqrt())


def _snap(u: torch.Tensor, spread: float) -> torch.Tensor:
    """``u`` snapped to a simple direction when one lies within 4x its sampling ``spread``."""
    simple = _simple_directions(u.dtype, u.device)
    cos = (simple @ u).abs()
    k = int(torch.argmax(cos))
    if float(torch.acos(cos[k].clamp(max=1.0))) <= max(4 * spread, 1e-9):
        return simple[k] * torch.sign(simple[k] @ u)
    return u


def symmetry_axis(points: torch.Tensor, *, generator: torch.Generator | None = None, resamples: int = 32,
                  z: float = 6.0) -> tuple[torch.Tensor, float] | None:
    """A unit axis that every symmetry of the cloud maps to plus or minus itself, if the data name one.

    * **First moment.** A linear symmetry fixes the centroid ``c``; if ``c`` is non-zero beyond
      ``z`` bootstrap standard errors, every symmetry fixes its direction (a workspace above a
      table: rotations about the vertical, mirrors containing it).
    * **Second moment.** A symmetry commutes with ``M = E[x x^T]``, so it maps an eigenvector
      with a simple eigenvalue to plus or minus itself; used when that eigenvalue's gap to the
      others exceeds ``z`` bootstrap standard errors.
    * Otherwise ``None``: the moments are isotropic within sampling noise (a cube, a sphere).

    When both moments name an axis, the one with the smaller bootstrap spread is used. Returns
    ``(axis, spread)`` (the RMS sampling error of its direction, radians), the axis snapped to a
    coordinate axis or diagonal when that lies within 4x the spread; or ``None``.
    """
    p = points.to(torch.float64)
    n = p.shape[0]
    idx = torch.randint(n, (resamples, n), generator=generator).to(p.device)
    boot = p[idx]
    found = []
    c = p.mean(dim=0)
    bc = boot.mean(dim=1)
    if float(c.norm()) > z * float((bc - c).norm(dim=1).pow(2).mean().sqrt()) + 1e-12:
        u = c / c.norm()
        found.append((u, _spread(u, bc / bc.norm(dim=1, keepdim=True))))
    vals, vecs = torch.linalg.eigh(p.T @ p / n)
    gaps = _gaps(vals)
    best = int(torch.argmax(gaps))
    bvals, bvecs = torch.linalg.eigh(boot.transpose(1, 2) @ boot / n)
    if float(gaps[best]) > z * float(_gaps(bvals)[:, best].std()) + 1e-12:
        found.append((vecs[:, best], _spread(vecs[:, best], bvecs[:, :, best])))
    if not found:
        return None
    u, spread = min(found, key=lambda t: t[1])
    return _snap(u, spread), spread


def _simple_directions(dtype, device) -> torch.Tensor:
    """Coordinate axes, face diagonals and body diagonals (unit vectors, one sign each)."""
    vs = []
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            for c in (0, 1):
                v = (a, b, c)
                if v == (0, 0, 0) or (c == 0 and (b < 0 or (b == 0 and a < 0))):
                    continue
                vs.append(v)
    t = torch.tensor(vs, dtype=dtype, device=device)
    return t / t.norm(dim=1, keepdim=True)
