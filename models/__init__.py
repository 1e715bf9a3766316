"""Every RL network of torchsym, importable as ``torchsym.models``: equivariant, canonical and plain.

* ``networks.py``: :class:`EquivariantQNetwork` (discrete actions, permuted Q-values),
  :class:`EquivariantCritic` (invariant Q(s, a)), :class:`EquivariantActor` (equivariant mean,
  invariant log-std).
* ``canonical.py``: :class:`CanonicalQNetwork`, :class:`CanonicalCritic`, :class:`CanonicalActor`:
  any plain network made equivariant by a frame (:mod:`torchsym.nn.frames`), continuous
  groups included; :func:`frame_for`, the frame of a group on an environment's observation,
  built from its spec.
* ``plain.py``: :class:`PlainActor`, :class:`PlainCritic`, :func:`mlp`: the baselines'
  unconstrained networks, with the same arguments and shapes.
* ``widths.py``: the hidden widths of each variant (:func:`hidden_widths`, :func:`variant_widths`).

This folder is mapped to the package ``torchsym.models`` in ``pyproject.toml``.
"""

from torchsym.models.canonical import CanonicalActor, CanonicalCritic, CanonicalQNetwork, frame_for
from torchsym.models.networks import EquivariantActor, EquivariantCritic, EquivariantQNetwork
from torchsym.models.plain import PlainActor, PlainCritic, mlp
from torchsym.models.widths import WIDTHS, check_width_rule, hidden_widths, variant_widths

__all__ = ["WIDTHS", "CanonicalActor", "CanonicalCritic", "CanonicalQNetwork", "EquivariantActor",
           "EquivariantCritic", "EquivariantQNetwork", "PlainActor", "PlainCritic", "check_width_rule", "frame_for",
           "hidden_widths", "mlp", "variant_widths"]
