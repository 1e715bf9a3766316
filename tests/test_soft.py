"""soft_confidence is differentiable: a transformation can be optimised by gradient."""

import math

import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.transforms import rotation_2d


def test_identity_has_full_soft_confidence_on_the_buffer():
    pts = demo_points("square", 400)
    assert abs(float(torchsym.soft_confidence(pts, torch.eye(2), 0.05)) - 1.0) < 1e-5


def test_gradient_ascent_finds_the_quarter_turn():
    # the outline of a square: every point tells where the quarter turn is
    g = torch.Generator().manual_seed(1)
    t = torch.rand(1200, generator=g, dtype=torch.float64) * 2 - 1
    side = torch.randint(4, (1200,), generator=g)
    pts = torch.stack([torch.stack([t, torch.ones_like(t)], 1), torch.stack([t, -torch.ones_like(t)], 1),
                       torch.stack([torch.ones_like(t), t], 1), torch.stack([-torch.ones_like(t), t], 1)])
    pts = pts[side, torch.arange(1200)]
    angle = torch.tensor(math.radians(80.0), dtype=torch.float64, requires_grad=True)
    for _ in range(150):
        c, s = torch.cos(angle), torch.sin(angle)
        m = torch.stack([torch.stack([c, -s]), torch.stack([s, c])])
        conf = torchsym.soft_confidence(pts, m, 0.05, tests=pts[:600])
        (grad,) = torch.autograd.grad(conf, angle)
        with torch.no_grad():
            angle += 0.002 * torch.sign(grad)
    assert abs(float(angle.detach()) - math.pi / 2) < 0.01


def test_soft_confidence_ranks_true_symmetry_above_false_one():
    pts = demo_points("square", 1500)
    mats = rotation_2d(torch.tensor([math.pi / 2, math.pi / 4]))
    conf = torchsym.soft_confidence(pts, mats, 0.05)
    assert float(conf[0]) > float(conf[1]) + 0.1


def test_kernel_weights_through_the_index_are_the_soft_confidence():
    # refinement and the axis check score through ScaledNearest: the same numbers as the scan
    from torchsym.discovery.nearest import ScaledNearest
    from torchsym.discovery.soft import kernel_weights

    g = torch.Generator().manual_seed(4)
    buf = torch.rand(1500, 3, generator=g, dtype=torch.float64)
    scale = 0.02 + 0.05 * torch.rand(1500, generator=g, dtype=torch.float64)
    tests = buf[:300]
    mats = torch.linalg.qr(torch.randn(5, 3, 3, generator=g, dtype=torch.float64))[0]
    w, idx = kernel_weights(ScaledNearest(buf, scale), mats, tests)
    assert torch.allclose(w.mean(dim=1), torchsym.soft_confidence(buf, mats, scale, tests=tests), rtol=1e-10, atol=1e-12)
    moved = torch.einsum("kij,tj->kti", mats, tests)
    scan = (torch.cdist(moved.reshape(-1, 3), buf) / scale).min(dim=1).values.reshape(5, -1)
    assert torch.allclose((moved - buf[idx]).norm(dim=-1) / scale[idx], scan, rtol=1e-9)
