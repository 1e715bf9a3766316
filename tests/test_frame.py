"""The group's frame: joint refinement on the buffer's hull, its standard error, evidence snapping.

Seeds here were not looked at while the fit was developed; orientations are drawn in the tests.
"""

import math

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.frame import fit_frame, orient_group, snap_frame
from torchsym.groups import Group
from torchsym.transforms import describe_matrix, rotation_2d, rotation_3d


def _random_rotation(d: int, g: torch.Generator) -> torch.Tensor:
    if d == 2:
        return rotation_2d(torch.rand(1, generator=g, dtype=torch.float64) * 2 * math.pi, dtype=torch.float64)[0]
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))
    if torch.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _small_turn(d: int, g: torch.Generator, angle: float) -> torch.Tensor:
    if d == 2:
        return rotation_2d(torch.tensor([angle]), dtype=torch.float64)[0]
    axis = torch.randn(3, generator=g, dtype=torch.float64)
    return rotation_3d(axis / axis.norm(), torch.tensor([angle], dtype=torch.float64))[0]


def _diag_group(*signs) -> Group:
    return Group.from_matrices(torch.stack([torch.diag(torch.tensor(s, dtype=torch.float64)) for s in signs]))


TRUTH = {
    "square": Group.dihedral(4),
    "rectangle": Group.dihedral(2),
    "band": _diag_group([-1.0, 1.0]),
    "box": _diag_group([-1.0, 1, 1], [1, -1.0, 1], [1, 1, -1.0]),
    "cube": Group.octahedral(),
}


def _frame_error(fit, total: torch.Tensor) -> float:
    """Angle (rad) of the identified part of the frame's remaining turn ``total``."""
    from torchsym.discovery.frame import _log

    v = fit.basis.T @ _log(total)
    return float(v.norm())


@pytest.mark.parametrize("name,n", [("square", 2000), ("band", 2000), ("box", 4000), ("cube", 4000)])
def test_fit_recovers_a_turned_group_and_its_stated_error_matches_the_spread(name, n):
    g = torch.Generator().manual_seed(4242)
    errs, ses = [], []
    seeds = range(8) if name in ("square", "band") else range(3)
    for s in seeds:
        x = demo_points(name, n, seed=4300 + s).double()
        d = x.shape[1]
        q = _random_rotation(d, g)
        true = q @ TRUTH[name].elements @ q.T
        start = _small_turn(d, g, math.radians(2.0))  # what the sweep hands on: degrees off
        fit = fit_frame(x @ q.T, start @ true @ start.T, generator=g)
        # every element within 0.3 degrees of the truth (its axis, normal or mirror line)
        assert _frame_error(fit, fit.rotation @ start) < math.radians(0.3)
        errs.append(_frame_error(fit, fit.rotation @ start))
        ses.append(fit.stderr)
    e, s = torch.tensor(errs), torch.tensor(ses)
    r = e.shape[0]
    k = fit.basis.shape[1]
    # E|err|^2 = k sigma^2: the stated error is right to within a factor 2.5 over these draws
    ratio = float(e.pow(2).mean().sqrt() / (s.pow(2).mean() * k).sqrt())
    assert 0.25 < ratio < 2.5, (ratio, r)


@pytest.mark.parametrize("name,n,seed", [("square", 2000, 4400), ("rectangle", 2000, 4401), ("band", 2000, 4402),
                                         ("box", 4000, 4403), ("cube", 4000, 4404)])
def test_axis_aligned_clouds_come_out_exactly_on_the_axes(name, n, seed):
    report = torchsym.discover(demo_points(name, n, seed=seed), seed=seed)
    group = report.group
    assert group.name == TRUTH[name].name
    assert group == TRUTH[name]  # every element within 1e-6 of the exact one
    assert float((group.elements - group.elements.round()).abs().max()) < 1e-6
    frame = report.params["frame"]
    assert frame["snapped"] and frame["snap_distance"] is not None


def test_cylinder_axis_snaps_onto_z_and_a_tilted_one_does_not():
    x = demo_points("cylinder", 4000, seed=4405)
    report = torchsym.discover(x, seed=1)
    assert report.group.name == "Dinfh"
    assert torch.allclose(report.group.axis.abs(), torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), atol=1e-9)
    tilt = rotation_3d(torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), torch.tensor([math.radians(3.0)],
                                                                                          dtype=torch.float64))[0]
    tilted = torchsym.discover(x.double() @ tilt.T, seed=1)
    axis = tilted.group.axis
    true = tilt @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    assert not tilted.params["frame"]["snapped"]
    assert math.degrees(math.acos(min(1.0, abs(float(axis @ true))))) < 0.5


@pytest.mark.parametrize("name,n", [("square", 2000), ("rectangle", 2000), ("box", 4000)])
def test_a_generic_orientation_is_not_snapped(name, n):
    g = torch.Generator().manual_seed(4500)
    x = demo_points(name, n, seed=4501).double()
    d = x.shape[1]
    if d == 2:
        # a mirror line 1.3-1.7 degrees away from every multiple of 7.5 degrees (every snap target)
        q = rotation_2d(torch.tensor([math.radians(7.5 * 3 + 1.3 + 0.4 * float(torch.rand(1, generator=g)))]),
                        dtype=torch.float64)[0]
    else:
        q = _random_rotation(3, g)
    report = torchsym.discover(x @ q.T, seed=2)
    group = report.group
    assert group.name == TRUTH[name].name
    assert not report.params["frame"]["snapped"]
    assert float((group.elements - group.elements.round()).abs().max()) > 1e-3
    true = Group.from_matrices(q @ TRUTH[name].elements @ q.T, atol=1e-9)
    for m in group.elements:  # each element within 0.3 degrees of a true one
        assert true.contains(m, atol=2 * math.radians(0.3))


@pytest.mark.parametrize("name,seed", [("square", 4610), ("square", 4611), ("rectangle", 4612), ("triangle", 4613)])
def test_a_small_turn_is_not_snapped_and_no_turn_is(name, seed):
    """A 2-D cloud turned 0.5-0.8 degrees off an exact frame (about ten times the fit's error at
    2000 points) keeps its measured frame; the same cloud unturned comes out exact."""
    g = torch.Generator().manual_seed(seed)
    x = demo_points(name, 2000, seed=seed).double()
    aligned = torchsym.discover(x, seed=3).group
    # exact: a mirror line on a coordinate axis or diagonal to 1e-6 rad (a triangle's other
    # elements have irrational entries)
    mirrors = [describe_matrix(m) for m in aligned.elements if float(torch.linalg.det(m)) < 0]
    assert any(abs(math.sin(m["angle"] * 4)) < 1e-6 for m in mirrors)
    off = math.radians(0.5 + 0.3 * float(torch.rand(1, generator=g))) * (1 if seed % 2 else -1)
    base = math.pi / 4 * int(torch.randint(0, 8, (1,), generator=g))
    q = rotation_2d(torch.tensor([base + off]), dtype=torch.float64)[0]
    report = torchsym.discover(x @ q.T, seed=3)
    assert report.group.name == aligned.name
    assert not report.params["frame"]["snapped"]
    true = Group.from_matrices(q @ aligned.elements @ q.T, atol=1e-6)
    for m in report.group.elements:
        assert true.contains(m, atol=2 * math.radians(0.3))


def test_report_carries_the_errors():
    report = torchsym.discover(demo_points("rectangle", 2000, seed=4600), seed=0)
    mirrors = [e for e in report.elements if e["kind"] == "reflection"]
    assert mirrors and all(e["stderr"] > 0 for e in mirrors)
    assert all(e["stderr"] == 0 for e in report.elements if e["kind"] == "rotation")
    assert "±" in str(report)
    data = report.to_dict()
    assert data["params"]["frame"]["stderr"] > 0
    assert "fit" not in data["params"]["frame"]


def test_orient_keeps_what_has_no_frame():
    g = torch.Generator().manual_seed(0)
    x = demo_points("square", 500, seed=4700)
    trivial = Group.trivial(2)
    assert orient_group(trivial, x, lambda m: torch.ones(m.shape[0]), 0.5, generator=g) == (trivial, None)
    rotations = Group.cyclic(4)  # 2-D rotations commute with every change of frame
    assert fit_frame(x, rotations.elements, generator=g) is None
    flat = torch.cat([torch.rand(200, 2, generator=g, dtype=torch.float64), torch.zeros(200, 1, dtype=torch.float64)], 1)
    assert fit_frame(flat, TRUTH["box"].elements, generator=g) is None  # no volume: nothing to fit


def test_snap_refuses_what_the_error_cannot_cover():
    g = torch.Generator().manual_seed(4800)
    x = demo_points("band", 2000, seed=4801).double()
    turn = rotation_2d(torch.tensor([math.radians(0.5)]), dtype=torch.float64)[0]
    fit = fit_frame(x @ turn.T, TRUTH["band"].elements, generator=g)
    assert snap_frame(fit) is None  # the band's mirror is known to ~0.001 degrees: 0.5 is far
    info = describe_matrix(fit.elements[1])
    assert abs(math.degrees(info["angle"]) - 90.5) < 0.01


@pytest.mark.parametrize("size,seed", [(1000, 5), (2000, 6), (5000, 7)])
def test_inverted_pendulum_mirror_is_exactly_x_to_minus_x(size, seed):
    report = torchsym.discover("InvertedPendulum-v5", buffer_size=size, seed=seed, progress=False)
    mirror = torch.diag(torch.tensor([-1.0, 1.0], dtype=torch.float64))
    assert report.group.order == 2 and torch.equal(report.group.elements[1], mirror)


def test_f_quantile_matches_scipy():
    from scipy.stats import f

    from torchsym.discovery.frame import f_quantile

    g = torch.Generator().manual_seed(4900)
    for _ in range(12):
        p = 1 - 10 ** float(torch.empty(1).uniform_(-4, -1, generator=g))
        d1 = int(torch.randint(1, 4, (1,), generator=g))
        d2 = int(torch.randint(3, 60, (1,), generator=g))
        assert math.isclose(f_quantile(p, d1, d2), float(f.ppf(p, d1, d2)), rel_tol=1e-6), (p, d1, d2)
