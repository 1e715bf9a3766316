"""Exact matrix groups in O(2) / O(3) and their representations.

* :class:`Group` (``group.py``): finite groups as explicit element tensors, continuous groups as
  rotations about an axis times coset representatives; snapping and closure of approximate
  matrices with :meth:`Group.from_matrices`.
* ``naming.py``: Schoenflies and planar names (:func:`schoenflies_name`, :func:`planar_name`).
* ``representations.py``: :class:`Representation` and its constructors (``standard``,
  ``trivial``, ``det``, ``regular``, ``permutation``, ``direct_sum``, ``tensor_product``,
  ``from_callable``), used as ``from torchsym.groups import representations as reps``.
"""

from torchsym.groups import representations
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
]
