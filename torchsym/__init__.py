"""torchsym: discover the symmetries of an environment and turn them into equivariant networks.

The path: ``report = torchsym.discover(points)`` finds the rotations and reflections that map a
buffer of end-effector positions into itself; ``report.group`` is the exact matrix group they
generate, with the representations that equivariant layers are built from.
"""

from .discovery import (Candidate, InconclusiveWarning, OnlineDiscovery, OnlineReport, SymmetryReport, discover,
                        discover_envs, soft_confidence)
from .envs.verify import DynamicsReport, verify
from .groups import Group
from .nn import EquivariantLinear, EquivariantMLP, check_equivariance

# torchsym.envs imports gymnasium / mujoco lazily, inside the functions that need them

__version__ = "0.1.0"

__all__ = [
    "discover",
    "discover_envs",
    "OnlineDiscovery",
    "OnlineReport",
    "soft_confidence",
    "verify",
    "DynamicsReport",
    "SymmetryReport",
    "InconclusiveWarning",
    "Candidate",
    "Group",
    "EquivariantLinear",
    "EquivariantMLP",
    "check_equivariance",
    "__version__",
]
