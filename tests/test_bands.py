"""Runs of accepted grid angles on the circle."""

import torch

from torchsym.discovery.bands import band_centres, circular_runs


def _runs_by_hand(m: list[bool]) -> set[tuple[int, int]]:
    n = len(m)
    out = set()
    for i in range(n):
        if m[i] and not m[i - 1]:  # a run starts here (m[-1] is the last entry: the circle)
            length = 0
            while length < n and m[(i + length) % n]:
                length += 1
            out.add((i, length))
    return out


def test_circular_runs_match_a_scan_by_hand_including_runs_across_angle_zero():
    g = torch.Generator().manual_seed(0)
    for trial in range(300):
        n = int(torch.randint(1, 40, (1,), generator=g))
        mask = torch.rand(n, generator=g) < float(torch.rand(1, generator=g))
        runs = circular_runs(mask)
        m = mask.tolist()
        if all(m):
            assert runs == [(0, n)]
            continue
        assert set(runs) == _runs_by_hand(m)
        assert len(runs) == len(set(runs))
        firsts = [(s - m.index(False)) % n for s, _ in runs]  # in order from the first rejected angle
        assert firsts == sorted(firsts)
    wrap = torch.tensor([True, True, False, False, True])
    assert circular_runs(wrap) == [(4, 3)]
    assert circular_runs(torch.zeros(7, dtype=torch.bool)) == []


def test_band_centres_of_a_band_across_angle_zero():
    params = torch.arange(8, dtype=torch.float64) * (2 * torch.pi / 8)
    centres, widths, full = band_centres(torch.tensor([True, False, False, False, False, False, True, True]), params)
    assert not full and len(centres) == 1
    assert abs(centres[0] - 7 * 2 * torch.pi / 8) < 1e-12  # the middle of angles 6, 7, 0
    assert abs(widths[0] - 3 * 2 * torch.pi / 8) < 1e-12
    assert band_centres(torch.ones(8, dtype=torch.bool), params)[2]
