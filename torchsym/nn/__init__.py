"""Equivariant layers built from the groups and representations of :mod:`torchsym.groups`.

* ``basis.py``: :func:`equivariant_basis` (orthonormal basis of the maps commuting with the
  group), :func:`invariant_basis`, :func:`equivariant_basis_blocks` (copies of one block), an
  in-memory cache (:func:`clear_basis_cache`).
* ``spectral.py``: the isotypic basis of an orthogonal representation and the per-component
  form of a layer between copies of it (what ``algorithm="spectral"`` computes).
* ``linear.py``: :class:`EquivariantLinear`, exportable to ``nn.Linear``.
* ``mlp.py``: :class:`EquivariantMLP`, regular-representation hidden channels.
* ``checks.py``: :func:`check_equivariance`, the public test helper.
* ``frames.py``: canonicalising frames (:class:`PlanarFrame` for SO(2) / O(2), :class:`FiniteFrame`):
  equivariance by canonicalising the input of a plain network instead of sharing weights.
"""

from torchsym.nn.basis import (
    clear_basis_cache,
    equivariant_basis,
    equivariant_basis_blocks,
    hom_dimension,
    invariant_basis,
)
from torchsym.nn.frames import FiniteFrame, Frame, PlanarFrame
from torchsym.nn.checks import check_equivariance
from torchsym.nn.linear import TORCH_INIT_GAIN, EquivariantLinear
from torchsym.nn.mlp import EquivariantMLP

__all__ = [
    "TORCH_INIT_GAIN",
    "EquivariantLinear",
    "EquivariantMLP",
    "FiniteFrame",
    "Frame",
    "PlanarFrame",
    "check_equivariance",
    "clear_basis_cache",
    "equivariant_basis",
    "equivariant_basis_blocks",
    "hom_dimension",
    "invariant_basis",
]
