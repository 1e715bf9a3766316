"""Environments feed discovery: the exploration actor, end-effector abstractions, the buffer.

``collect("Reacher-v5", 1000)`` runs the paper's exploration actor (Sec. III-A) and returns a
``(1000, 2)`` buffer of fingertip positions, subsampled for wide coverage; pass it to
:func:`torchsym.discover`. :mod:`~torchsym.envs.specs` lifts a discovered workspace group to
each env's observations and actions, :func:`verify` checks it against the dynamics, and
:func:`infer_spec` finds a spec for an env that has none, from its simulator.
gymnasium, mujoco and gymnasium-robotics are imported only when an
environment is made (``pip install 'torchsym[envs]'``).
"""

from .buffer import (
    Coverage,
    coverage,
    coverage_subsample,
    farthest_point_subsample,
    voxel_downsample,
)
from .effectors import (
    CartPoleEffector,
    DoublePendulumTip,
    Effector,
    FetchGripperFromReset,
    FunctionEffector,
    InvertedPendulumEffector,
    ReacherFingertip,
    get_effector,
    register_effector,
    registered_effectors,
)
from .actor import ExplorationActor, make_env, wrap_effector
from .explore import collect
from .inference import SpecInference, infer_spec
from .kinematics import sample_kinematics
from .specs import EnvSymmetrySpec, get_spec, register_spec, registered_specs
from .verify import DynamicsReport, verify

__all__ = [
    "CartPoleEffector",
    "Coverage",
    "DoublePendulumTip",
    "DynamicsReport",
    "Effector",
    "EnvSymmetrySpec",
    "ExplorationActor",
    "FetchGripperFromReset",
    "FunctionEffector",
    "InvertedPendulumEffector",
    "ReacherFingertip",
    "SpecInference",
    "collect",
    "coverage",
    "coverage_subsample",
    "farthest_point_subsample",
    "get_effector",
    "get_spec",
    "infer_spec",
    "make_env",
    "register_effector",
    "register_spec",
    "registered_effectors",
    "registered_specs",
    "sample_kinematics",
    "verify",
    "voxel_downsample",
    "wrap_effector",
]
