"""Exact matrix groups in O(2) / O(3) and their representations.

* :class:`Group` (``group.py``): finite groups as explicit element tensors, continuous groups as
  rotations about an axis times coset representatives. :meth:`Group.from_matrices` validates its
  input (``matrices.py``), snaps approximate matrices onto exact ones (``snapping.py``) and closes
  them under products (``closure.py``).
* ``naming.py``: Schoenflies and planar names (:func:`schoenflies_name`, :func:`planar_name`).
* ``representations.py``: :class:`Representation` and its constructors (``standard``,
  ``trivial``, ``det``, ``regular``, ``permutation``, ``direct_sum``, ``tensor_product``,
  ``from_callable``), used as ``from torchsym.groups import representations as reps``.
* ``escnn_interop.py``: :func:`to_escnn`, the matching escnn group and element map (the optional
  escnn extra).
"""

from torchsym.groups import representations
from torchsym.groups.escnn_interop import to_escnn
from torchsym.groups.group import ContinuousGroupError, Group
from torchsym.groups.naming import continuous_name, planar_name, schoenflies_name
from torchsym.groups.representations import Representation

__all__ = [
    "ContinuousGroupError",
    "Group",
    "Representation",
    "continuous_name",
    "planar_name",
    "representations",
    "schoenflies_name",
    "to_escnn",
]
