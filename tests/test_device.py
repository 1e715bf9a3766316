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
