"""End-effector abstractions: what point of an environment's state the buffer records.

The discovery works on Cartesian points (Sec. III-A of the paper), so each environment needs a
small object that turns its state into one point, found by env id in a registry.

The protocol (one, for built-ins and users alike) is :class:`Effector`:

* ``reset(env, obs)`` is called after every ``env.reset()``, with the reset observation; an
  effector that measures relative to the episode's start stores what it needs here;
* ``point(env, obs)`` returns the point, shape ``(d,)``, for the current state (called after the
  reset too, so the reset point is recorded).

``env`` is the (wrapped) gymnasium env; reach the simulator through ``env.unwrapped``. A plain
function ``f(env, obs) -> point`` is accepted as shorthand for an effector whose ``reset`` does
nothing. Each (sub-)environment gets its own deep copy of the registered object, so state kept in
``reset`` never leaks between parallel environments.

Example:
    >>> import numpy as np
    >>> from torchsym.envs import register_effector
    >>> class HopperFoot:
    ...     '''The foot's (x, z) relative to where the episode started.'''
    ...     def reset(self, env, obs):
    ...         self.start = env.unwrapped.data.body("foot").xpos[[0, 2]].copy()
    ...     def point(self, env, obs):
    ...         return env.unwrapped.data.body("foot").xpos[[0, 2]] - self.start
    >>> register_effector("Hopper-v5", HopperFoot())
    >>> register_effector("Swimmer-v5", lambda env, obs: env.unwrapped.data.qpos[:2])  # copied per step
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "Effector",
    "FunctionEffector",
    "InvertedPendulumEffector",
    "CartPoleEffector",
    "DoublePendulumTip",
    "ReacherFingertip",
    "FetchGripperFromReset",
    "register_effector",
    "get_effector",
    "registered_effectors",
]


@runtime_checkable
class Effector(Protocol):
    """Turns an environment's state into one end-effector point of shape ``(d,)``."""

    def reset(self, env, obs) -> None:
        """Called after each ``env.reset()`` with the reset observation."""

    def point(self, env, obs) -> np.ndarray:
        """The point, shape ``(d,)``, for the env's current state."""


class FunctionEffector:
    """A stateless effector from a function ``f(env, obs) -> point``."""

    def __init__(self, fn: Callable[[Any, Any], Any]):
        self.fn = fn

    def reset(self, env, obs) -> None:
        pass

    def point(self, env, obs) -> np.ndarray:
        return np.asarray(self.fn(env, obs), dtype=np.float64).reshape(-1)

    def __repr__(self) -> str:
        return f"FunctionEffector({getattr(self.fn, '__name__', self.fn)!r})"


class InvertedPendulumEffector:
    """InvertedPendulum-v5: ``(x, cos theta)`` with the cart position ``x = qpos[0]`` (joint
    ``slider``) and the pole angle ``theta = qpos[1]`` (joint ``hinge``). Episodes end when
    ``|theta|`` passes 0.2 rad, so ``cos theta`` stays in ``[0.98, 1]``."""

    dim = 2

    def reset(self, env, obs) -> None:
        pass

    def point(self, env, obs) -> np.ndarray:
        qpos = env.unwrapped.data.qpos
        return np.array([qpos[0], np.cos(qpos[1])], dtype=np.float64)


class DoublePendulumTip:
    """InvertedDoublePendulum-v5: the ``(x, z)`` of the tip of the second pole (the site
    ``tip``); the cart slides along x and both hinges turn about y, so the tip moves in the
    xz plane."""

    dim = 2

    def reset(self, env, obs) -> None:
        pass

    def point(self, env, obs) -> np.ndarray:
        return np.array(env.unwrapped.data.site("tip").xpos[[0, 2]], dtype=np.float64)


class CartPoleEffector:
    """CartPole-v1: ``(x, cos theta)`` from the state ``(x, x_dot, theta, theta_dot)``, the same
    workspace as :class:`InvertedPendulumEffector` (cart position, height of the pole's tip)."""

    dim = 2

    def reset(self, env, obs) -> None:
        pass

    def point(self, env, obs) -> np.ndarray:
        state = np.asarray(env.unwrapped.state, dtype=np.float64)
        return np.array([state[0], np.cos(state[2])], dtype=np.float64)


class ReacherFingertip:
    """Reacher-v5: the fingertip's ``(x, y)`` (its z is the constant 0.01). With link lengths
    0.1 and 0.11 it lies in the annulus ``0.01 <= r <= 0.21`` about the arm's base."""

    dim = 2

    def reset(self, env, obs) -> None:
        pass

    def point(self, env, obs) -> np.ndarray:
        return np.array(env.unwrapped.get_body_com("fingertip")[:2], dtype=np.float64)


class FetchGripperFromReset:
    """FetchPush-v4 (gymnasium-robotics): the gripper's xyz (``obs["observation"][:3]``, the
    site ``robot0:grip``) minus its position at the episode's reset, so every episode starts at
    the origin (the paper's Sec. IV-A2)."""

    dim = 3

    def __init__(self):
        self.origin = None

    def reset(self, env, obs) -> None:
        self.origin = np.array(obs["observation"][:3], dtype=np.float64)

    def point(self, env, obs) -> np.ndarray:
        if self.origin is None:
            raise RuntimeError("FetchGripperFromReset.point called before reset")
        return np.asarray(obs["observation"][:3], dtype=np.float64) - self.origin


_REGISTRY: dict[str, Effector] = {}


def _as_effector(fn_or_obj) -> Effector:
    if callable(getattr(fn_or_obj, "reset", None)) and callable(getattr(fn_or_obj, "point", None)):
        return fn_or_obj
    if callable(fn_or_obj):
        return FunctionEffector(fn_or_obj)
    raise TypeError(
        "an effector is an object with reset(env, obs) and point(env, obs) methods, or a "
        f"function f(env, obs) -> point; got {type(fn_or_obj).__name__}"
    )


def register_effector(env_id: str, fn_or_obj, *, overwrite: bool = True) -> None:
    """Register the end-effector abstraction used for ``env_id`` (see the module docstring).

    Args:
        env_id: the gymnasium id, e.g. ``"Reacher-v5"``.
        fn_or_obj: an :class:`Effector` (``reset(env, obs)`` and ``point(env, obs)``) or a
            function ``f(env, obs) -> point``.
        overwrite: if False, registering an id twice raises ``ValueError``.
    """
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_id must be a non-empty string, got {env_id!r}")
    effector = _as_effector(fn_or_obj)
    if not overwrite and env_id in _REGISTRY:
        raise ValueError(f"an effector is already registered for {env_id!r}")
    _REGISTRY[env_id] = effector


def registered_effectors() -> list[str]:
    """The env ids with a registered end-effector abstraction, sorted."""
    return sorted(_REGISTRY)


def get_effector(env_id: str) -> Effector:
    """A fresh copy of the effector registered for ``env_id`` (its own reset state).

    Raises:
        ValueError: no effector is registered for ``env_id`` (the message lists those that are).
    """
    try:
        effector = _REGISTRY[env_id]
    except (KeyError, TypeError):
        raise ValueError(
            f"no end-effector abstraction registered for env id {env_id!r}; registered: "
            f"{', '.join(registered_effectors())}. Add one with "
            "torchsym.envs.register_effector(env_id, fn_or_obj)."
        ) from None
    return copy.deepcopy(effector)


register_effector("InvertedPendulum-v5", InvertedPendulumEffector())
register_effector("CartPole-v1", CartPoleEffector())
register_effector("InvertedDoublePendulum-v5", DoublePendulumTip())
register_effector("Reacher-v5", ReacherFingertip())
register_effector("FetchPush-v4", FetchGripperFromReset())
