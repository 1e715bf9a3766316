"""Specification of torchsym.nn layers: EquivariantLinear, EquivariantMLP, check_equivariance."""

from __future__ import annotations

import io
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torch import nn

from torchsym.groups import Group
from torchsym.groups import representations as reps
from torchsym.nn import (
    TORCH_INIT_GAIN,
    EquivariantLinear,
    EquivariantMLP,
    check_equivariance,
    clear_basis_cache,
)

F64 = torch.float64


def d2h() -> Group:
    signs = ([-1, 1, 1], [1, -1, 1], [1, 1, -1])
    return Group.from_matrices(torch.stack([torch.diag(torch.tensor(s, dtype=F64)) for s in signs]))


OH = Group.octahedral()
GROUPS = {
    **{f"C{n}": Group.cyclic(n) for n in range(1, 9)},
    **{f"D{n}": Group.dihedral(n) for n in range(1, 7)},
    "SO2/8": Group.so2().discretize(8),
    "O2/8": Group.o2().discretize(8),
    "D2h": d2h(),
    "Oh": OH,
}


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.mark.parametrize("gid", GROUPS)
def test_linear_is_equivariant_for_mixed_reps(gid):
    g = GROUPS[gid]
    std, reg, det, triv = reps.standard(g), reps.regular(g), reps.det(g), reps.trivial(g)
    in_rep = [std + det, triv, (reg, 2)]
    out_rep = [(reg, 2), std, det, triv]
    layer = EquivariantLinear(g, in_rep, out_rep)
    with torch.no_grad():  # a non-zero bias, so that its invariance is tested too
        for p in layer.bias_coeffs:
            p.normal_()
    assert check_equivariance(layer, g, in_rep, out_rep) <= 1e-5
    layer.eval()
    assert check_equivariance(layer, g, in_rep, out_rep) <= 1e-5


@pytest.mark.parametrize("gid", ["C4", "D4", "D6", "SO2/8", "O2/8", "D2h", "Oh"])
def test_mlp_is_equivariant(gid):
    g = GROUPS[gid]
    mlp = EquivariantMLP(g, out_rep=reps.standard(g) + reps.trivial(g), hidden=(64, 64))
    assert check_equivariance(mlp, g, mlp.in_rep, mlp.out_rep) <= 1e-5


@pytest.mark.parametrize(("group", "name", "order"), [
    (Group.so2(), "C8", 8), (Group.o2(), "D8", 16)], ids=["SO2", "O2"])
def test_mlp_discretizes_a_continuous_group(group, name, order):
    mlp = EquivariantMLP(group, hidden=(40,), n=8)
    assert mlp.group.name == name and mlp.group.order == order
    assert mlp.net[0].out_features == math.ceil(40 / order) * order
    assert check_equivariance(mlp, mlp.group, mlp.in_rep, mlp.out_rep) <= 1e-5


def test_check_equivariance_catches_a_plain_linear_layer():
    g = GROUPS["D4"]
    plain = nn.Linear(2, 2)
    err = check_equivariance(plain, g, reps.standard(g), reps.standard(g))
    assert err > 1e-2
    with pytest.raises(AssertionError, match="not equivariant under D4"):
        check_equivariance(plain, g, reps.standard(g), reps.standard(g), atol=1e-5)


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_export_gives_identical_outputs(mode):
    g = GROUPS["D4"]
    mlp = EquivariantMLP(g, hidden=(32, 32))
    getattr(mlp, mode)()
    plain = mlp.export()
    assert all(type(m) in (nn.Linear, nn.ReLU) for m in plain)
    x = torch.randn(16, 2)
    with torch.no_grad():
        assert torch.equal(mlp(x), plain(x))


@pytest.mark.parametrize("opt", ["sgd", "adam-foreach"])
def test_eval_cache_is_rebuilt_after_an_optimizer_step(opt):
    g = GROUPS["D4"]
    layer = EquivariantLinear(g, reps.standard(g), (reps.regular(g), 2)).eval()
    make = {
        "sgd": lambda p: torch.optim.SGD(p, lr=0.1, foreach=False),
        "adam-foreach": lambda p: torch.optim.Adam(p, lr=0.1, foreach=True),
    }[opt]
    optimizer = make(layer.parameters())
    x = torch.randn(8, 2)
    before = layer(x).detach()
    (layer(x) - 1).square().sum().backward()  # eval mode: the cached weight still passes gradients
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in layer.parameters())
    optimizer.step()
    after = layer(x).detach()
    assert not torch.allclose(before, after)
    assert torch.allclose(after, layer.export()(x), atol=1e-6)


def test_eval_gradients_match_train_gradients():
    g = GROUPS["D3"]
    layer = EquivariantLinear(g, (reps.regular(g), 2), [reps.standard(g), reps.trivial(g)])
    x = torch.randn(8, 12)
    grads = {}
    for mode in ("train", "eval"):
        getattr(layer, mode)()
        layer.zero_grad()
        layer(x).sin().sum().backward()
        grads[mode] = [p.grad.clone() for p in layer.parameters()]
    for a, b in zip(grads["train"], grads["eval"]):
        assert torch.allclose(a, b, atol=1e-6)


def test_state_dict_is_the_same_in_train_and_eval():
    g = GROUPS["D4"]
    mlp = EquivariantMLP(g, hidden=(16,))
    train_keys = list(mlp.train().state_dict())
    mlp.eval()
    mlp(torch.randn(3, 2))  # fills the eval caches
    assert list(mlp.state_dict()) == train_keys
    assert not any("cache" in k or "basis" in k for k in train_keys)


def test_save_load_round_trip_is_exact():
    g = GROUPS["D6"]
    a = EquivariantMLP(g, hidden=(24, 24)).eval()
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    torch.manual_seed(123)
    b = EquivariantMLP(g, hidden=(24, 24)).eval()
    x = torch.randn(10, 2)
    b(x)  # a stale cache must not survive load_state_dict
    b.load_state_dict(torch.load(buf, weights_only=True))
    assert torch.equal(a(x), b(x))


def _output_variance(make, x, seeds=4) -> float:
    out = []
    for seed in range(seeds):
        torch.manual_seed(seed)
        with torch.no_grad():
            out.append(float(make()(x).var(0).mean()))
    return sum(out) / len(out)


def test_init_preserves_variance():
    g = GROUPS["D4"]
    spec = (reps.regular(g), 16)
    x = torch.randn(4096, 128)
    ratio = _output_variance(lambda: EquivariantLinear(g, spec, spec, bias=False), x) / float(
        x.var(0).mean()
    )
    assert 0.8 < ratio < 1.25


def test_torch_init_gain_matches_nn_linear_statistics():
    g = GROUPS["D4"]
    spec = (reps.regular(g), 16)
    x = torch.randn(4096, 128)
    ours = _output_variance(
        lambda: EquivariantLinear(g, spec, spec, bias=False, init_gain=TORCH_INIT_GAIN), x
    )
    plain = _output_variance(lambda: torch.nn.Linear(128, 128, bias=False), x)
    assert 0.8 < ours / plain < 1.25


@pytest.mark.parametrize("gain", [0, -1.0, float("nan"), True, "1"])
def test_bad_init_gain_is_rejected(gain):
    g = GROUPS["D4"]
    with pytest.raises(ValueError, match="init_gain"):
        EquivariantLinear(g, reps.standard(g), reps.regular(g), init_gain=gain)
    with pytest.raises(ValueError, match="init_gain"):
        EquivariantMLP(g, hidden=(8,), init_gain=gain)


def test_copies_share_one_block_basis():
    clear_basis_cache()
    reg = reps.regular(OH)
    layer = EquivariantLinear(OH, (reg, 32), (reg, 32))
    assert layer.in_features == layer.out_features == 32 * 48
    assert sum(p.numel() for p in layer.coeffs) == 32 * 32 * 48
    x = torch.randn(4, 32 * 48)
    assert check_equivariance(layer, OH, (reg, 32), (reg, 32), x=x) <= 1e-5


def test_direct_sum_of_equal_blocks_is_detected():
    g = GROUPS["D3"]
    reg = reps.regular(g)
    layer = EquivariantLinear(g, reg + reg + reg, [reg, (reg, 2)])
    assert [f.mult for f in layer.in_fields] == [3] and [f.mult for f in layer.out_fields] == [3]
    assert check_equivariance(layer, g, reg + reg + reg, (reg, 3)) <= 1e-5


def test_clear_errors_name_the_argument():
    d4, c4 = GROUPS["D4"], GROUPS["C4"]
    with pytest.raises(ValueError, match="in_rep"):
        EquivariantLinear(d4, reps.standard(c4), reps.standard(d4))
    with pytest.raises(ValueError, match=r"out_rep\[1\]"):
        EquivariantLinear(d4, reps.standard(d4), [reps.standard(d4), reps.det(c4)])
    with pytest.raises(ValueError, match="group SO"):
        EquivariantLinear(Group.so2(), reps.standard(c4), reps.standard(c4))
    with pytest.raises(ValueError, match="multiplicity"):
        EquivariantLinear(d4, (reps.regular(d4), 0), reps.standard(d4))
    layer = EquivariantLinear(d4, reps.standard(d4), reps.det(d4))
    with pytest.raises(ValueError, match="in_rep.size=2"):
        layer(torch.randn(4, 3))
    with pytest.raises(ValueError, match="out_rep.size=2"):
        check_equivariance(layer, d4, reps.standard(d4), reps.standard(d4))


BLOCKS = ["standard", "regular", "det", "trivial"]


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(["cyclic", "dihedral"]),
    n=st.integers(1, 7),
    ins=st.lists(st.tuples(st.sampled_from(BLOCKS), st.integers(1, 2)), min_size=1, max_size=3),
    outs=st.lists(st.tuples(st.sampled_from(BLOCKS), st.integers(1, 2)), min_size=1, max_size=3),
)
def test_random_direct_sums_are_equivariant(kind, n, ins, outs):
    g = Group.cyclic(n) if kind == "cyclic" else Group.dihedral(n)
    build = {"standard": reps.standard, "regular": reps.regular, "det": reps.det,
             "trivial": reps.trivial}
    in_rep = [(build[b](g), m) for b, m in ins]
    out_rep = [(build[b](g), m) for b, m in outs]
    layer = EquivariantLinear(g, in_rep, out_rep)
    with torch.no_grad():
        for p in layer.bias_coeffs:
            p.normal_()
    assert check_equivariance(layer, g, in_rep, out_rep) <= 1e-5
    # the number of free coefficients is the character inner product of the sums
    chi_in = sum(m * build[b](g).character for b, m in ins)
    chi_out = sum(m * build[b](g).character for b, m in outs)
    assert sum(p.numel() for p in layer.coeffs) == round(float(chi_in @ chi_out) / g.order)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_matches_cpu():
    g = OH
    mlp = EquivariantMLP(g, hidden=(96,))
    x = torch.randn(32, 3)
    cpu = mlp(x)
    gpu = mlp.cuda()
    assert torch.allclose(gpu(x.cuda()).cpu(), cpu, atol=1e-5)
    assert check_equivariance(gpu, g, gpu.in_rep, gpu.out_rep) <= 1e-5
    gpu.eval()
    assert torch.allclose(gpu(x.cuda()).cpu(), cpu, atol=1e-5)


def test_mlp_eval_fast_path_follows_parameters_hooks_and_modes():
    torch.manual_seed(3)
    g = Group.dihedral(4)
    mlp = EquivariantMLP(g, hidden=(16, 16))
    x = torch.randn(6, 2)
    train_out = mlp(x).detach()
    mlp.eval()
    with torch.no_grad():
        assert torch.allclose(mlp(x), train_out, atol=1e-6)
    opt = torch.optim.SGD(mlp.parameters(), lr=0.5)
    mlp(x).sum().backward()  # eval mode with gradients: the ordinary path
    opt.step()
    with torch.no_grad():
        stepped = mlp(x)
        assert not torch.allclose(stepped, train_out)
        assert torch.allclose(stepped, mlp.export()(x), atol=1e-6)
        seen = []
        handle = mlp.net[2].register_forward_hook(lambda m, i, o: seen.append(o.shape))
        mlp(x)
        handle.remove()
        assert seen == [(6, 16)]
        mlp.net[2].train()  # a layer back in training mode alone is honoured
        assert torch.allclose(mlp(x), stepped, atol=1e-6)
        with pytest.raises(ValueError, match="last dimension"):
            mlp.eval()(torch.randn(6, 3))


@pytest.mark.parametrize("hidden", [(16, 16), (768,)])  # the second has a spectral layer
def test_weights_cached_in_inference_mode_do_not_break_autograd_later(hidden):
    g = Group.octahedral() if hidden == (768,) else Group.dihedral(4)
    mlp = EquivariantMLP(g, hidden=hidden, out_rep=(reps.regular(g), 16)).eval()
    algorithms = {m.algorithm for m in mlp.net if isinstance(m, EquivariantLinear)}
    assert ("spectral" in algorithms) == (hidden == (768,))
    x = torch.randn(3, g.dim)
    with torch.inference_mode():
        a = mlp(x)
    with torch.no_grad():
        b = mlp(x)
    c = mlp(x)
    c.sum().backward()
    assert torch.allclose(a, b) and torch.allclose(b, c.detach())
    assert all(p.grad is not None for p in mlp.parameters() if p.requires_grad)


def test_kron_expansion_gives_the_dense_weight_and_gradients(monkeypatch):
    # small blocks expand in one matmul against a Kronecker-expanded basis; it must be the
    # same weight, and give the same coefficient gradients, as the dense form's
    import torchsym.nn.linear as lin

    g = Group.dihedral(4)
    ins = [(reps.standard(g), 3), (reps.regular(g), 2)]
    outs = [(reps.regular(g), 4), (reps.trivial(g), 2)]
    torch.manual_seed(0)
    monkeypatch.setattr(lin, "KRON_MAX_BASIS", 10**9)
    small = lin.EquivariantLinear(g, ins, outs)
    monkeypatch.setattr(lin, "KRON_MAX_MACS", -1)
    dense = lin.EquivariantLinear(g, ins, outs)
    assert {e[1] for row in small._plan for e in row if e} == {"kron"}
    assert {e[1] for row in dense._plan for e in row if e} == {"dense"}
    dense.load_state_dict(small.state_dict())
    x = torch.randn(7, small.in_features)
    for layer in (small, dense):
        layer(x).pow(2).sum().backward()
    assert torch.allclose(small.weight, dense.weight, atol=1e-6)
    for a, b in zip(small.parameters(), dense.parameters()):
        assert torch.allclose(a.grad, b.grad, atol=1e-5)
    monkeypatch.undo()  # the default rule: D1's regular blocks are tiny, D4's are not
    d1 = Group.dihedral(1)
    assert lin.EquivariantLinear(d1, (reps.regular(d1), 32), (reps.regular(d1), 32))._plan[0][0][1] == "kron"
    assert lin.EquivariantLinear(g, (reps.regular(g), 8), (reps.regular(g), 8))._plan[0][0][1] == "dense"
    assert check_equivariance(small, g, reps.direct_sum(*[r for r, m in ins for _ in range(m)]),
                              reps.direct_sum(*[r for r, m in outs for _ in range(m)])) <= 1e-5


def test_a_numpy_input_is_a_type_error_naming_the_fix():
    import numpy as np

    g = Group.dihedral(3)
    layer = EquivariantLinear(g, reps.standard(g), reps.regular(g))
    mlp = EquivariantMLP(g, hidden=(16,)).eval()
    x = np.zeros((4, 2), dtype=np.float32)
    for net in (layer, mlp):
        for grad in (True, False):
            with torch.set_grad_enabled(grad), pytest.raises(TypeError, match="torch.as_tensor"):
                net(x)


def test_a_layer_with_no_equivariant_map_says_why():
    g = Group.dihedral(3)
    gen = torch.Generator().manual_seed(5)
    bad = reps.Representation(g, torch.randn(g.order, 2, 2, generator=gen), check=False)
    with pytest.raises(ValueError, match="is not a representation of the group"):
        EquivariantLinear(g, bad, reps.standard(g))
    with pytest.warns(UserWarning, match="no parameters and outputs zeros"):
        EquivariantLinear(g, reps.trivial(g), reps.det(g), bias=False)
