"""Small built-in point clouds with known symmetry groups (demos and tests).

All generators are seeded and return float32 ``(N, d)`` tensors.

=================  =====  ====================================================================
name               group  what it is
=================  =====  ====================================================================
``reacher``        O(2)   fingertip of a two-link planar arm (links 0.1 and 0.11, both joints
                          uniform): the annulus ``0.01 <= r <= 0.21`` (Reacher-v5's geometry)
``square``         D4     uniformly filled square ``[-1, 1]^2``
``rectangle``      D2     uniformly filled ``[-2, 2] x [-1, 1]``
``triangle``       D3     uniformly filled equilateral triangle centred at the origin
``pinwheel``       C4     four blades, turned, without mirror symmetry (chiral)
``band``           D1     the inverted pendulum's ``(x, cos theta)`` band, ``x in [-1, 1]``,
                          ``|theta| <= 0.2``: about the origin only ``x -> -x`` (about its
                          centre ``y -> 2c - y`` is a near-symmetry of the thin band)
``ell``            C1     an L with unequal arms, off-centre (no symmetry at all)
``box``            D2h    uniformly filled box with sides 2, 1.4, 0.8
``cube``           Oh     uniformly filled cube ``[-1, 1]^3``
``cylinder``       Dinfh  solid cylinder, radius 1, height 1 about z, centred
``dome``           Cinfv  upper half-ball (a table blocks z -> -z)
``ball``           O(3)   uniformly filled unit ball
``shell``          O(3)   the unit sphere (uniform directions)
``propeller``      C4     the pinwheel extruded to ``0 <= z <= 0.5`` and twisted: chiral in 3-D
                          (about its centre the half-turns about horizontal axes miss within
                          the calibrated test's margin at a few thousand points)
=================  =====  ====================================================================
"""

from __future__ import annotations

import math

import torch

__all__ = ["demo_points", "DEMOS"]


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _uniform(g, n, lo, hi):
    lo, hi = torch.tensor(lo, dtype=torch.float64), torch.tensor(hi, dtype=torch.float64)
    return lo + (hi - lo) * torch.rand(n, lo.numel(), generator=g, dtype=torch.float64)


def _reacher(n, g):
    q = (torch.rand(n, 2, generator=g, dtype=torch.float64) * 2 - 1) * math.pi
    x = 0.1 * torch.cos(q[:, 0]) + 0.11 * torch.cos(q[:, 0] + q[:, 1])
    y = 0.1 * torch.sin(q[:, 0]) + 0.11 * torch.sin(q[:, 0] + q[:, 1])
    return torch.stack([x, y], 1)


def _triangle(n, g):
    verts = torch.tensor([[math.cos(a), math.sin(a)] for a in (math.pi / 2, math.pi / 2 + 2 * math.pi / 3,
                                                                 math.pi / 2 + 4 * math.pi / 3)],
                         dtype=torch.float64)
    u = torch.rand(n, 2, generator=g, dtype=torch.float64)
    flip = u.sum(1) > 1
    u[flip] = 1 - u[flip]
    return verts[0] + u[:, :1] * (verts[1] - verts[0]) + u[:, 1:] * (verts[2] - verts[0])


def _pinwheel(n, g):
    # one blade: a parallelogram off-centre; copies at 0, 90, 180, 270 degrees
    u = torch.rand(n, 2, generator=g, dtype=torch.float64)
    blade = torch.stack([0.2 + 0.8 * u[:, 0], 0.3 * u[:, 1] + 0.4 * u[:, 0]], 1)
    k = torch.randint(4, (n,), generator=g)
    ang = k.double() * math.pi / 2
    c, s = torch.cos(ang), torch.sin(ang)
    return torch.stack([c * blade[:, 0] - s * blade[:, 1], s * blade[:, 0] + c * blade[:, 1]], 1)


def _band(n, g):
    x = torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1
    th = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * 0.2
    return torch.stack([x, torch.cos(th)], 1)


def _cylinder(n, g):
    r = torch.sqrt(torch.rand(n, generator=g, dtype=torch.float64))
    a = torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi
    z = torch.rand(n, generator=g, dtype=torch.float64) - 0.5
    return torch.stack([r * torch.cos(a), r * torch.sin(a), z], 1)


def _dome(n, g):
    p = torch.randn(3 * n, 3, generator=g, dtype=torch.float64)
    p = p / p.norm(dim=1, keepdim=True) * torch.rand(3 * n, 1, generator=g, dtype=torch.float64) ** (1 / 3)
    p[:, 2] = p[:, 2].abs()
    return p[:n]


def _ball(n, g, shell=False):
    p = torch.randn(n, 3, generator=g, dtype=torch.float64)
    p = p / p.norm(dim=1, keepdim=True)
    return p if shell else p * torch.rand(n, 1, generator=g, dtype=torch.float64) ** (1 / 3)


def _ell(n, g):
    # arms [0, 2] x [0, 0.5] and [0, 0.5] x [0.5, 1.2] (areas 1 and 0.35), moved off the origin
    u = torch.rand(n, 2, generator=g, dtype=torch.float64)
    long_arm = torch.rand(n, generator=g, dtype=torch.float64) < 1 / 1.35
    pts = torch.where(long_arm[:, None], u * torch.tensor([2.0, 0.5], dtype=torch.float64),
                      u * torch.tensor([0.5, 0.7], dtype=torch.float64) + torch.tensor([0.0, 0.5], dtype=torch.float64))
    return pts - torch.tensor([0.7, 0.3], dtype=torch.float64)


def _propeller(n, g):
    # the pinwheel, extruded to 0 <= z <= 0.5 and twisted by 1.2 rad per unit height
    xy = _pinwheel(n, g)
    z = 0.5 * torch.rand(n, generator=g, dtype=torch.float64)
    c, s = torch.cos(1.2 * z), torch.sin(1.2 * z)
    x, y = c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]
    return torch.stack([x, y, z], 1)


DEMOS = {
    "ell": (2, _ell),
    "propeller": (3, _propeller),
    "reacher": (2, _reacher),
    "square": (2, lambda n, g: _uniform(g, n, [-1, -1], [1, 1])),
    "rectangle": (2, lambda n, g: _uniform(g, n, [-2, -1], [2, 1])),
    "triangle": (2, _triangle),
    "pinwheel": (2, _pinwheel),
    "band": (2, _band),
    "box": (3, lambda n, g: _uniform(g, n, [-1, -0.7, -0.4], [1, 0.7, 0.4])),
    "cube": (3, lambda n, g: _uniform(g, n, [-1, -1, -1], [1, 1, 1])),
    "cylinder": (3, _cylinder),
    "dome": (3, _dome),
    "ball": (3, _ball),
    "shell": (3, lambda n, g: _ball(n, g, shell=True)),
}


def demo_points(name: str = "reacher", n: int = 2000, *, seed: int = 0, noise: float = 0.0) -> torch.Tensor:
    """A built-in point cloud (see the module docstring), optionally with Gaussian noise."""
    if name not in DEMOS:
        raise ValueError(f"unknown demo {name!r}; choose one of {sorted(DEMOS)}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    g = _gen(seed)
    pts = DEMOS[name][1](n, g)
    if noise:
        pts = pts + noise * torch.randn(pts.shape, generator=g, dtype=torch.float64)
    return pts.float()
