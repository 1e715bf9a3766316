"""The default discover() returns exactly the right group on clouds with known symmetry."""

import math

import pytest
import torch
from conftest import TILT_2D, TILT_3D

import torchsym
from torchsym.datasets import demo_points
from torchsym.transforms import reflection_2d, rotation_2d

PLANAR = [
    ("square", "D4"),
    ("rectangle", "D2"),
    ("triangle", "D3"),
    ("pinwheel", "C4"),  # chiral: rotations, no reflections
    ("band", "D1"),  # the pendulum's narrow (x, cos theta) band: only x -> -x
    ("reacher", "O(2)"),  # continuous
    ("ell", "C1"),  # trivial
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name,expected", PLANAR, ids=[p[0] for p in PLANAR])
def test_planar_group(name, expected, seed):
    report = torchsym.discover(demo_points(name, 2000, seed=seed), seed=seed)
    assert report.group.name == expected


SPATIAL = [
    ("box", "D2h"),
    ("cylinder", "Dinfh"),
    ("dome", "Cinfv"),  # a table blocks z -> -z
    ("propeller", "C4"),  # chiral in 3-D
]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name,expected", SPATIAL, ids=[p[0] for p in SPATIAL])
def test_spatial_group(name, expected, seed):
    report = torchsym.discover(demo_points(name, 2000, seed=seed), seed=seed)
    assert report.group.name == expected


def test_cube_is_full_octahedral():
    report = torchsym.discover(demo_points("cube", 2000, seed=0))
    assert report.group.name == "Oh" and report.group.order == 48


@pytest.mark.parametrize("name,expected", [("square", "D4"), ("triangle", "D3"), ("pinwheel", "C4")])
def test_tilted_planar(name, expected):
    pts = demo_points(name, 2000, seed=3) @ TILT_2D.T
    group = torchsym.discover(pts, seed=3).group
    assert group.name == expected
    # the group holds the tilted symmetries themselves, not just a group of the same type:
    # rotations exactly, mirror lines to the buffer's orientation precision (about a degree for
    # 2000 points of a filled shape: only the boundary carries orientation information)
    n = int(expected[1:])
    assert group.contains(rotation_2d(torch.tensor([2 * math.pi / n], dtype=torch.float64))[0], atol=1e-9)
    if expected.startswith("D"):
        line = 0.3 + (math.pi / 2 if name == "triangle" else 0.0)
        assert group.contains(reflection_2d(torch.tensor([line]))[0].double(), atol=0.04)


@pytest.mark.parametrize("name,expected", [("box", "D2h"), ("cylinder", "Dinfh"), ("cube", "Oh")])
def test_tilted_spatial(name, expected):
    pts = demo_points(name, 2000, seed=4) @ TILT_3D.T
    group = torchsym.discover(pts, seed=4).group
    assert group.name == expected
    flip_x = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    tilted = TILT_3D.double() @ flip_x @ TILT_3D.double().T
    # a filled shape of 2000 points pins its orientation to a few degrees (only its boundary
    # carries orientation information): the tilted mirror is there up to that precision
    assert group.contains(tilted, atol=0.12)


@pytest.mark.parametrize("name,expected,noise", [
    ("square", "D4", 0.005),  # a tenth of the point spacing
    ("reacher", "O(2)", 0.0007),
    ("triangle", "D3", 0.004),
    ("box", "D2h", 0.01),
])
def test_small_noise_does_not_change_the_group(name, expected, noise):
    for seed in (0, 1):
        pts = demo_points(name, 2000, seed=seed, noise=noise)
        assert torchsym.discover(pts, seed=seed).group.name == expected


def test_the_45_degree_rotation_of_a_square_is_rejected():
    report = torchsym.discover(demo_points("square", 2000, seed=0))
    rot = report.families[0]
    k = int(torch.argmin((rot.params - math.pi / 4).abs()))
    assert not bool(rot.accepted[k])
    assert float(rot.confidence[k]) < report.params["threshold"]


def test_exact_elements_are_found_off_the_grid():
    # pi/2 is not a multiple of the grid step: refinement and snapping find it exactly
    group = torchsym.discover(demo_points("square", 2000, seed=0)).group
    quarter = rotation_2d(torch.tensor([math.pi / 2], dtype=torch.float64))[0]
    assert group.contains(quarter, atol=1e-9)


def test_calibrated_parameters_are_reported():
    p = torchsym.discover(demo_points("square", 1000, seed=0)).params
    for key in ("scale", "median_radius", "baseline", "threshold", "num_tests", "angle_increment"):
        assert key in p
    assert 0.9 < p["baseline"] <= 1.0 and p["threshold"] < p["baseline"]


def test_search_covers_mirror_lines_at_all_angles():
    fam = torchsym.discover(demo_points("triangle", 1000, seed=0)).families[1]
    lines = torch.tensor([c["angle"] for c in fam.describe])
    assert fam.kind == "reflection" and float(lines.min()) == 0.0 and float(lines.max()) > math.pi - 0.05


def test_float64_and_numpy_inputs_agree():
    pts = demo_points("triangle", 1000, seed=1)
    a = torchsym.discover(pts.double(), seed=1).group
    b = torchsym.discover(pts.numpy(), seed=1).group
    assert a.name == b.name == "D3"
