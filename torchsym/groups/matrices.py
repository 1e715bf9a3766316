"""The matrix arguments of the group constructors: validated, in float64, made exactly orthogonal.

Every constructor of :class:`~torchsym.groups.Group` passes user input through these checks
first, so a wrong shape, dtype or a non-orthogonal matrix is a ``ValueError`` naming the argument
before any closure runs.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from torchsym.transforms import vec_dot

DTYPE = torch.float64
"""The dtype of every group element (products of many elements stay exact to ~1e-15)."""


def check_dim(dim, name: str = "dim") -> int:
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or int(dim) not in (2, 3):
        raise ValueError(f"{name} must be 2 or 3, got {dim!r}")
    return int(dim)


def check_count(n, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(n).__name__} {n!r}")
    if n < 1:
        raise ValueError(f"{name} must be >= 1, got {n}")
    return int(n)


def check_atol(atol, name: str = "atol") -> float:
    if (
        isinstance(atol, bool)
        or not isinstance(atol, (int, float))
        or not math.isfinite(atol)
        or atol <= 0
    ):
        raise ValueError(f"{name} must be a finite number > 0, got {atol!r}")
    return float(atol)


def to_tensor(x, name: str) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        t = x.detach().cpu()
        if t.is_complex() or t.dtype == torch.bool:
            raise ValueError(f"{name} must hold real numbers, got dtype {t.dtype}")
        return t.to(DTYPE)
    if isinstance(x, (list, tuple)) and x and all(isinstance(v, torch.Tensor) for v in x):
        try:
            return torch.stack([to_tensor(v, name) for v in x])
        except RuntimeError as exc:
            raise ValueError(f"{name} must be a (K, d, d) array of numbers: {exc}") from None
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a (K, d, d) array of numbers: {exc}") from None
    if a.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got dtype {a.dtype}")
    return torch.from_numpy(a.astype(np.float64))


def as_matrices(mats, name: str, dim: int | None = None) -> torch.Tensor:
    """Validate ``mats`` as ``(K, d, d)`` (or one ``(d, d)``) real finite matrices, d in {2, 3}."""
    if isinstance(mats, (list, tuple)) and len(mats) == 0:
        if dim is None:
            raise ValueError(f"{name} is empty: pass dim=2 or dim=3 to say which space")
        return torch.zeros(0, dim, dim, dtype=DTYPE)
    t = to_tensor(mats, name)
    if t.dim() == 2:
        t = t.unsqueeze(0)
    if t.dim() != 3 or t.shape[1] != t.shape[2] or t.shape[1] not in (2, 3):
        raise ValueError(
            f"{name} must have shape (K, d, d) with d in {{2, 3}}, got {tuple(t.shape)}"
        )
    if dim is not None and t.shape[1] != dim:
        raise ValueError(
            f"{name} must hold {dim}x{dim} matrices (dim={dim}), got shape {tuple(t.shape)}"
        )
    bad = ~torch.isfinite(t).flatten(1).all(1)
    if bool(bad.any()):
        raise ValueError(f"{name}[{int(torch.nonzero(bad)[0])}] has non-finite entries")
    return t


def check_orthogonal(m: torch.Tensor, name: str, atol: float) -> float:
    """Raise unless every matrix is orthogonal within ``atol``; the largest defect found."""
    if m.shape[0] == 0:
        return 0.0
    eye = torch.eye(m.shape[-1], dtype=m.dtype)
    err = (m.transpose(1, 2) @ m - eye).abs().amax((1, 2))
    bad = torch.nonzero(err > atol).flatten()
    if bad.numel():
        i = int(bad[0])
        raise ValueError(
            f"{name}[{i}] is not orthogonal: max |M^T M - I| = {float(err[i]):.3g} > atol={atol:g}"
        )
    return float(err.max())


def as_axis(axis, name: str = "axis") -> torch.Tensor:
    if axis is None:
        return torch.tensor([0.0, 0.0, 1.0], dtype=DTYPE)
    v = to_tensor(axis, name).reshape(-1).tolist()  # plain floats: three numbers
    norm = math.sqrt(vec_dot(v, v)) if len(v) == 3 and all(math.isfinite(x) for x in v) else 0.0
    if not norm >= 1e-12:
        raise ValueError(f"{name} must be a non-zero finite 3-vector, got {axis!r}")
    return torch.tensor([x / norm for x in v], dtype=DTYPE)



def orthonormalise(m: torch.Tensor) -> torch.Tensor:
    """Nearest orthogonal matrices (polar factor), ``(K, d, d) -> (K, d, d)``."""
    if m.shape[0] == 0:
        return m
    u, _, vh = torch.linalg.svd(m)
    return u @ vh


def clean(m: torch.Tensor) -> torch.Tensor:
    """Round entries within 1e-12 of 0, +-1/2, +-1 to those values (cosmetic, keeps exactness)."""
    r = torch.round(m * 2) / 2  # the nearest multiple of 1/2: one of those values where |m| <= 1
    return torch.where(((m - r).abs() < 1e-12) & (r.abs() <= 1), r, m)


def clean_value(x: float) -> float:
    """:func:`clean` of one plain float (a few matrices: a tenth of the tensor version's cost)."""
    r = round(x * 2) / 2
    return r if abs(x - r) < 1e-12 and abs(r) <= 1 else x
