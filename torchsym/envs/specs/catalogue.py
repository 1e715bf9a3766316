"""The registry of specs and the built-in ones: CartPole, InvertedPendulum, Reacher, FetchPush."""

from __future__ import annotations

from collections.abc import Callable

import torch

from torchsym.envs.specs.kinds import angle, component, pseudo_scalar, pseudo_vector, scalar, vector
from torchsym.envs.specs.spec import EnvSymmetrySpec, Field, make_field
from torchsym.groups.group import Group

__all__ = ["get_spec", "register_spec", "registered_specs"]

_DTYPE = torch.float64

_REGISTRY: dict[str, Callable[[], EnvSymmetrySpec] | EnvSymmetrySpec] = {}


def register_spec(env_id: str, spec) -> None:
    """Register ``spec`` (an :class:`EnvSymmetrySpec`, or a zero-argument factory) for ``env_id``."""
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a non-empty str, got {env_id!r}")
    if not (isinstance(spec, EnvSymmetrySpec) or callable(spec)):
        raise TypeError(f"spec must be an EnvSymmetrySpec or a factory, got {type(spec).__name__}")
    _REGISTRY[env_id] = spec


def registered_specs() -> list[str]:
    """The env ids with a registered spec."""
    return sorted(_REGISTRY)


def get_spec(env_id: str) -> EnvSymmetrySpec:
    """The symmetry spec registered for ``env_id`` (``ValueError`` listing the known ids)."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a str, got {type(env_id).__name__}")
    if env_id not in _REGISTRY:
        raise ValueError(f"no symmetry spec for env_id {env_id!r}; known: {registered_specs()}; "
                         "register one with torchsym.envs.register_spec")
    spec = _REGISTRY[env_id]
    if not isinstance(spec, EnvSymmetrySpec):
        spec = spec()
        if not isinstance(spec, EnvSymmetrySpec):
            raise TypeError(f"the spec factory for {env_id!r} returned {type(spec).__name__}")
        _REGISTRY[env_id] = spec
    return spec


def _mirror_x() -> Group:
    return Group.from_matrices(torch.tensor([[[-1.0, 0.0], [0.0, 1.0]]], dtype=_DTYPE))


def _cart_pole_fields() -> tuple[Field, ...]:
    """(cart x, pole angle, cart velocity, pole angular velocity) as in InvertedPendulum's obs."""
    return (
        make_field("cart x", 0, component(0), 2),
        make_field("pole angle", 1, pseudo_scalar(), 2),
        make_field("cart velocity", 2, component(0), 2),
        make_field("pole angular velocity", 3, pseudo_scalar(), 2),
    )


def _cartpole() -> EnvSymmetrySpec:
    # CartPole's state is (x, x_dot, theta, theta_dot): the same kinds in another order.
    fields = (
        make_field("cart x", 0, component(0), 2),
        make_field("cart velocity", 1, component(0), 2),
        make_field("pole angle", 2, pseudo_scalar(), 2),
        make_field("pole angular velocity", 3, pseudo_scalar(), 2),
    )
    return EnvSymmetrySpec(
        "CartPole-v1", 2, fields, 4, act_size=2,
        action_permutation=lambda g: [0, 1] if g[0, 0] > 0 else [1, 0],
        state_fields=fields, state_size=4, default_group_fn=_mirror_x, frame=("pole angle",),
        notes="workspace (cart x, cos pole angle) as for InvertedPendulum; push left <-> right",
    )


def _inverted_pendulum() -> EnvSymmetrySpec:
    fields = _cart_pole_fields()
    return EnvSymmetrySpec(
        "InvertedPendulum-v5", 2, fields, 4, act_size=1,
        act_fields=(make_field("slider force", 0, component(0), 2),),
        state_fields=fields, state_size=4, default_group_fn=_mirror_x, frame=("pole angle",),
        notes="the pole is modelled tilted by ~1.7 mrad (fromto 0 0 0 0.001 0 0.6): the mirror "
              "is approximate",
    )


def _reacher() -> EnvSymmetrySpec:
    obs = (
        make_field("link 0 direction (cos q0, sin q0)", 0, vector(), 2, at=(0, 2)),
        make_field("cos q1", 1, scalar(), 2),
        make_field("sin q1", 3, pseudo_scalar(), 2),
        make_field("target xy", 4, vector(), 2, positional=True),
        make_field("joint velocities", 6, pseudo_scalar(2), 2),
        make_field("fingertip - target", 8, vector(), 2),
    )
    state = (  # qpos (q0, q1, target x, target y), qvel (w0, w1, target vx, vy)
        make_field("q0", 0, angle(), 2),
        make_field("q1", 1, pseudo_scalar(), 2),
        make_field("target xy", 2, vector(), 2),
        make_field("joint velocities", 4, pseudo_scalar(2), 2),
        make_field("target velocity", 6, vector(), 2),
    )
    return EnvSymmetrySpec(
        "Reacher-v5", 2, obs, 10, act_size=2,
        act_fields=(make_field("joint torques", 0, pseudo_scalar(2), 2),),
        state_fields=state, state_size=8,
        default_group_fn=lambda: Group.o2().discretize(8),
        frame=("link 0 direction (cos q0, sin q0)", "target xy"), frame_group_fn=Group.o2,
        notes="the arm's base is the workspace origin; O(2) is exact, D8 is its discretisation",
    )


def _fetch_push() -> EnvSymmetrySpec:
    # FlattenObservation orders a Dict's keys alphabetically: achieved_goal, desired_goal, observation
    o = 6
    obs = (
        make_field("achieved goal", 0, vector(), 3, positional=True),
        make_field("desired goal", 3, vector(), 3, positional=True),
        make_field("gripper position", o + 0, vector(), 3, positional=True),
        make_field("object position", o + 3, vector(), 3, positional=True),
        make_field("object - gripper", o + 6, vector(), 3),
        make_field("finger positions", o + 9, scalar(2), 3),
        make_field("object rotation (euler)", o + 11, pseudo_vector(), 3),
        make_field("object linear velocity", o + 14, vector(), 3),
        make_field("object angular velocity", o + 17, pseudo_vector(), 3),
        make_field("gripper linear velocity", o + 20, vector(), 3),
        make_field("finger velocities", o + 23, scalar(2), 3),
    )
    act = (make_field("gripper displacement", 0, vector(), 3), make_field("finger command", 3, scalar(), 3))

    def origin(env):
        return env.unwrapped.initial_gripper_xpos

    mirror_y = torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=_DTYPE))[None]
    return EnvSymmetrySpec(
        "FetchPush-v4", 3, obs, 31, act_size=4, act_fields=act, origin=origin,
        default_group_fn=lambda: Group.from_matrices(mirror_y), flatten=True,
        notes="positions relative to the gripper's reset position; euler angles as a "
              "pseudo-vector are exact for coordinate mirrors only; the two fingers are treated "
              "as equal (scalars)",
        no_state_reason="the arm's joint posture has no mirror image about the gripper's reset "
                        "plane (the robot's base is off that plane), so g.s cannot be set",
    )


for _id, _factory in {
    "CartPole-v1": _cartpole,
    "InvertedPendulum-v5": _inverted_pendulum,
    "Reacher-v5": _reacher,
    "FetchPush-v4": _fetch_push,
}.items():
    register_spec(_id, _factory)
