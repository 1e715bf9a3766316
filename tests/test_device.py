"""The same code runs on CPU and CUDA (the CUDA half runs where a GPU is present)."""

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points


def test_explicit_cpu_device():
    rep = torchsym.discover(demo_points("triangle", 800).numpy(), device="cpu")
    assert rep.params["device"] == "cpu" and rep.group.name == "D3"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
@pytest.mark.parametrize("method", ["calibrated", "paper"])
@pytest.mark.parametrize("name", ["triangle", "box"])
def test_cuda_matches_cpu(method, name):
    pts = demo_points(name, 1500, seed=2)
    cpu = torchsym.discover(pts, method=method, seed=2)
    gpu = torchsym.discover(pts.cuda(), method=method, seed=2)
    assert gpu.params["device"].startswith("cuda")
    assert gpu.group.name == cpu.group.name


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_block_split_matches_cpu():
    pts = demo_points("box", 1500, seed=3)
    cpu = torchsym.discover(pts, seed=3, split="blocks")
    gpu = torchsym.discover(pts.cuda(), seed=3, split="blocks")
    assert gpu.params["split"] == "blocks" and gpu.group.name == cpu.group.name


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_grids_and_windowed_sweep_match_cpu():
    from torchsym.discovery.grid import BallGrid, RadiusGrid
    from torchsym.discovery.nearest import ScaledNearest
    from torchsym.discovery.sweep import sweep_axes, sweep_hits

    g = torch.Generator().manual_seed(0)
    buf = torch.rand(3000, 3, generator=g, dtype=torch.float64) * 2 - 1
    q = buf[torch.randint(3000, (4000,), generator=g)] + 0.1 * torch.randn(4000, 3, generator=g, dtype=torch.float64)
    radius = 0.03 + 0.1 * torch.rand(3000, generator=g, dtype=torch.float64)
    for make in (lambda b, r: BallGrid(b, 0.1), lambda b, r: RadiusGrid(b, r)):
        assert torch.equal(make(buf.cuda(), radius.cuda()).hits(q.cuda()).cpu(), make(buf, radius).hits(q))
    v_cpu, _ = ScaledNearest(buf, radius)(q)
    v_gpu, _ = ScaledNearest(buf.cuda(), radius.cuda())(q.cuda())
    assert torch.allclose(v_gpu.cpu(), v_cpu)
    axis = torch.tensor([0.0, 0.6, 0.8], dtype=torch.float64)
    need = torch.rand(300, 185, generator=g) < 0.2
    cpu = sweep_hits(q[:300], buf, axis, 0.034, 185, 0.07, need=need)
    gpu = sweep_hits(q[:300].cuda(), buf.cuda(), axis.cuda(), 0.034, 185, 0.07, need=need.cuda())
    assert (gpu.cpu() != cpu).double().mean() < 1e-3  # float ties at an arc's end aside
    axes = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8]], dtype=torch.float64)  # two axes, one pass
    need2 = torch.rand(2, 300, 185, generator=g) < 0.2
    tests2 = torch.stack([q[:300], q[300:600]])
    cpu2 = sweep_axes(tests2, buf, axes, 0.034, 185, 0.3, need=need2)  # windows by the slice table
    gpu2 = sweep_axes(tests2.cuda(), buf.cuda(), axes.cuda(), 0.034, 185, 0.3, need=need2.cuda())
    assert (gpu2.cpu() != cpu2).double().mean() < 1e-3
