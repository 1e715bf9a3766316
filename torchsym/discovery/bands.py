"""Accepted grid angles come in bands around true elements: find them on the circle."""

from __future__ import annotations

import math

import torch

__all__ = ["circular_runs", "band_centres"]


def circular_runs(mask: torch.Tensor) -> list[tuple[int, int]]:
    """Maximal runs of ``True`` on a circular mask, as ``(start, length)`` (start may wrap)."""
    m = mask.bool().tolist()  # a few hundred entries: plain Python beats a dozen tensor calls
    n = len(m)
    if not any(m):
        return []
    if all(m):
        return [(0, n)]
    shift = m.index(False)  # start scanning at a False: no run wraps past the scan's end
    runs, start = [], None
    for j in range(1, n + 1):
        i = (shift + j) % n
        if m[i] and start is None:
            start = i
        elif not m[i] and start is not None:
            runs.append((start, (i - start) % n))
            start = None
    return runs


def close_gaps(mask: torch.Tensor, max_gap: int) -> torch.Tensor:
    """Fill runs of rejected angles no longer than ``max_gap`` grid steps (circularly).

    A gap narrower than the grid's resolution (the grid is twice as fine as the narrowest band
    the buffer can resolve) is a statistical dip of one or two angles, not a boundary between
    group elements.
    """
    if max_gap <= 0 or bool(mask.all()) or not bool(mask.any()):
        return mask
    out = mask.clone()
    for start, length in circular_runs(~mask):
        if length <= max_gap:
            idx = (torch.arange(length) + start) % mask.shape[0]
            out[idx] = True
    return out


def band_centres(mask: torch.Tensor, params: torch.Tensor, max_gap: int = 0) -> tuple[list[float], list[float], bool]:
    """Centre angle and width of every band; ``full`` when the whole circle is accepted."""
    n = mask.shape[0]
    runs = circular_runs(close_gaps(mask, max_gap))
    if runs and runs[0][1] == n:
        return [], [], True
    step = 2 * math.pi / n if n else 0.0
    centres, widths = [], []
    for start, length in runs:
        first = float(params[start])
        centres.append((first + step * (length - 1) / 2) % (2 * math.pi))
        widths.append(step * length)
    return centres, widths, False
