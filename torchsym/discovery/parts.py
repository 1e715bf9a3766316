"""The error of a boundary estimate, from its spread over disjoint parts of the buffer at two sizes.

The frame fit (:mod:`.frame`) and the centre (:mod:`.centre`) estimate something from the
buffer's convex hull: extreme-value statistics, whose rate is not ``N^(-1/2)`` and whose bootstrap
is inconsistent. Their error comes from the estimate on *disjoint parts*: the buffer is cut at
random into ``k1`` and into ``k2`` parts, the estimate is made on each part, and the spread of the
parts of one cut is a covariance ``S_m`` at size ``m = N / k``. With ``S_m ~ m^(-2 beta)``, the
ratio of the two traces, ``(k2 / k1)^(2 beta)``, estimates the rate (clipped to ``beta`` in
``[1/2, 1]``) and ``Sigma_N = S_{N/k1} / k1^(2 beta)``. Small parts matter: the parts of one
buffer share its extremes (a gap at a corner is a gap in each half), so their spread misses the
error they have in common.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

__all__ = ["PartsError", "cut", "parts_error"]


@dataclass
class PartsError:
    """``covariance`` (``(r, r)``, ``inf`` when the buffer was too small to cut), the rate ``beta``
    of the error and the degrees of freedom of the spread (0 without an estimate)."""

    covariance: torch.Tensor
    rate: float
    dof: int


def cut(n: int, k: int, blocks: torch.Tensor | None, generator: torch.Generator) -> list[torch.Tensor]:
    """A random cut of ``n`` rows into ``k`` disjoint parts of equal size, or of whole blocks."""
    if blocks is None:
        perm = torch.randperm(n, generator=generator)
        m = n // k
        return [perm[j * m : (j + 1) * m] for j in range(k)]
    ids = torch.randperm(int(blocks.max()) + 1, generator=generator)
    return [torch.isin(blocks, ids[j::k]).nonzero().flatten() for j in range(k)]


def parts_error(n: int, plans, estimate: Callable[[torch.Tensor], torch.Tensor | None], r: int, *,
                generator: torch.Generator, blocks: torch.Tensor | None = None, min_rows: int = 8) -> PartsError:
    """The error of ``estimate`` (rows -> ``(r,)`` or ``None``) on all ``n`` rows.

    ``plans``: candidate ``((k1, partitions1), (k2, partitions2))``, the first whose parts all have
    at least ``min_rows`` rows (and, with ``blocks``, at least two blocks each) is used: the rows
    cut ``partitions`` times into ``k`` parts at each size.
    """
    n_blocks = None if blocks is None else int(blocks.max()) + 1
    plan = next((p for p in plans if all(n // k >= min_rows and (n_blocks is None or n_blocks >= 2 * k)
                                         for k, _ in p)), ())
    spread, total_dof = {}, 0
    for k, partitions in plan:
        sq, dof = torch.zeros(r, r, dtype=torch.float64), 0
        for _ in range(partitions):
            est = [e for e in (estimate(rows) for rows in cut(n, k, blocks, generator)) if e is not None]
            if len(est) > 1:
                e = torch.stack(est).double()
                e = e - e.mean(dim=0)
                sq, dof = sq + e.T @ e, dof + len(est) - 1
        if dof == 0:
            break
        spread[k] = sq / dof
        total_dof += dof
    if len(spread) < 2:
        return PartsError(torch.full((r, r), float("inf"), dtype=torch.float64), float("nan"), 0)
    (k1, small), (k2, large) = sorted(spread.items())  # parts of N / k1 and N / k2 rows
    ratio = float(torch.trace(large) / max(float(torch.trace(small)), 1e-300))
    beta = min(1.0, max(0.5, math.log(max(ratio, 1e-300)) / (2 * math.log(k2 / k1))))
    return PartsError(small / k1 ** (2 * beta), beta, total_dof)
