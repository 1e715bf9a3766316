"""A public test of equivariance, for any module and any pair of representations."""

from __future__ import annotations

import torch
from torch import nn

from torchsym.groups.group import Group
from torchsym.nn.linear import RepSpec, check_group, parse_fields

__all__ = ["check_equivariance"]


def _act(fields, x: torch.Tensor) -> torch.Tensor:
    """:math:`\\rho(g) x` for every element at once: ``(B, n) -> (|G|, B, n)``."""
    out, at = [], 0
    for f in fields:
        b = f.rep.size
        mats = f.rep.matrices.to(device=x.device, dtype=x.dtype)
        chunk = x[:, at : at + f.size].reshape(x.shape[0], f.mult, b)
        out.append(torch.einsum("gab,nmb->gnma", mats, chunk).reshape(mats.shape[0], x.shape[0], -1))
        at += f.size
    return torch.cat(out, -1)


def check_equivariance(
    module: nn.Module,
    group: Group,
    in_rep: RepSpec,
    out_rep: RepSpec,
    x: torch.Tensor | None = None,
    atol: float | None = None,
) -> float:
    """Largest equivariance error of ``module`` over all group elements.

    .. math:: \\max_{g \\in G,\\, n} \\big| f(\\rho_{in}(g)\\, x_n) - \\rho_{out}(g)\\, f(x_n)
              \\big|_\\infty

    Args:
        module: maps ``(B, in_rep.size)`` to ``(B, out_rep.size)``.
        group: a finite group.
        in_rep: representation (or ``(block, multiplicity)`` pairs, or a list of those, as for
            :class:`~torchsym.nn.EquivariantLinear`) of ``group`` on the input.
        out_rep: the same on the output.
        x: ``(B, in_rep.size)`` inputs; default 64 standard-normal rows (seed 0), on the device
            and in the dtype of the module's first parameter.
        atol: if given, raise ``AssertionError`` when the error exceeds it.

    Returns:
        The error as a float (computed without gradients, in the module's current mode).
    """
    group = check_group(group)
    in_fields = parse_fields(in_rep, group, "in_rep")
    out_fields = parse_fields(out_rep, group, "out_rep")
    n_in = sum(f.size for f in in_fields)
    n_out = sum(f.size for f in out_fields)
    if atol is not None and (isinstance(atol, bool) or not isinstance(atol, (int, float)) or not atol > 0):
        raise ValueError(f"atol must be a number > 0, got {atol!r}")
    ref = next(iter(module.parameters()), None)
    device = ref.device if ref is not None else torch.device("cpu")
    dtype = ref.dtype if ref is not None else torch.float32
    if x is None:
        gen = torch.Generator().manual_seed(0)
        x = torch.randn(64, n_in, generator=gen, dtype=torch.float64).to(device=device, dtype=dtype)
    if x.dim() != 2 or x.shape[1] != n_in:
        raise ValueError(f"x must have shape (B, in_rep.size={n_in}), got {tuple(x.shape)}")
    with torch.no_grad():
        y = module(x)
        if y.dim() != 2 or y.shape != (x.shape[0], n_out):
            raise ValueError(
                f"module output has shape {tuple(y.shape)}, but out_rep.size={n_out} "
                f"needs ({x.shape[0]}, {n_out})"
            )
        gx = _act(in_fields, x)  # (|G|, B, n_in)
        fgx = module(gx.reshape(-1, n_in)).reshape(gx.shape[0], x.shape[0], n_out)
        err = float((fgx - _act(out_fields, y)).abs().max())
    if atol is not None and err > atol:
        raise AssertionError(
            f"module is not equivariant under {group.name}: max error {err:.3g} > atol={atol:g}"
        )
    return err
