"""Validation at the public boundary: clear errors before any tensor work."""

from __future__ import annotations

import math
import numbers

import numpy as np
import torch

__all__ = ["as_points", "check_positive", "check_unit_interval", "check_int", "resolve_device"]


def resolve_device(device, fallback: torch.device | None = None) -> torch.device:
    if device is None:
        return fallback if fallback is not None else torch.device("cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"device must be a torch device or its name, got {device!r}") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={device!r}: this torch build or machine has no CUDA device")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ValueError(f"device={device!r}: only {torch.cuda.device_count()} CUDA device(s) here")
    if dev.type == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"device={device!r}: MPS is not available here")
    return dev


def as_points(points, *, name: str = "points", device=None, min_points: int = 4) -> torch.Tensor:
    """Return ``points`` as a floating ``(N, d)`` tensor with ``d`` in {2, 3}, on ``device``.

    Accepts a torch tensor, a numpy array or a nested sequence. Integer data is converted to the
    default float dtype; float16/bfloat16 are promoted to float32 (the distance arithmetic needs
    it); float32/float64 are kept.
    """
    if isinstance(points, torch.Tensor):
        t = points.detach()
        if t.is_complex() or t.dtype == torch.bool:
            raise TypeError(f"{name} must hold real numbers, got dtype {t.dtype}")
    else:
        try:
            arr = np.asarray(points)
        except (ValueError, TypeError) as exc:
            raise TypeError(f"{name} must be an (N, d) array of numbers: {exc}") from exc
        if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number)) or np.iscomplexobj(arr):
            raise TypeError(f"{name} must be an (N, d) array of real numbers, got dtype {arr.dtype}")
        t = torch.from_numpy(np.ascontiguousarray(arr))
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    elif t.dtype in (torch.float16, torch.bfloat16):
        t = t.float()
    if t.dim() != 2:
        raise ValueError(f"{name} must have shape (N, d), got shape {tuple(t.shape)}")
    if t.shape[1] not in (2, 3):
        raise ValueError(f"{name} must have d = 2 or 3 columns, got d = {t.shape[1]}")
    if t.shape[0] == 0:
        raise ValueError(f"{name} is empty: need at least {min_points} points")
    if t.shape[0] < min_points:
        raise ValueError(f"{name} has {t.shape[0]} points: need at least {min_points}")
    lo, hi = torch.aminmax(t)  # NaN propagates, inf is an extreme: finite iff both are (10x isfinite's speed)
    if not (math.isfinite(float(lo)) and math.isfinite(float(hi))):
        bad = int((~torch.isfinite(t)).any(dim=1).sum())
        raise ValueError(f"{name} contains NaN or inf in {bad} row(s)")
    dev = resolve_device(device, t.device)
    return t.to(dev)


def check_positive(value, name: str, *, allow_none: bool = True):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


def check_unit_interval(value, name: str, *, allow_none: bool = True):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if not (0.0 <= value <= 1.0):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return float(value)


def check_int(value, name: str, *, minimum: int = 1, allow_none: bool = True):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)
