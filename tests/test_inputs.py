"""Bad input raises a clear error naming the argument, before any tensor work."""

import math

import numpy as np
import pytest
import torch

import torchsym
from torchsym.datasets import demo_points

GOOD = demo_points("square", 50)


@pytest.mark.parametrize("points,exc,match", [
    (torch.zeros(0, 2), ValueError, "empty"),
    (torch.zeros(3, 2), ValueError, "at least"),
    (torch.zeros(10, 4), ValueError, "d = 2 or 3"),
    (torch.zeros(10), ValueError, r"shape \(N, d\)"),
    (torch.tensor([[0.0, float("nan")]] * 10), ValueError, "NaN or inf"),
    (torch.tensor([[0.0, float("inf")]] * 10), ValueError, "NaN or inf"),
    (np.array([["a", "b"]] * 10), TypeError, "real numbers"),
    (np.array([[1 + 1j, 0]] * 10), TypeError, "real numbers"),
    ([[0.0, 1.0], [1.0]], TypeError, "points"),
], ids=["empty", "too-few", "d4", "1d", "nan", "inf", "strings", "complex", "ragged"])
def test_bad_points(points, exc, match):
    with pytest.raises(exc, match=match):
        torchsym.discover(points)


@pytest.mark.parametrize("kwargs,exc,match", [
    ({"epsilon": 0.0}, ValueError, "epsilon must be > 0"),
    ({"epsilon": -0.1}, ValueError, "epsilon must be > 0"),
    ({"epsilon": "big"}, TypeError, "epsilon"),
    ({"threshold": 1.5}, ValueError, r"threshold must lie in \[0, 1\]"),
    ({"threshold": -0.1}, ValueError, "threshold"),
    ({"angle_increment": 0.0}, ValueError, "angle_increment must be > 0"),
    ({"angle_increment": 2 * math.pi}, ValueError, "angle_increment must be < 2"),
    ({"num_tests": 0}, ValueError, "num_tests must be >= 1"),
    ({"num_tests": 2.5}, TypeError, "num_tests"),
    ({"method": "magic"}, ValueError, "method must be one of"),
    ({"seed": -1}, ValueError, "seed"),
    ({"device": "not-a-device"}, ValueError, "device"),
], ids=lambda v: str(v) if not isinstance(v, dict) else "-".join(f"{k}={v[k]}" for k in v))
def test_bad_parameters(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        torchsym.discover(GOOD, **kwargs)


def test_dtypes_are_accepted():
    for t in (GOOD.half(), GOOD.double(), (GOOD * 100).long()):
        rep = torchsym.discover(t, method="paper")
        assert rep.num_points == 50


def test_soft_confidence_rejects_bad_shapes():
    with pytest.raises(ValueError, match="matrices must have shape"):
        torchsym.soft_confidence(GOOD, torch.eye(3), 0.1)
    with pytest.raises(ValueError, match="scale must be > 0"):
        torchsym.soft_confidence(GOOD, torch.eye(2), 0.0)
