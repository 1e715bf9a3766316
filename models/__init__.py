"""Reference RL networks built from torchsym, importable as ``torchsym.models``.

* ``networks.py``: :class:`EquivariantQNetwork` (discrete actions, permuted Q-values),
  :class:`EquivariantCritic` (invariant Q(s, a)), :class:`EquivariantActor` (equivariant mean,
  invariant log-std).

This folder is mapped to the package ``torchsym.models`` in ``pyproject.toml``.
"""

from torchsym.models.networks import EquivariantActor, EquivariantCritic, EquivariantQNetwork

__all__ = ["EquivariantActor", "EquivariantCritic", "EquivariantQNetwork"]
