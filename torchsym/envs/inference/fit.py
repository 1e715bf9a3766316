"""Linear maps fitted to paired samples: the observation map of a known state map.

Given a state map :math:`S` and action map :math:`A` of an element, the observation map is
whatever turns the observation after a step from :math:`s` with :math:`a` into the observation
after the step from :math:`S s` with :math:`A a`. Fitting it from such pairs, rather than from
observations of set states, also covers what an observation reads from the step itself
(Ant's contact forces are computed while stepping).
"""

from __future__ import annotations

import numpy as np

__all__ = ["affine_fit", "common_origin", "clean_matrix"]


def clean_matrix(m: np.ndarray, atol: float = 1e-8) -> np.ndarray:
    """Entries within ``atol`` of 0 or +-1 set to them exactly (least squares leaves 1e-12s)."""
    out = np.array(m, dtype=np.float64)
    for v in (0.0, 1.0, -1.0):
        out[np.abs(out - v) <= atol] = v
    return out


def affine_fit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``y ~ x @ M.T + b``: the map closest to the identity among the best fits.

    Components that never vary leave ``M`` undetermined; the minimum-norm correction ``M - I``
    keeps them where they are, which is what a component that is always 0 (a body that never
    touches anything) needs. Returns ``(M, b, residual)`` with the residual the largest absolute
    error over the samples.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    mx, my = x.mean(0), y.mean(0)
    xc, yc = x - mx, y - my
    delta_t, *_ = np.linalg.lstsq(xc, yc - xc, rcond=1e-10)
    M = clean_matrix(np.eye(x.shape[1]) + delta_t.T)
    b = my - mx @ M.T
    b[np.abs(b) <= 1e-10] = 0.0
    residual = float(np.abs(y - x @ M.T - b).max(initial=0.0))
    return M, b, residual


def common_origin(matrices, offsets) -> tuple[np.ndarray, float]:
    """The point ``o`` with ``M_k o + b_k = o`` for every element (the affine maps of a finite
    group share a fixed point: the mean of the offsets), and the largest violation."""
    offsets = [np.asarray(b, dtype=np.float64) for b in offsets]
    o = np.mean(offsets, 0)
    err = max((float(np.abs(M @ o + b - o).max(initial=0.0)) for M, b in zip(matrices, offsets)), default=0.0)
    return o, err
