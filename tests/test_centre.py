"""The symmetry centre found from the buffer (``discover(..., centre="auto")``)."""

import math

import numpy as np
import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.centre import fit_centre, moved_directions

# seeds no development run used: the offsets and point draws are fresh
SEEDS = (123_401, 123_402)


def _spacing(x: torch.Tensor) -> float:
    from scipy.spatial import ConvexHull

    return (ConvexHull(x.numpy()).volume / x.shape[0]) ** (1 / x.shape[1])


def _offset(d: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(d, generator=g, dtype=torch.float64) * 2 - 1) * 5  # anywhere in a box of side 10


def _same_group(a, b) -> bool:
    if a.name != b.name or a.is_finite != b.is_finite:
        return False
    if not a.is_finite:
        return True
    # the same elements up to the frame's error (a degree)
    dist = (a.elements[:, None] - b.elements[None]).abs().amax(dim=(2, 3))
    return bool((dist.min(dim=1).values < math.sin(math.radians(1))).all())


@pytest.mark.parametrize("name,n", [("square", 2000), ("triangle", 2000), ("reacher", 1500), ("pinwheel", 2000),
                                    ("box", 2000)])
@pytest.mark.parametrize("seed", SEEDS)
def test_an_offset_cloud_gives_the_group_at_the_origin_about_its_centre(name, n, seed):
    x = demo_points(name, n, seed=seed).double()
    c = _offset(x.shape[1], seed)
    at_origin = torchsym.discover(x, seed=seed)
    moved = torchsym.discover(x + c, seed=seed)
    assert _same_group(moved.group, at_origin.group), (moved.group.name, at_origin.group.name)
    found = moved.centre
    basis = moved_directions(moved.group.elements if moved.group.is_finite else moved.group.discretize(8).elements)
    # the centre in the directions the group moves, within a fraction of the point spacing
    err = basis.T @ (found - c)
    assert float(err.norm()) < 0.3 * _spacing(x), (err.tolist(), _spacing(x))
    assert moved.params["centre"]["stderr"] is not None and not moved.params["centre"]["snapped"]
    # each element is an isometry about the centre: the centre is its fixed point
    aff = moved.affine_elements()
    h = torch.cat([found, torch.ones(1, dtype=torch.float64)])
    assert torch.allclose(aff @ h, h.expand(aff.shape[0], -1), atol=1e-9)


def test_a_centred_cloud_is_taken_about_the_origin_exactly():
    x = demo_points("square", 2000, seed=123_410).double()
    auto = torchsym.discover(x, seed=5)
    origin = torchsym.discover(x, seed=5, centre=None)
    assert auto.params["centre"]["origin_inside"] and auto.params["centre"]["snapped"]
    assert torch.equal(auto.centre, torch.zeros(2, dtype=torch.float64))
    assert torch.equal(auto.group.elements, origin.group.elements)  # the same draws, the same answer
    assert origin.params["centre"]["mode"] == "origin"
    assert "centre: the origin" in str(auto)


def test_the_trivial_group_has_no_centre():
    x = demo_points("ell", 1500, seed=123_411).double() + 3.0
    report = torchsym.discover(x, seed=0)
    assert report.group.order == 1 and report.centre is None


def test_a_given_centre_is_the_same_as_moving_the_buffer():
    x = demo_points("triangle", 1500, seed=123_412).double()
    c = torch.tensor([2.5, -1.0], dtype=torch.float64)
    given = torchsym.discover(x + c, seed=1, centre=c.tolist())
    moved = torchsym.discover(x, seed=1, centre=None)
    assert _same_group(given.group, moved.group)
    assert given.params["centre"]["mode"] == "given" and torch.allclose(given.centre, c)


def test_paper_mode_stays_about_the_origin_and_takes_a_centre_when_given():
    x = demo_points("square", 1500, seed=123_413).double()
    c = torch.tensor([4.0, 1.5], dtype=torch.float64)
    plain = torchsym.discover(x, method="paper", seed=0)
    off = torchsym.discover(x + c, method="paper", seed=0)  # the paper's test: about the origin
    assert off.params["centre"]["mode"] == "origin" and off.group.order < plain.group.order
    given = torchsym.discover(x + c, method="paper", seed=0, centre=c)
    assert given.group.name == plain.group.name
    auto = torchsym.discover(x + c, method="paper", seed=0, centre="auto")
    assert auto.group.name == plain.group.name and auto.params["centre"]["mode"] == "auto"


def test_the_stated_error_matches_the_spread_over_seeds():
    # hull centroids of fresh square buffers about the origin: error / stated error per coordinate
    z = []
    for s in range(40):
        x = demo_points("square", 1000, seed=123_500 + s).double()
        fit = fit_centre(x, generator=torch.Generator().manual_seed(s))
        z.append((fit.estimate / torch.diagonal(fit.covariance).sqrt()).numpy())
    z = np.concatenate(z)
    rms = float(np.sqrt(np.mean(z**2)))
    assert 0.4 < rms < 2.5, rms


def test_a_shifted_pendulum_gives_the_mirror_about_the_shifted_point():
    from torchsym.envs import collect

    x = torch.as_tensor(collect("InvertedPendulum-v5", 1000, seed=7, progress=False), dtype=torch.float64)
    shift = torch.tensor([0.37, 0.0], dtype=torch.float64)
    report = torchsym.discover(x + shift, seed=7, split="blocks")
    mirror = torch.diag(torch.tensor([-1.0, 1.0], dtype=torch.float64))
    assert report.group.order == 2 and torch.allclose(report.group.elements[1], mirror, atol=1e-6)
    p = report.params["centre"]
    assert p["estimator"] in ("hull", "mean") and not p["snapped"]
    assert abs(float(report.centre[0]) - 0.37) < max(4 * p["stderr"][0], 1e-3)
    assert float(report.centre[1]) == 0.0  # the mirror fixes y: the fixed line's point nearest the origin


def test_the_centre_survives_json_and_is_printed(tmp_path):
    x = demo_points("square", 1500, seed=123_414).double() + torch.tensor([1.0, -2.0], dtype=torch.float64)
    report = torchsym.discover(x, seed=0)
    path = report.save(tmp_path / "r.json")
    back = torchsym.SymmetryReport.load(path)
    assert torch.equal(back.centre, report.centre)
    assert "centre: (" in str(back) and "estimated from the buffer's hull" in str(back)


@pytest.mark.parametrize("bad,err", [("bogus", ValueError), ([1.0], ValueError), ([1.0, float("nan")], ValueError),
                                     (object(), TypeError)])
def test_a_bad_centre_is_refused_before_any_work(bad, err):
    with pytest.raises(err, match="centre"):
        torchsym.discover(demo_points("square", 200, seed=0), centre=bad)


def test_the_plot_draws_the_mirrors_through_the_centre(tmp_path):
    pytest.importorskip("matplotlib")
    x = demo_points("rectangle", 1500, seed=123_415).double() + torch.tensor([3.0, 2.0], dtype=torch.float64)
    report = torchsym.discover(x, seed=0)
    path = report.plot(tmp_path / "r.png")
    assert path.stat().st_size > 10_000
    from torchsym.plotting import _centre_caption

    assert "centre (3" in _centre_caption(report)


def test_the_command_line_takes_a_centre(tmp_path, capsys):
    from torchsym.cli import main

    pts = demo_points("square", 600, seed=123_416).double() + torch.tensor([2.0, 0.0], dtype=torch.float64)
    torch.save(pts, tmp_path / "pts.pt")
    assert main(["discover", str(tmp_path / "pts.pt"), "--quiet"]) == 0
    assert "estimated from the buffer's hull" in capsys.readouterr().out
    assert main(["discover", str(tmp_path / "pts.pt"), "--quiet", "--centre", "2,0"]) == 0
    assert "centre: (2, 0), as given" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["discover", str(tmp_path / "pts.pt"), "--centre", "left"])
    assert exc.value.code == 2
    assert "--centre must be auto, origin or comma-separated numbers" in capsys.readouterr().err


def test_a_spec_measures_positions_from_a_discovered_centre():
    from torchsym.envs import get_spec

    spec = get_spec("Reacher-v5")
    moved = spec.with_origin([0.3, -0.2])
    np.testing.assert_allclose(moved.origin_point(), [0.3, -0.2])
    group = spec.default_group()
    i = 1  # a non-identity element moves positions about the new origin
    obs = np.zeros(spec.obs_size)
    target = list(spec.obs_field("target xy").indices)
    obs[target] = [0.3, -0.2]  # the origin itself is fixed
    out = moved.transform_obs(group, i, obs)
    np.testing.assert_allclose(out[target], [0.3, -0.2], atol=1e-12)
    assert not np.allclose(spec.transform_obs(group, i, obs)[target], [0.3, -0.2])  # about 0 it moves
    with pytest.raises(ValueError, match="point"):
        spec.with_origin([1.0])
