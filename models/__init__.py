"""Reference RL networks built from torchsym, importable as ``torchsym.models``.

* ``networks.py``: :class:`EquivariantQNetwork` (discrete actions, permuted Q-values),
  :class:`EquivariantCritic` (invariant Q(s, a)), :class:`EquivariantActor` (equivariant mean,
  invariant log-std).
* ``canonical.py``: :class:`CanonicalQNetwork`, :class:`CanonicalCritic`, :class:`CanonicalActor`:
  any plain network made equivariant by a frame (:mod:`torchsym.nn.canonical`), continuous
  groups included.

This folder is mapped to the package ``torchsym.models`` in ``pyproject.toml``.
"""

from torchsym.models.canonical import CanonicalActor, CanonicalCritic, CanonicalQNetwork
from torchsym.models.networks import EquivariantActor, EquivariantCritic, EquivariantQNetwork

__all__ = ["CanonicalActor", "CanonicalCritic", "CanonicalQNetwork", "EquivariantActor", "EquivariantCritic",
           "EquivariantQNetwork"]
