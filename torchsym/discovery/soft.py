"""A smooth confidence that autograd can differentiate, and refinement built on it."""

from __future__ import annotations

import torch

from .membership import scaled_nn_distance

__all__ = ["soft_confidence", "refine"]


def _skew(omega: torch.Tensor, dim: int) -> torch.Tensor:
    if dim == 2:
        z = torch.zeros_like(omega[:, 0])
        return torch.stack([torch.stack([z, -omega[:, 0]], -1), torch.stack([omega[:, 0], z], -1)], -2)
    z = torch.zeros_like(omega[:, 0])
    wx, wy, wz = omega.unbind(-1)
    return torch.stack(
        [torch.stack([z, -wz, wy], -1), torch.stack([wz, z, -wx], -1), torch.stack([-wy, wx, z], -1)], -2
    )


def soft_confidence(points, matrices, scale, *, tests=None) -> torch.Tensor:
    """Differentiable confidence of transformations.

    .. math::
        c(g) = \\frac{1}{T} \\sum_{a} \\exp\\Big(-\\tfrac12 \\min_b \\frac{|g a - b|^2}{s_b^2}\\Big)

    the Gaussian-kernel version of the paper's hit count (a hit is ``min_b |g a - b| <= s``). The
    minimum makes it differentiable almost everywhere, through each test's nearest buffer point
    (as in ICP), so a transformation can be optimised by gradient.

    Args:
        points: ``(N, d)`` buffer.
        matrices: ``(K, d, d)`` or ``(d, d)`` transformations (may require grad).
        scale: positive float, or ``(N,)`` per-buffer-point scales.
        tests: ``(T, d)`` test points; default: the buffer itself.

    Returns:
        ``(K,)`` (or scalar for one matrix) confidences in ``(0, 1]``.
    """
    from .._checks import as_points

    buffer = points if isinstance(points, torch.Tensor) and points.dim() == 2 else as_points(points)
    mats = torch.as_tensor(matrices)
    single = mats.dim() == 2
    if single:
        mats = mats[None]
    if mats.dim() != 3 or mats.shape[1:] != (buffer.shape[1], buffer.shape[1]):
        raise ValueError(f"matrices must have shape (K, {buffer.shape[1]}, {buffer.shape[1]}), got {tuple(mats.shape)}")
    if isinstance(scale, torch.Tensor) and scale.dim() == 1:
        if scale.shape[0] != buffer.shape[0] or bool((scale <= 0).any()):
            raise ValueError("scale must be positive, one per buffer point")
    elif float(scale) <= 0:
        raise ValueError(f"scale must be > 0, got {scale!r}")
    tests = buffer if tests is None else tests
    mats = mats.to(buffer.dtype)
    moved = torch.einsum("kij,tj->kti", mats, tests.to(buffer.dtype))
    q = scaled_nn_distance(moved, buffer, scale)
    conf = torch.exp(-0.5 * q * q).mean(dim=1)
    return conf[0] if single else conf


def refine(matrices: torch.Tensor, buffer: torch.Tensor, tests: torch.Tensor, scale, *, steps: int = 25,
           lr: float = 0.01) -> torch.Tensor:
    """Move each matrix to a local maximum of :func:`soft_confidence` (``M = M_0 exp(\\hat\\omega)``).

    The parameterisation keeps every iterate orthogonal with the determinant of ``M_0``.
    """
    if matrices.shape[0] == 0:
        return matrices
    dim = matrices.shape[-1]
    m0 = matrices.detach().to(buffer.dtype)
    omega = torch.zeros(m0.shape[0], 1 if dim == 2 else 3, dtype=buffer.dtype, device=buffer.device,
                        requires_grad=True)
    best = soft_confidence(buffer, m0, scale, tests=tests).detach()
    best_m = m0.clone()
    step = lr
    for _ in range(steps):
        m = m0 @ torch.linalg.matrix_exp(_skew(omega, dim))
        conf = soft_confidence(buffer, m, scale, tests=tests)
        (grad,) = torch.autograd.grad(conf.sum(), omega)
        with torch.no_grad():
            better = conf > best
            best = torch.where(better, conf, best)
            best_m[better] = m[better].detach()
            # normalised ascent with a decaying step: robust to the kernel's scale
            omega += step * grad / grad.norm(dim=1, keepdim=True).clamp_min(1e-12)
        step *= 0.85
    return best_m
