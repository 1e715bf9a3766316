"""discover() on duplicated, degenerate and extreme buffers, and its argument checks."""

import math

import numpy as np
import pytest
import torch

import torchsym
from torchsym.datasets import demo_points


@pytest.mark.parametrize("name,seed", [("square", 900), ("rectangle", 901), ("reacher", 902), ("box", 903)])
def test_a_repeated_buffer_gives_the_original_group(name, seed):
    x = demo_points(name, 2000, seed=seed)
    g = torch.Generator().manual_seed(seed)
    repeated = torch.cat([x, x, x[torch.randperm(x.shape[0], generator=g)[:700]]])  # some rows thrice
    once = torchsym.discover(x, seed=seed)
    again = torchsym.discover(repeated[torch.randperm(repeated.shape[0], generator=g)], seed=seed)
    assert again.group.name == once.group.name
    assert again.params["duplicates"] == repeated.shape[0] - x.shape[0]
    assert again.params["distinct_points"] == x.shape[0]


def test_scale_does_not_change_the_group():
    g = torch.Generator().manual_seed(905)
    x = demo_points("rectangle", 2000, seed=906).double()
    base = torchsym.discover(x, seed=3).group
    for _ in range(4):
        c = 10 ** float(torch.empty(1).uniform_(-12, 12, generator=g))
        report = torchsym.discover(x * c, seed=3)
        assert report.group == base, c
        assert math.isclose(report.params["median_radius"],
                            torchsym.discover(x, seed=3).params["median_radius"] * c, rel_tol=1e-6)


@pytest.mark.parametrize("points,distinct", [(torch.ones(100, 2), 1),
                                             (torch.tensor([[0.0, 1.0], [1.0, 0.0]]).repeat(50, 1), 2),
                                             (torch.tensor([[0.0, 1.0, 2.0], [1.0, 0.0, 0.0], [3.0, 1, 1]]).repeat(9, 1), 3)])
def test_too_few_distinct_points_is_a_clear_error(points, distinct):
    with pytest.raises(ValueError, match=f"{distinct} distinct row"):
        torchsym.discover(points)


def test_numpy_integer_seeds_are_accepted_and_give_the_same_report():
    x = demo_points("square", 500, seed=907)
    a = torchsym.discover(x, seed=np.int64(3))
    b = torchsym.discover(x, seed=3)
    assert a.group == b.group and a.params["seed"] == 3 and isinstance(a.params["seed"], int)


@pytest.mark.parametrize("kwargs,error,match", [
    ({"seed": 2**64}, ValueError, "seed must be < 2\\*\\*63"),
    ({"seed": -1}, ValueError, "seed"),
    ({"seed": 1.5}, TypeError, "seed"),
    ({"source": "bogus"}, ValueError, "source must be one of"),
    ({"source": "kinematics"}, ValueError, "source applies to an env id"),
    ({"progress": "yes"}, TypeError, "progress must be True or False"),
    ({"device": "nonsense"}, ValueError, "device"),
])
def test_bad_arguments_are_refused_before_any_work(kwargs, error, match):
    with pytest.raises(error, match=match):
        torchsym.discover(demo_points("square", 200, seed=908), **kwargs)


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message of a machine without CUDA")
def test_cuda_on_a_machine_without_it_is_a_clear_error():
    with pytest.raises(ValueError, match="no CUDA device"):
        torchsym.discover(demo_points("square", 200, seed=909), device="cuda")


def test_paper_mode_refuses_an_epsilon_its_grid_cannot_index():
    x = demo_points("square", 300, seed=910)
    assert torchsym.discover(x * 1e12, method="paper").group.name == "C1"  # the rule, faithfully
    with pytest.raises(ValueError, match="epsilon=0.1 is too small"):
        torchsym.discover(x * 1e22, method="paper")
