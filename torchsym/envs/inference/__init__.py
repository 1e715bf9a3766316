"""Infer an environment's symmetry spec from its simulator (:func:`infer_spec`).

``model.py`` reads the state map of a world isometry off a MuJoCo model's kinematic tree;
``arrays.py`` searches one for an env whose state is a plain array; ``fit.py`` fits the
observation map; ``api.py`` runs the candidates, checks them on the simulator and builds the
:class:`~torchsym.envs.specs.EnvSymmetrySpec`.
"""

from .api import ElementInference, SpecInference, infer_spec
from .model import NoStateMap, StateMap, state_map

__all__ = ["ElementInference", "NoStateMap", "SpecInference", "StateMap", "infer_spec", "state_map"]
