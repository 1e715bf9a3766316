"""The CSV learning-curve log of a run, and the figures read off a curve.

The log is written row by row and flushed after each row, so an interrupted run leaves a
readable file with every evaluation done so far. Columns (:data:`COLUMNS`):

* ``step``: environment steps taken when the row was written;
* ``episode``: training episodes finished;
* ``eval_return``, ``eval_std``: mean and standard deviation of the evaluation returns
  (deterministic policy, separate environment);
* ``train_return``: mean return of the training episodes finished since the previous row
  (empty if none);
* ``wall_time``: seconds since the start of the run; ``steps_per_s``: steps per second since
  the previous row.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from torchsym.rl.config import int_at_least

__all__ = [
    "COLUMNS",
    "CsvLog",
    "area_under_curve",
    "final_return",
    "read_log",
    "steps_to_hold",
    "steps_to_threshold",
]

COLUMNS = ("step", "episode", "eval_return", "eval_std", "train_return", "wall_time", "steps_per_s")


def _format(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class CsvLog:
    """Rows of :data:`COLUMNS`, kept in memory and (if ``path`` is given) appended to a CSV.

    Args:
        path: the CSV file (created with its header), or ``None`` to keep rows in memory only.
    """

    def __init__(self, path: str | Path | None = None):
        self.rows: list[dict] = []
        self._file = None
        if path is not None:
            self._file = open(path, "w", newline="")
            self._writer = csv.writer(self._file)
            self._writer.writerow(COLUMNS)
            self._file.flush()

    def write(self, **row) -> None:
        """Append one row (keyword per column; missing columns are left empty) and flush."""
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise ValueError(f"unknown log columns {sorted(unknown)}; columns are {COLUMNS}")
        self.rows.append({c: row.get(c) for c in COLUMNS})
        if self._file is not None:
            self._writer.writerow([_format(row.get(c)) for c in COLUMNS])
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """A log CSV as ``{column: (E,) float64}`` (empty cells are NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) if r.get(c) else np.nan for r in rows]) for c in COLUMNS}


def _curve(steps, returns):
    steps, returns = np.asarray(steps), np.asarray(returns, dtype=float)
    if steps.ndim != 1 or steps.shape != returns.shape:
        raise ValueError(f"steps and returns must be 1-D of the same length, got shapes "
                         f"{steps.shape} and {returns.shape}")
    return steps, returns


def steps_to_threshold(steps, returns, threshold: float) -> int | None:
    """First ``step`` whose evaluation return reaches ``threshold``; ``None`` if none does.

    One lucky evaluation counts: :func:`steps_to_hold` asks for the threshold to be kept.

    Args:
        steps: ``(E,)`` evaluation steps, increasing.
        returns: ``(E,)`` evaluation returns.
        threshold: the return to reach (``>=``).
    """
    return steps_to_hold(steps, returns, threshold, k=1)


def steps_to_hold(steps, returns, threshold: float, k: int = 3) -> int | None:
    """First ``step`` from which ``k`` consecutive evaluations (it the first) reach
    ``threshold``; ``None`` if no ``k`` do.

    The step reported is where the held stretch starts, so ``k=1`` is
    :func:`steps_to_threshold`. Fewer than ``k`` evaluations at or above the threshold at the
    end of the curve do not count: the curve ends before they are held.

    >>> steps_to_hold([0, 1, 2, 3, 4, 5], [0, 9, 2, 9, 9, 9], 9)
    3
    >>> steps_to_hold([0, 1, 2, 3], [0, 9, 2, 9], 9) is None
    True

    Args:
        steps: ``(E,)`` evaluation steps, increasing.
        returns: ``(E,)`` evaluation returns (NaN never reaches the threshold).
        threshold: the return to reach (``>=``).
        k: how many consecutive evaluations, an int ``>= 1``.
    """
    k = int_at_least(k, "k", 1)
    steps, returns = _curve(steps, returns)
    above = (returns >= threshold).astype(int)
    if above.size < k:
        return None
    held = np.convolve(above, np.ones(k, dtype=int), mode="valid") == k  # windows [i, i + k)
    start = np.nonzero(held)[0]
    return int(steps[start[0]]) if start.size else None


def final_return(returns, last: int = 3) -> float:
    """Mean of the last ``last`` evaluation returns (all of them if the curve is shorter).

    Args:
        returns: ``(E,)`` evaluation returns, ``E >= 1``.
        last: how many evaluations, an int ``>= 1``.
    """
    last = int_at_least(last, "last", 1)
    returns = np.asarray(returns, dtype=float)
    if returns.ndim != 1 or returns.size == 0:
        raise ValueError(f"returns must be a non-empty 1-D curve, got shape {returns.shape}")
    return float(returns[-last:].mean())


def area_under_curve(steps, returns, budget: int) -> float:
    """Mean evaluation return over ``[0, budget]`` steps (trapezoid rule; the curve is held at
    its first value before its first point, at its last value after its last, cut at ``budget``).

    Args:
        steps: ``(E,)`` evaluation steps, increasing, starting at 0.
        returns: ``(E,)`` evaluation returns.
        budget: the step budget, ``> 0``.
    """
    steps, returns = np.asarray(steps, dtype=float), np.asarray(returns, dtype=float)
    if budget <= 0 or steps.size == 0:
        raise ValueError(f"budget must be > 0 and the curve non-empty, got budget={budget!r}")
    grid = np.union1d(steps[steps <= budget], [0.0, budget])
    values = np.interp(grid, steps, returns)  # constant beyond the last point
    area = np.sum((grid[1:] - grid[:-1]) * (values[1:] + values[:-1]) / 2)
    return float(area / budget)
