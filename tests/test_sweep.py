"""The closed-form angular sweep equals the brute-force test at every grid angle."""

import math

import pytest
import torch

from torchsym.discovery.membership import scaled_nn_distance, slice_starts
from torchsym.discovery.sweep import sweep_hits
from torchsym.transforms import rotation_2d, rotation_3d


@pytest.mark.parametrize("per_point", [False, True], ids=["fixed-eps", "per-point-radius"])
@pytest.mark.parametrize("axis", [None, (0.0, 0.0, 1.0), (1.0, 2.0, 3.0)], ids=["2d", "z", "oblique"])
def test_sweep_equals_brute_force(axis, per_point):
    g = torch.Generator().manual_seed(0)
    d = 2 if axis is None else 3
    buf = torch.rand(1500, d, generator=g, dtype=torch.float64) * 2 - 1
    tests = buf[torch.randint(1500, (150,), generator=g)] + 0.01
    radius = torch.rand(1500, generator=g, dtype=torch.float64) * 0.08 + 0.02 if per_point else 0.07
    inc = 0.034
    count = math.ceil(2 * math.pi / inc)
    ax = None if axis is None else torch.tensor(axis, dtype=torch.float64) / torch.tensor(axis).norm()
    hits = sweep_hits(tests, buf, ax, inc, count, radius)
    angles = torch.arange(count, dtype=torch.float64) * inc
    mats = rotation_2d(angles, dtype=torch.float64) if d == 2 else rotation_3d(ax.expand(count, 3), angles)
    moved = torch.einsum("kij,tj->kti", mats, tests)
    brute = (scaled_nn_distance(moved, buf, radius) <= 1).T
    disagree = (hits != brute).float().mean()
    assert disagree < 1e-3  # only exact ties on an arc's end may differ
    assert 0.05 < hits.float().mean() < 0.95  # a non-trivial case


@pytest.mark.parametrize("n_tests", [300, 46_000], ids=["slots-in-float32", "slots-past-2**24"])
def test_float32_sweep_equals_brute_force(n_tests):
    # the pairs' slots in the difference array ride along in float32 while exact (below 2^24);
    # past that (46 000 tests x 371 slots) they are computed in int64: both must stay exact
    g = torch.Generator().manual_seed(3)
    buf = torch.rand(300, 3, generator=g) * 2 - 1
    tests = buf[torch.randint(300, (n_tests,), generator=g)] + 0.02
    ax = torch.tensor([0.0, 1.0, 1.0]) / math.sqrt(2)
    inc = 0.034
    count = math.ceil(2 * math.pi / inc)
    hits = sweep_hits(tests, buf, ax, inc, count, 0.15)
    last = tests[-200:].double()  # the rows with the largest slot offsets
    angles = torch.arange(count, dtype=torch.float64) * inc
    moved = torch.einsum("kij,tj->kti", rotation_3d(ax.double().expand(count, 3), angles), last)
    brute = (scaled_nn_distance(moved, buf.double(), 0.15) <= 1).T
    assert (hits[-200:] != brute).float().mean() < 1e-3  # float32 ties on an arc's end only
    assert 0.05 < brute.float().mean() < 0.95


def test_points_on_the_axis_are_hits_at_every_angle():
    buf = torch.tensor([[0.0, 0.0], [1.0, 0.0]], dtype=torch.float64)
    tests = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    assert bool(sweep_hits(tests, buf, None, 0.1, 62, 0.05).all())


@pytest.mark.parametrize("per_point", [False, True], ids=["fixed-eps", "per-point-radius"])
@pytest.mark.parametrize("axis", [None, (0.0, 0.0, 1.0), (1.0, 2.0, 3.0)], ids=["2d", "z", "oblique"])
@pytest.mark.parametrize("share", [0.02, 0.3, 0.9])
@pytest.mark.parametrize("cells", ["eps", "eps/2", "eps-bisect"])
def test_windowed_sweep_equals_the_full_sweep_where_asked(axis, per_point, share, cells, monkeypatch):
    # `need` restricts the pairs to those whose arc can reach a wanted angle: the answer at the
    # wanted angles must not change, whatever the pattern (sparse, dense, wrapping past angle 0),
    # with either cell size of the windows (chosen by density; forced here), and with the windows
    # found through the slice table or (where cells are too many for it; forced) by bisection
    import torchsym.discovery.sweep as sweep

    monkeypatch.setattr(sweep, "_DENSE", 0.0 if cells == "eps/2" else math.inf)
    if cells == "eps-bisect":
        monkeypatch.setattr(sweep, "_MIN_SLICES", 1 << 20)
    g = torch.Generator().manual_seed(1)
    d = 2 if axis is None else 3
    buf = torch.rand(2000, d, generator=g, dtype=torch.float64) * 2 - 1
    tests = buf[torch.randint(2000, (200,), generator=g)] + 0.01
    tests[0] = 0.0  # on the axis: every angle is the same point
    tests[1, :2] = 0.02  # near the axis: arcs wider than half the circle
    radius = torch.rand(2000, generator=g, dtype=torch.float64) * 0.08 + 0.02 if per_point else 0.07
    inc = 0.034
    count = math.ceil(2 * math.pi / inc)
    ax = None if axis is None else torch.tensor(axis, dtype=torch.float64) / torch.tensor(axis).norm()
    need = torch.rand(200, count, generator=g) < share
    need[2] = False
    need[3] = True
    need[4, :3] = need[4, -3:] = True  # one run across angle 0
    full = sweep_hits(tests, buf, ax, inc, count, radius)
    part = sweep_hits(tests, buf, ax, inc, count, radius, need=need)
    assert torch.equal(part, full & need)
    assert 0.02 < float(full[need].double().mean()) < 0.98  # hits and misses among the wanted


def test_radii_over_a_wide_range_are_swept_in_levels_and_stay_exact():
    # radii over a factor of 30: the sweep splits the buffer by radius level (see _radius_levels)
    from torchsym.discovery.sweep import _radius_levels

    g = torch.Generator().manual_seed(2)
    buf = torch.rand(1500, 3, generator=g, dtype=torch.float64) * 2 - 1
    tests = buf[torch.randint(1500, (150,), generator=g)] + 0.01
    radius = 0.005 * torch.exp(torch.rand(1500, generator=g, dtype=torch.float64) * math.log(30.0))
    assert len(_radius_levels(radius, planar=False)) >= 4
    inc = 0.034
    count = math.ceil(2 * math.pi / inc)
    ax = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64) / math.sqrt(14.0)
    hits = sweep_hits(tests, buf, ax, inc, count, radius)
    mats = rotation_3d(ax.expand(count, 3), torch.arange(count, dtype=torch.float64) * inc)
    brute = (scaled_nn_distance(torch.einsum("kij,tj->kti", mats, tests), buf, radius) <= 1).T
    assert (hits != brute).double().mean() < 1e-3
    assert 0.05 < float(hits.double().mean()) < 0.95
    need = torch.rand(150, count, generator=g) < 0.3
    assert torch.equal(sweep_hits(tests, buf, ax, inc, count, radius, need=need), hits & need)


@pytest.mark.parametrize("per_point", [False, True], ids=["fixed-eps", "per-point-radius"])
@pytest.mark.parametrize("cells", ["all-pairs", "eps", "eps/2", "eps-bisect"])
def test_axes_swept_together_answer_as_each_alone(per_point, cells, monkeypatch):
    # several axes share one pass (each axis its own block of cells): no pair may mix two axes,
    # whichever way the pairs are found, and in chunks of pairs as small as the answer needs
    import torchsym.discovery.sweep as sweep
    from torchsym.discovery.sweep import sweep_axes

    monkeypatch.setattr(sweep, "_DENSE", 0.0 if cells == "eps/2" else math.inf)
    monkeypatch.setattr(sweep, "_CHUNK", 700)
    # the windows through the slice table (fewer slices than the library's least: the answer
    # must not depend on them) or, forced, by bisection
    monkeypatch.setattr(sweep, "_MIN_SLICES", 1 << 20 if cells == "eps-bisect" else 32)
    tables = []
    monkeypatch.setattr(sweep, "slice_starts", lambda *a: tables.append(1) or slice_starts(*a))
    g = torch.Generator().manual_seed(4)
    buf = torch.rand(300, 3, generator=g, dtype=torch.float64) * 2 - 1
    axes = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 3.0]], dtype=torch.float64)
    axes = axes / axes.norm(dim=1, keepdim=True)
    tests = buf[torch.randint(300, (3, 120), generator=g)] * 0.9  # each axis its own tests
    radius = torch.rand(300, generator=g, dtype=torch.float64) * 0.1 + 0.1 if per_point else 0.2
    inc = 0.034
    count = math.ceil(2 * math.pi / inc)
    need = None if cells == "all-pairs" else torch.rand(3, 120, count, generator=g) < 0.3
    together = sweep_axes(tests, buf, axes, inc, count, radius, need=need)
    assert bool(tables) == (cells in ("eps", "eps/2"))
    alone = torch.stack([sweep_hits(tests[k], buf, axes[k], inc, count, radius,
                                    need=None if need is None else need[k]) for k in range(3)])
    assert together.shape == (3, 120, count)
    assert torch.equal(together, alone)
    assert 0.05 < float(together.double().mean()) < 0.95
    with pytest.raises(ValueError, match="one axis"):
        sweep_axes(tests[:2, :, :2], buf[:, :2], None, inc, count, radius)
