"""The lookup grid of the paper test: its sure answers are right, its exact answers equal brute force."""

import itertools
import math

import pytest
import torch

import torchsym.discovery.grid as grid_module
from torchsym.discovery.grid import HIT, MAYBE, MISS, BallGrid, Columns, RadiusGrid
from torchsym.discovery.membership import scaled_nn_distance, segment_pairs, sort_ids, sort_keys
from torchsym.discovery.nearest import ScaledNearest
from torchsym.transforms import rotation_2d, rotation_3d


def _cloud(d, kind, n=3000, seed=0):
    g = torch.Generator().manual_seed(seed)
    if kind == "uniform":
        return torch.rand(n, d, generator=g, dtype=torch.float64) * 2 - 1
    # clusters of very different density, with empty space between them
    centres = torch.rand(6, d, generator=g, dtype=torch.float64) * 4 - 2
    scale = torch.rand(6, 1, generator=g, dtype=torch.float64) * 0.3 + 0.02
    pick = torch.randint(6, (n,), generator=g)
    return centres[pick] + scale[pick] * torch.randn(n, d, generator=g, dtype=torch.float64)


def _queries(buf, seed=1):
    g = torch.Generator().manual_seed(seed)
    n, d = buf.shape
    near = buf[torch.randint(n, (4000,), generator=g)] + 0.15 * torch.randn(4000, d, generator=g, dtype=buf.dtype)
    wide = torch.rand(2000, d, generator=g, dtype=buf.dtype) * 8 - 4  # far outside the box too
    return torch.cat([near, wide])


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", ["uniform", "clusters"])
@pytest.mark.parametrize("fineness", [None, 6, 9])
def test_lookup_answers_are_sound_and_exact_answers_equal_brute_force(d, kind, fineness, monkeypatch):
    if fineness is not None:  # finer cells: larger squared offsets, int16 lattices from m = 9
        monkeypatch.setattr(grid_module, "_RESOLUTIONS", (fineness,))
        monkeypatch.setattr(grid_module, "_MAX_CELLS", {fineness: 1 << 24})
        monkeypatch.setattr(grid_module, "_CELLS_PER_POINT", 1 << 12)
    buf = _cloud(d, kind)
    eps = 0.1 if fineness is None else 0.4
    grid = BallGrid(buf, eps)
    q = _queries(buf)
    truth = scaled_nn_distance(q, buf, eps) <= 1
    state = grid.classify(q)
    assert not bool((truth & (state == MISS)).any())
    assert not bool((~truth & (state == HIT)).any())
    assert bool((state == MAYBE).any()) and bool((state == HIT).any()) and bool((state == MISS).any())
    assert torch.equal(grid.hits(q), truth)
    assert torch.equal(grid.exact(q), truth)  # the point-by-point check holds for any query
    monkeypatch.setattr(grid_module, "_COLUMNS_PER_POINT", -1)  # slabs by bisection
    assert torch.equal(BallGrid(buf, eps).exact(q), truth)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("split", [1, 2, 3])
@pytest.mark.parametrize("slabs", ["table", "bisection"])
def test_the_column_index_finds_every_neighbour_at_any_column_split(d, split, slabs, monkeypatch):
    # columns of reach / split (chosen by density; forced here): exact membership and the
    # nearest-point search must still see every buffer point within reach
    loads = {1: (math.inf, math.inf), 2: (0, math.inf), 3: (0, 0)}[split]
    monkeypatch.setattr(grid_module, "_SPLIT_LOADS", loads)
    if slabs == "bisection":
        monkeypatch.setattr(grid_module, "_COLUMNS_PER_POINT", -1)
    buf = _cloud(d, "clusters")
    q = _queries(buf)
    grid = BallGrid(buf, 0.1)
    assert grid.columns.split == split
    assert torch.equal(grid.exact(q), scaled_nn_distance(q, buf, 0.1) <= 1)
    dist = torch.cdist(q, buf) / 0.05
    value, _ = ScaledNearest(buf, 0.05)(q)
    assert torch.allclose(value, dist.min(dim=1).values, rtol=1e-9, atol=1e-12)


def test_a_dense_buffer_is_mostly_settled_by_the_lookup():
    g = torch.Generator().manual_seed(0)
    buf = torch.rand(20000, 3, generator=g, dtype=torch.float64)
    q = buf[torch.randint(20000, (5000,), generator=g)] @ torch.tensor(
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)  # a quarter turn
    state = BallGrid(buf, 0.1).classify(q)
    assert float((state == MAYBE).double().mean()) < 0.15


def test_queries_of_any_shape_and_a_grid_too_fine_raises():
    buf = _cloud(3, "uniform", n=500)
    grid = BallGrid(buf, 0.2)
    q = _queries(buf).reshape(3, -1, 3)
    assert grid.hits(q).shape == q.shape[:-1]
    assert torch.equal(grid.hits(q), scaled_nn_distance(q, buf, 0.2) <= 1)
    with pytest.raises(ValueError, match="too fine"):
        BallGrid(buf * 1e4, 1e-3 * math.sqrt(3))


@pytest.mark.parametrize("d", [2, 3])
def test_per_point_radii_equal_brute_force(d):
    # the calibrated mode's radii: density-adaptive, over a factor of ~30 (several grid levels)
    buf = _cloud(d, "clusters")
    g = torch.Generator().manual_seed(2)
    radius = 0.01 * torch.exp(torch.rand(buf.shape[0], generator=g, dtype=torch.float64) * math.log(30.0))
    q = _queries(buf)
    truth = scaled_nn_distance(q, buf, radius) <= 1
    assert 0.05 < float(truth.double().mean()) < 0.95
    index = RadiusGrid(buf, radius)
    assert len(index.levels) >= 4
    assert torch.equal(index.hits(q), truth)
    one = BallGrid(buf, radius)  # one grid for the whole range: slower, as exact
    assert torch.equal(one.hits(q), truth)
    with pytest.raises(ValueError, match="radius"):
        RadiusGrid(buf, radius[:-1])


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("split", [1, 2, 3])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("slabs", ["table", "bisection"])
def test_column_pairs_cover_every_point_within_reach(d, split, dtype, slabs, monkeypatch):
    # each query's candidates hold every buffer point within reach, for any column split, in
    # either dtype, for queries near the buffer and far outside its box (clamped columns)
    if slabs == "bisection":
        monkeypatch.setattr(grid_module, "_COLUMNS_PER_POINT", -1)
    buf = _cloud(d, "clusters").to(dtype)
    q = _queries(buf)[::3]
    reach = 0.2
    cols = Columns(buf, reach, split=split)
    assert (cols.start is None) == (slabs == "bisection")
    within = torch.cdist(q.double(), cols.points.double()) <= reach  # (M, N), sorted buffer order
    covered = torch.zeros_like(within)
    pairs = 0
    for qi, bi in cols.pairs(q):
        covered[qi, bi] = True
        pairs += qi.numel()
    assert bool(within.any())
    assert not bool((within & ~covered).any())
    assert pairs < 0.05 * within.numel()  # and it is a pruning, not a scan


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("per_point", [False, True], ids=["fixed-scale", "per-point-scale"])
@pytest.mark.parametrize("slabs", ["table", "bisection"])
def test_scaled_nearest_equals_a_full_scan(d, per_point, slabs, monkeypatch):
    if slabs == "bisection":  # the column index's path for far more columns than points
        monkeypatch.setattr(grid_module, "_COLUMNS_PER_POINT", -1)
    buf = _cloud(d, "clusters")
    g = torch.Generator().manual_seed(3)
    scale = 0.02 + 0.1 * torch.rand(buf.shape[0], generator=g, dtype=torch.float64) if per_point else 0.05
    q = _queries(buf)  # near the buffer and far from it (those take the scan)
    dist = torch.cdist(q, buf) / scale
    low = dist.min(dim=1)
    value, index = ScaledNearest(buf, scale)(q)
    assert torch.allclose(value, low.values, rtol=1e-9, atol=1e-12)
    assert torch.allclose(dist.gather(1, index[:, None])[:, 0], low.values, rtol=1e-9, atol=1e-12)  # an argmin
    assert bool((low.values > 1).any()) and bool((low.values < 1).any())


@pytest.mark.parametrize("maps", ["random", "about-an-axis", "one"])
@pytest.mark.parametrize("d", [2, 3])
def test_the_images_of_many_maps_are_classified_as_the_points_themselves(d, maps):
    # random maps; rotations about a coordinate axis (3-D: a coordinate every map keeps, computed
    # once per point); a single map
    buf = _cloud(d, "uniform")
    grid = BallGrid(buf, 0.1)
    g = torch.Generator().manual_seed(4)
    mats = torch.linalg.qr(torch.randn(40, d, d, generator=g, dtype=torch.float64))[0] * 1.5  # some images leave the grid
    if maps == "about-an-axis":
        angles = torch.rand(40, generator=g, dtype=torch.float64) * 6.3
        mats = (rotation_2d(angles, dtype=torch.float64) if d == 2 else
                rotation_3d(torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64).expand(40, 3), angles)) * 1.2
    elif maps == "one":
        mats = mats[:1]
    points = _queries(buf)[::7]
    images = torch.einsum("kij,tj->tki", mats, points)
    state = grid.classify_images(mats, points)
    assert state.shape == (points.shape[0], mats.shape[0])
    assert torch.equal(state, grid.classify(images))
    assert torch.equal(grid.classify_planes(images.unbind(-1)), state)
    into = torch.full_like(state, 7)
    assert grid.classify_images(mats, points, into=into).data_ptr() == into.data_ptr()
    assert torch.equal(into, state)
    assert bool((state == MISS).any()) and bool((state == HIT).any())


@pytest.mark.parametrize("size", [300, 1 << 16, 5 << 16, 1 << 31])
def test_sort_ids_is_a_sort(size):
    # one radix pass below 2^16, two (low digit, then high) up to 2^32
    g = torch.Generator().manual_seed(7)
    ids = torch.randint(0, size, (5000,), generator=g)
    ids[:50] = size - 1  # the largest id, and many ties
    order = sort_ids(ids, size)
    assert torch.equal(ids[order], torch.sort(ids).values)
    assert torch.equal(torch.sort(order).values, torch.arange(ids.numel()))  # a permutation


def test_sort_keys_is_a_sort():
    g = torch.Generator().manual_seed(5)
    keys = torch.randint(0, 50, (3000,), generator=g).double()  # many ties
    values, order = sort_keys(keys)
    assert torch.equal(values, torch.sort(keys).values)
    assert torch.equal(keys[order], values)
    assert torch.equal(torch.sort(order).values, torch.arange(3000))


@pytest.mark.parametrize("budget", [1 << 22, 50], ids=["one-chunk", "many-chunks"])
def test_segment_pairs_from_scratch_equal_the_fresh_ones(budget):
    g = torch.Generator().manual_seed(6)
    lengths = torch.randint(0, 6, (400,), generator=g)
    lengths[:3] = 0  # empty segments at the start, inside and at the end
    lengths[200:205] = 0
    lengths[-4:] = 0
    lo = torch.randint(0, 1000, (400,), generator=g)
    owner = torch.randint(0, 90, (400,), generator=g)
    fresh = [(q.clone(), b.clone()) for q, b in segment_pairs(owner, lo, lengths, budget)]
    reused = [(q.clone(), b.clone()) for q, b in segment_pairs(owner, lo, lengths, budget, reuse=True)]
    assert len(fresh) == len(reused) == (1 if budget > 1000 else len(fresh))
    assert len(fresh) > (0 if budget > 1000 else 10)
    for (q1, b1), (q2, b2) in zip(fresh, reused):
        assert torch.equal(q1, q2) and torch.equal(b1, b2)
    brute = torch.cat([torch.stack([torch.full((int(n),), int(o)), torch.arange(int(s), int(s + n))])
                       for o, s, n in zip(owner, lo, lengths)], 1)
    assert torch.equal(torch.cat([torch.stack(p) for p in reused], 1), brute)


def test_scratch_buffers_are_reused_per_thread_and_large_ones_are_not_kept():
    import threading

    from torchsym.discovery import scratch

    a = scratch.scratch("test buffer", 1000, torch.float32, "cpu")
    b = scratch.scratch("test buffer", 800, torch.float32, "cpu")
    assert b.data_ptr() == a.data_ptr()  # the same memory, asked again
    other = []
    t = threading.Thread(target=lambda: other.append(scratch.scratch("test buffer", 1000, torch.float32, "cpu")))
    t.start()
    t.join()
    assert other[0].data_ptr() != a.data_ptr()  # another thread's own
    big = scratch.scratch("test big", scratch.KEEP_BYTES // 4 + 1, torch.float32, "cpu")
    assert big.numel() == scratch.KEEP_BYTES // 4 + 1 and ("test big", torch.float32) not in scratch._kept()
    assert torch.equal(scratch.ones(5, torch.int32, "cpu"), torch.ones(5, dtype=torch.int32))
    assert torch.equal(scratch.arange(70, "cpu"), torch.arange(70))
    assert scratch.held_bytes() >= 4000
    scratch.release()
    assert scratch.held_bytes() == 0
    assert scratch.scratch("test buffer", 10, torch.float32, "cpu").data_ptr() != a.data_ptr()  # not the dropped one


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("sides", ["symmetric", "lopsided"])
def test_lattice_min_equals_brute_force_over_the_offsets(d, sides):
    # the flattened passes read across row ends: exact while the outer layers hold `far`
    g = torch.Generator().manual_seed(6)
    reach, far = 3, 30
    inner = (9, 7, 8)[:d]
    f = torch.full([n + 2 * reach for n in inner], far, dtype=torch.uint8)
    core = f[tuple(slice(reach, reach + n) for n in inner)]
    core.copy_(torch.where(torch.rand(inner, generator=g) < 0.15, 0, far).to(torch.uint8))
    weights = {k: (abs(k) + 1) ** 2 for k in range(-reach, reach + 1) if (abs(k) + 1) ** 2 <= 12}
    if sides == "lopsided":  # offsets -k and +k weighing differently, or only one of them
        weights = {k: w + (k > 0) for k, w in weights.items() if k >= -1}
    got = grid_module._lattice_min(f, weights, far)
    best = torch.full(f.shape, far, dtype=torch.int64)
    ranges = [range(-reach, reach + 1)] * d
    for offset in itertools.product(*ranges):
        if any(o not in weights for o in offset):
            continue
        cost = sum(weights[o] for o in offset)
        shifted = torch.full(f.shape, 10 * far, dtype=torch.int64)  # beyond the lattice: out of reach
        src = tuple(slice(max(o, 0), n + min(o, 0)) for o, n in zip(offset, f.shape))
        dst = tuple(slice(max(-o, 0), n + min(-o, 0)) for o, n in zip(offset, f.shape))
        shifted[dst] = f[src].long()
        best = torch.minimum(best, shifted + cost)
    assert torch.equal(got.long(), best.clamp_max(far))
    assert bool((got < far).any()) and bool((got == far).any())
