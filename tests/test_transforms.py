"""The plain-float vector helpers against their tensor counterparts, and the assembly's coset
representatives built from them."""

import torch

from torchsym.discovery.assemble import _coset_representative
from torchsym.transforms import perpendicular, vec_perpendicular


def test_vec_perpendicular_matches_the_tensor_version():
    g = torch.Generator().manual_seed(0)
    vectors = torch.randn(50, 3, generator=g, dtype=torch.float64)
    vectors = torch.cat([vectors, torch.eye(3, dtype=torch.float64), -torch.eye(3, dtype=torch.float64)])
    for u in vectors:
        e = torch.tensor(vec_perpendicular(u.tolist()), dtype=torch.float64)
        assert torch.allclose(e, perpendicular(u), atol=1e-12)
        assert abs(float(e.norm()) - 1) < 1e-12 and abs(float(e @ u)) < 1e-12


def test_coset_representatives_map_the_axis_as_asked():
    g = torch.Generator().manual_seed(1)
    axis = torch.randn(3, generator=g, dtype=torch.float64)
    axis = axis / axis.norm()
    assert _coset_representative(axis, 1.0, 1.0) is None  # a rotation about the axis: nothing new
    for image in (1.0, -1.0):
        for det in (1.0, -1.0):
            if image > 0 and det > 0:
                continue
            h = _coset_representative(axis, image, det)
            assert torch.allclose(h @ h.T, torch.eye(3, dtype=torch.float64), atol=1e-12)
            assert abs(float(torch.linalg.det(h)) - det) < 1e-12
            assert torch.allclose(h @ axis, image * axis, atol=1e-12)
            assert torch.allclose(h @ h, torch.eye(3, dtype=torch.float64), atol=1e-12)  # an involution
