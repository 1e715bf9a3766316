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
    ("band", "D1"),  # the pendulum's narrow (x, cos theta) band about the origin: only x -> -x
    ("reacher", "O(2)"),  # continuous
    ("ell", "C1"),  # trivial
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name,expected", PLANAR, ids=[p[0] for p in PLANAR])
def test_planar_group(name, expected, seed):
    # about its centre the thin band's y -> 2c - y is a near-symmetry (its cos theta density is
    # skewed): D1 or D2 by seed (docs/limitations.md); the pendulum's question is about the origin
    centre = None if name == "band" else "auto"
    report = torchsym.discover(demo_points(name, 2000, seed=seed), seed=seed, centre=centre)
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
    # about the origin: the propeller's half-turns about horizontal axes through its centre miss
    # within the test's margin at 2000 points, and about its centre are sometimes accepted
    centre = None if name == "propeller" else "auto"
    report = torchsym.discover(demo_points(name, 2000, seed=seed), seed=seed, centre=centre)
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


def _walks(n_walks, length, step, seed):
    """Short random walks from uniform starts in the unit disc, rows in stream (time) order."""
    g = torch.Generator().manual_seed(seed)
    r = torch.rand(n_walks, 1, generator=g, dtype=torch.float64).sqrt()
    a = torch.rand(n_walks, 1, generator=g, dtype=torch.float64) * 2 * math.pi
    start = torch.cat([r * a.cos(), r * a.sin()], 1)
    steps = torch.randn(n_walks, length, 2, generator=g, dtype=torch.float64) * step
    return (start[:, None] + steps.cumsum(1)).reshape(-1, 2)


def test_block_split_keeps_whole_blocks_together():
    from torchsym.discovery.calibration import BLOCKS, _halves

    pts = torch.arange(1000, dtype=torch.float64)[:, None].repeat(1, 2)  # row i holds i
    halves, labels, used = _halves(pts, "blocks", torch.Generator().manual_seed(0))
    assert used == "blocks"
    rows = [h[:, 0].long() for h in halves]
    assert sorted(torch.cat(rows).tolist()) == list(range(1000))
    block = torch.arange(1000) * BLOCKS // 1000
    assert all(torch.equal(lab, block[r]) for lab, r in zip(labels, rows))  # each row's own block
    owner = torch.zeros(1000, dtype=torch.long)
    owner[rows[1]] = 1
    for b in range(BLOCKS):  # every block lies wholly in one half, and each half has half the blocks
        assert owner[block == b].unique().numel() == 1
    assert int(owner[torch.searchsorted(block, torch.arange(BLOCKS))].sum()) == BLOCKS // 2
    again, _, _ = _halves(pts, "blocks", torch.Generator().manual_seed(0))
    assert all(torch.equal(a, b) for a, b in zip(halves, again))


def test_block_split_gives_trajectory_buffers_an_honest_tolerance():
    # at random, a held-out point's trajectory neighbours (0.01 away) are in the reference, so
    # the identity looks far better than a fresh walk would and the tolerance comes out tight
    pts = _walks(200, 10, 0.01, seed=0)
    rand = torchsym.discover(pts, seed=0, split="random").params
    blocks = torchsym.discover(pts, seed=0, split="blocks").params
    assert rand["split"] == "random" and blocks["split"] == "blocks"
    assert blocks["median_radius"] > 2.5 * rand["median_radius"]


def test_design_effect_measures_misses_that_come_in_blocks():
    from torchsym.discovery.calibration import Fold, _design_effect

    blocks = torch.arange(2048) * 64 // 2048  # 32 tests in each of 64 blocks
    fold = [Fold(torch.zeros(1, 2), torch.zeros(2048, 2), torch.ones(1), blocks)]
    g = torch.Generator().manual_seed(0)
    scattered = torch.rand(2048, generator=g) < 0.02  # independent misses: no inflation
    assert _design_effect(scattered, fold) < 1.6
    clumped = torch.zeros(2048, dtype=torch.bool)  # the same number of misses, in two blocks
    clumped[:int(scattered.sum())] = True
    assert _design_effect(clumped, fold) > 10
    unblocked = [Fold(torch.zeros(1, 2), torch.zeros(2048, 2), torch.ones(1))]
    assert _design_effect(clumped, unblocked) == 1.0  # a random split: binomial


def test_trajectory_buffers_widen_the_interval_by_their_clustering():
    from torchsym.discovery.calibration import calibrate
    from torchsym.transforms import rotation_2d

    pts = _walks(200, 10, 0.01, seed=0)
    rand = torchsym.discover(pts, seed=0, split="random").params
    assert rand["design_effect"] == 1.0
    turn = rotation_2d([math.pi / 2], dtype=torch.float64)
    unit = pts.double() / pts.double().norm(dim=1).pow(2).mean().sqrt()
    widths = {}
    for split in ("random", "blocks"):
        cal = calibrate(unit, num_tests=None, generator=torch.Generator().manual_seed(0), split=split)
        j = cal.judge(turn)
        widths[split] = float(j.upper - j.lower)
    # the tests of a block miss together: the cluster-robust interval is wider than the binomial one
    assert widths["blocks"] > 1.1 * widths["random"]
    report = torchsym.discover(pts, seed=0, split="blocks")
    assert report.params["design_effect"] > 1.5
    # 2000 rows worth a few hundred independent points: what the buffer shows, with the warning
    assert report.group.is_subgroup_of(torchsym.Group.o2()) and not report.conclusive
    more = torchsym.discover(_walks(400, 10, 0.01, seed=0), seed=0, split="blocks")
    assert more.group.name == "O(2)" and more.conclusive  # the disc, with enough walks
    fixed = torchsym.discover(pts, seed=0, split="blocks", epsilon=0.05).params  # a fixed radius too
    assert fixed["design_effect"] > 1.5
    assert f"in blocks (design effect {report.params['design_effect']:.2g})" in str(report)


def test_block_split_changes_nothing_on_independent_points():
    pts = demo_points("square", 2000, seed=1)
    rand = torchsym.discover(pts, seed=1, split="random")
    blocks = torchsym.discover(pts, seed=1, split="blocks")
    assert rand.group.name == blocks.group.name == "D4"
    assert 0.75 < blocks.params["median_radius"] / rand.params["median_radius"] < 1.33


def test_block_split_tests_every_point_once_when_asked_for_all():
    pts = _walks(100, 10, 0.01, seed=1)  # 1000 rows: block halves of unequal size
    report = torchsym.discover(pts, seed=1, split="blocks", num_tests=1000)
    assert report.params["num_tests"] == 1000


def test_a_small_buffer_is_split_at_random_and_says_so():
    report = torchsym.discover(demo_points("square", 100), split="blocks")
    assert report.params["split"] == "random"


def test_split_is_validated():
    from torchsym.discovery.calibration import calibrate

    with pytest.raises(ValueError, match="split"):
        torchsym.discover(demo_points("square", 500), split="halves")
    with pytest.raises(ValueError, match="split applies to method='calibrated'"):
        torchsym.discover(demo_points("square", 500), method="paper", split="blocks")
    with pytest.raises(ValueError, match="split"):
        calibrate(demo_points("square", 500), num_tests=None, generator=torch.Generator(), split="bogus")


def test_a_tilted_mirror_still_adds_its_coset_to_a_continuous_group():
    # a refined mirror can tilt the rotation axis by a few degrees: the group must still gain the
    # mirror coset (the exact member of it is then verified), not drop it as a non-normaliser
    from torchsym.discovery.assemble import assemble_group
    from torchsym.discovery.calibration import calibrate
    from torchsym.transforms import rotation_3d

    pts = demo_points("dome", 2000, seed=0)  # Cinfv about z
    cal = calibrate(pts, num_tests=None, generator=torch.Generator().manual_seed(0))
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    tilt = rotation_3d(torch.tensor([[0.0, 1.0, 0.0]], dtype=torch.float64),
                       torch.tensor([math.radians(3.0)], dtype=torch.float64))[0]
    normal = tilt @ torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)  # 3 degrees out of the plane
    mirror = torch.eye(3, dtype=torch.float64) - 2 * torch.outer(normal, normal)
    assert float((mirror @ z - z).abs().max()) > 0.05  # beyond the group's own axis check
    group = assemble_group(3, mirror[None], torch.ones(1), z, cal.confidence, cal.threshold, atol=0.05)
    assert group.name == "Cinfv"
    assert group.contains(torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64)), atol=1e-9)
    # and a candidate of the wrong coset for the set (z -> -z across the table) is still refused
    flip = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64))
    assert assemble_group(3, flip[None], torch.ones(1), z, cal.confidence, cal.threshold, atol=0.05).name == "Cinf"
