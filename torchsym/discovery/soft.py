"""A smooth confidence that autograd can differentiate, and refinement built on it."""

from __future__ import annotations

import torch

from .membership import scaled_nn_distance
from .nearest import ScaledNearest

__all__ = ["soft_confidence", "refine", "kernel_weights"]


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
    mats = mats.to(dtype=buffer.dtype, device=buffer.device)
    if isinstance(scale, torch.Tensor):
        scale = scale.to(device=buffer.device)
    moved = torch.einsum("kij,tj->kti", mats, tests.to(dtype=buffer.dtype, device=buffer.device))
    q = scaled_nn_distance(moved, buffer, scale)
    conf = torch.exp(-0.5 * q * q).mean(dim=1)
    return conf[0] if single else conf


def kernel_weights(nearest: ScaledNearest, matrices: torch.Tensor, tests: torch.Tensor):
    """Each test's kernel weight ``exp(-q^2 / 2)`` under each matrix, ``(K, T)``, and the index of
    its nearest buffer point, ``(K, T)``: the terms of :func:`soft_confidence` (its mean over
    the tests), through a prepared :class:`~.nearest.ScaledNearest` (exact, no gradient)."""
    moved = torch.einsum("kij,tj->kti", matrices.to(tests.dtype), tests)
    q, idx = nearest(moved.reshape(-1, moved.shape[-1]))
    return torch.exp(-0.5 * q * q).reshape(moved.shape[:2]), idx.reshape(moved.shape[:2])


def refine(matrices: torch.Tensor, buffer: torch.Tensor, tests: torch.Tensor, scale, *,
           steps: int = 12) -> torch.Tensor:
    r"""Move each matrix to a local maximum of :func:`soft_confidence`.

    The iteration is the majorise-maximise (EM) scheme of the kernel objective, ICP-like: with
    each test's nearest buffer point ``b(a)`` and its kernel weight ``w_a`` held fixed, the
    orthogonal ``M`` (with the determinant of the starting matrix) maximising
    :math:`\sum_a w_a \, b(a)^\top M a` is the weighted Procrustes solution, one SVD of
    :math:`\sum_a w_a \, b(a) a^\top`. Every step stays exactly orthogonal; the iterate with the
    best soft confidence is returned. All matrices are refined in one batched pass.

    Args:
        matrices: ``(K, d, d)`` starting matrices.
        buffer: ``(N, d)`` reference points.
        tests: ``(T, d)`` test points.
        scale: positive float or ``(N,)`` per-buffer-point kernel scale.
        steps: iterations.
    """
    if matrices.shape[0] == 0:
        return matrices
    m = matrices.detach().to(buffer.dtype)
    det0 = torch.linalg.det(m).sign()
    tests = tests.to(buffer.dtype)
    nearest = ScaledNearest(buffer, scale)  # every step asks the same index

    def weights(m):  # each test's kernel weight and nearest point, (K, T) and (K, T, d)
        w, idx = kernel_weights(nearest, m, tests)
        return w, buffer[idx]

    w, b = weights(m)
    best = w.mean(dim=1)  # soft_confidence(buffer, m, scale, tests=tests)
    best_m = m.clone()
    for _ in range(steps):
        cross = torch.einsum("kt,kti,tj->kij", w, b, tests)
        u, _, vh = torch.linalg.svd(cross)
        fix = det0 * torch.linalg.det(u) * torch.linalg.det(vh)
        u = torch.cat([u[..., :-1], u[..., -1:] * fix[:, None, None]], dim=-1)
        m = u @ vh
        w, b = weights(m)
        conf = w.mean(dim=1)
        better = conf > best
        best = torch.where(better, conf, best)
        best_m[better] = m[better]
    return best_m
