"""The spectral (isotypic) form of EquivariantLinear: same function, same gradients, same state."""

from __future__ import annotations

import pytest
import torch

from torchsym.groups import Group, Representation
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear, EquivariantMLP, check_equivariance
from torchsym.nn.linear import SPECTRAL_MIN_MACS
from torchsym.nn.spectral import isotypic_basis

F64 = torch.float64

# cyclic groups have complex-type irreducibles, D1 only one-dimensional ones, Oh real 1-3-dim
GROUPS = {
    "C5": Group.cyclic(5),
    "C6": Group.cyclic(6),
    "D1": Group.dihedral(1),
    "D4": Group.dihedral(4),
    "D6": Group.dihedral(6),
    "Oh": Group.octahedral(),
}


def pair(group: Group, m_in: int, m_out: int, bias: bool = True):
    reg = reps.regular(group)
    spec = EquivariantLinear(group, (reg, m_in), (reg, m_out), bias=bias, algorithm="spectral")
    dense = EquivariantLinear(group, (reg, m_in), (reg, m_out), bias=bias, algorithm="dense")
    with torch.no_grad():
        for p in spec.bias_coeffs:
            p.normal_()
    dense.load_state_dict(spec.state_dict())
    return spec, dense


@pytest.mark.parametrize("gid", GROUPS)
def test_isotypic_basis_is_orthonormal_and_reduces_the_regular_rep(gid):
    g = GROUPS[gid]
    rho = reps.regular(g).matrices.to(F64)
    q, sizes = isotypic_basis(reps.regular(g))
    assert torch.allclose(q.T @ q, torch.eye(g.order, dtype=F64), atol=1e-10)
    assert sum(sizes) == g.order and list(sizes) == sorted(sizes)
    # each column group is an invariant subspace, and there are as many as real isotypic types
    blocks = torch.einsum("ai,gab,bj->gij", q, rho, q)
    start = 0
    for n in sizes:
        inside = blocks[:, start : start + n, start : start + n]
        assert torch.allclose(inside.norm(dim=(1, 2)) ** 2, torch.full((g.order,), float(n),
                              dtype=F64), atol=1e-8)
        start += n
    # every component of the regular representation has dimension (multiplicity x dim) = d^2
    # (twice that for a complex pair): 1, 4, 9 for real types, 2 or 8 for complex ones
    assert all(n in (1, 2, 4, 8, 9) for n in sizes)


@pytest.mark.parametrize("gid", GROUPS)
@pytest.mark.parametrize("bias", [True, False])
def test_spectral_matches_dense_outputs_and_gradients(gid, bias):
    torch.manual_seed(0)
    spec, dense = pair(GROUPS[gid], 3, 4, bias)
    x = torch.randn(7, 5, spec.in_features, requires_grad=True)
    ys, yd = spec(x), dense(x)
    assert ys.shape == (7, 5, spec.out_features)
    assert torch.allclose(ys, yd, atol=1e-5)
    probe = torch.randn_like(ys)
    gs = torch.autograd.grad((ys * probe).sum(), [x, *spec.parameters()])
    gd = torch.autograd.grad((yd * probe).sum(), [x, *dense.parameters()])
    for a, b in zip(gs, gd):
        assert torch.allclose(a, b, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("gid", GROUPS)
def test_spectral_layer_is_equivariant(gid):
    g = GROUPS[gid]
    spec, _ = pair(g, 2, 3)
    reg = reps.regular(g)
    assert check_equivariance(spec, g, (reg, 2), (reg, 3)) <= 1e-5


def test_eval_cache_follows_the_coefficients():
    torch.manual_seed(1)
    spec, dense = pair(GROUPS["Oh"], 2, 2)
    x = torch.randn(4, spec.in_features)
    spec.eval()
    dense.eval()
    with torch.no_grad():
        before = spec(x)
        assert torch.allclose(before, dense(x), atol=1e-5)
        spec.coeffs[0].add_(0.5)
        dense.coeffs[0].add_(0.5)
        after = spec(x)
    assert not torch.allclose(before, after)
    assert torch.allclose(after, dense(x), atol=1e-5)
    # gradients in eval mode still reach the coefficients
    spec(x).sum().backward()
    assert spec.coeffs[0].grad is not None and spec.coeffs[0].grad.abs().sum() > 0


def test_state_dict_and_weight_do_not_depend_on_the_algorithm():
    spec, dense = pair(GROUPS["D4"], 2, 2)
    assert spec.state_dict().keys() == dense.state_dict().keys()
    assert torch.allclose(spec.weight, dense.weight)
    exported = spec.export()
    x = torch.randn(3, spec.in_features)
    assert torch.allclose(exported(x), spec(x), atol=1e-5)


def test_auto_takes_the_spectral_form_only_on_large_layers():
    oh = GROUPS["Oh"]
    reg = reps.regular(oh)
    big = EquivariantLinear(oh, (reg, 32), (reg, 32))
    small = EquivariantLinear(oh, (reg, 4), (reg, 4))
    assert big.out_features * big.in_features >= SPECTRAL_MIN_MACS
    assert big.algorithm == "spectral" and "algorithm=spectral" in repr(big)
    assert small.algorithm == "dense"
    mlp = EquivariantMLP(oh, hidden=(1536, 1536))
    assert [m.algorithm for m in mlp.net if isinstance(m, EquivariantLinear)] == [
        "dense", "spectral", "dense"]
    assert check_equivariance(mlp, oh, mlp.in_rep, mlp.out_rep) <= 1e-5


def test_spectral_refuses_layers_it_does_not_cover():
    g = GROUPS["D4"]
    reg, std = reps.regular(g), reps.standard(g)
    with pytest.raises(ValueError, match="same representation"):
        EquivariantLinear(g, (reg, 2), (std, 2), algorithm="spectral")
    with pytest.raises(ValueError, match="single representation"):
        EquivariantLinear(g, [reg, std], reg, algorithm="spectral")
    with pytest.raises(ValueError, match="single isotypic"):
        EquivariantLinear(g, (reps.trivial(g), 3), (reps.trivial(g), 3), algorithm="spectral")
    with pytest.raises(ValueError, match="algorithm must be one of"):
        EquivariantLinear(g, reg, reg, algorithm="fft")
    # a representation conjugated by a non-orthogonal matrix is not orthogonal
    t = torch.tensor([[2.0, 1.0], [0.0, 1.0]], dtype=F64)
    skew = Representation(g, t @ std.matrices.to(F64) @ torch.linalg.inv(t), name="skew")
    with pytest.raises(ValueError, match="not orthogonal"):
        EquivariantLinear(g, (skew, 2), (skew, 2), algorithm="spectral")
    assert EquivariantLinear(g, (skew, 2), (skew, 2)).algorithm == "dense"


def test_spectral_float64():
    spec, dense = pair(GROUPS["C6"], 2, 2)
    spec, dense = spec.double(), dense.double()
    x = torch.randn(3, spec.in_features, dtype=F64)
    assert torch.allclose(spec(x), dense(x), atol=1e-12)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_spectral_on_cuda_matches_cpu():
    spec, dense = pair(GROUPS["Oh"], 4, 4)
    x = torch.randn(16, spec.in_features)
    cpu = dense(x)
    spec = spec.cuda()
    assert torch.allclose(spec(x.cuda()).cpu(), cpu, atol=1e-5)
    spec.eval()
    with torch.no_grad():
        assert torch.allclose(spec(x.cuda()).cpu(), cpu, atol=1e-5)


def test_clear_basis_cache_forgets_isotypic_bases_too():
    from torchsym.nn import clear_basis_cache
    from torchsym.nn.spectral import _CACHE

    isotypic_basis(reps.regular(GROUPS["D4"]))
    assert len(_CACHE) > 0
    clear_basis_cache()
    assert len(_CACHE) == 0
