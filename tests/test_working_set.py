"""The calibrated test's working set: distinct rows found as torch.unique finds them, and a cap
past which the test runs on a seeded uniform subset that gives the full buffer's group."""

import warnings

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.working import distinct_rows, working_set


@pytest.mark.parametrize("d", [1, 2, 3])
def test_distinct_rows_are_the_first_occurrences_that_unique_finds(d):
    g = torch.Generator().manual_seed(int(torch.randint(1000, (1,))))
    base = torch.randn(300, d, generator=g, dtype=torch.float64)
    base[::7] = torch.randint(-2, 3, (base[::7].shape[0], d), generator=g).double()  # exact small values repeat
    rows = base[torch.randint(300, (900,), generator=g)]
    keep = distinct_rows(rows)
    assert keep.shape[0] == torch.unique(rows, dim=0).shape[0]
    assert torch.equal(keep, keep.sort().values)  # buffer order
    seen = {}
    for i, r in enumerate(map(tuple, rows.tolist())):
        seen.setdefault(r, i)
    assert keep.tolist() == sorted(seen.values())


def test_signed_zeros_are_one_row_and_float32_works():
    rows = torch.tensor([[0.0, 1.0], [-0.0, 1.0], [1.0, -0.0], [1.0, 0.0], [0.5, 0.5]], dtype=torch.float32)
    assert distinct_rows(rows).tolist() == [0, 2, 4]


def test_the_cap_draws_a_seeded_subset_in_buffer_order():
    x = torch.randn(5000, 2, dtype=torch.float64)
    a, n = working_set(x, 1000, torch.Generator().manual_seed(1))
    b, _ = working_set(x, 1000, torch.Generator().manual_seed(1))
    c, _ = working_set(x, 1000, torch.Generator().manual_seed(2))
    assert n == 5000 and a.shape == (1000, 2) and torch.equal(a, b) and not torch.equal(a, c)
    index = {tuple(r): i for i, r in enumerate(x.tolist())}
    rows = [index[tuple(r)] for r in a.tolist()]
    assert rows == sorted(rows)
    same, _ = working_set(x, None, torch.Generator())
    assert torch.equal(same, x)


# the elements agree within the precision targets of the frame fit (0.1 deg in 2-D, 0.3 deg in 3-D,
# as matrix entries): two estimates from 6000 and 12 000 points differ by their errors
@pytest.mark.parametrize("name, atol", [("square", 1.7e-3), ("box", 5.2e-3)])
def test_a_capped_buffer_gives_the_group_of_the_whole_one(name, atol):
    seed = int(torch.randint(10_000, (1,)))
    x = demo_points(name, 12_000, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = torchsym.discover(x, seed=seed, max_points=None)
        capped = torchsym.discover(x, seed=seed, max_points=6000)
    assert capped.params["working_points"] == 6000 and whole.params["working_points"] == 12_000
    assert capped.params["distinct_points"] == whole.params["distinct_points"] == 12_000
    assert "(12000 distinct; tested on a uniform 6000 of them)" in str(capped)
    assert "tested on a uniform" not in str(whole)
    assert capped.group.name == whole.group.name, seed
    assert all(capped.group.contains(m, atol=atol) for m in whole.group.elements), seed


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(max_points=3), ValueError, "max_points must be >= 4"),
    (dict(max_points=1.5), TypeError, "max_points must be an integer"),
    (dict(max_points=100, method="paper"), ValueError, "max_points applies to method='calibrated'"),
    (dict(max_points=100, online=True), ValueError, "max_points applies to method='calibrated'"),
])
def test_bad_max_points_is_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        torchsym.discover(torch.randn(50, 2), **kwargs)
