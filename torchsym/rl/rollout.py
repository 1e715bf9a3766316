"""Stepping one gymnasium environment into a replay buffer, and evaluating a policy.

A single environment from ``gymnasium.make`` does not reset itself: :class:`EnvLoop` resets it
when an episode ends (``terminated or truncated``). The transition stored for the last step
holds the true final observation as ``next_obs`` and its own ``terminated`` flag, so a
time-limit truncation is stored with ``terminated=False`` and the next episode starts from the
reset observation, which is never stored as a ``next_obs``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from torchsym.rl.replay import ReplayBuffer

__all__ = ["EnvLoop", "evaluate"]


class EnvLoop:
    """Runs one environment, one transition at a time, into a :class:`ReplayBuffer`.

    Args:
        env: a gymnasium environment (not a vector environment).
        buffer: where transitions go.
        seed: seeds the first ``env.reset`` and ``env.action_space`` (random actions); later
            resets continue the environment's own generator, so a seed fixes every episode.
        on_point: called with ``info["effector_point"]`` after every reset and every step but a
            terminated one, when the env provides it (:func:`torchsym.envs.wrap_effector`).

    Attributes:
        obs: the current observation, ``(d_obs,)``.
        episodes: episodes finished so far.
    """

    def __init__(self, env, buffer: ReplayBuffer, seed: int, on_point: Callable[[np.ndarray], None] | None = None):
        self.env = env
        self.buffer = buffer
        self.on_point = on_point
        self.obs, info = env.reset(seed=int(seed))
        self._point(info)
        env.action_space.seed(int(seed))
        self.episodes = 0
        self._return = 0.0

    def _point(self, info: dict) -> None:
        if self.on_point is not None and "effector_point" in info:
            self.on_point(info["effector_point"])

    def step(self, action) -> float | None:
        """Take ``action``, store the transition; the episode's return if it just ended."""
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        self.buffer.add(self.obs, action, reward, next_obs, terminated)
        if not terminated:  # a terminated state is outside the valid set (as the explorer records)
            self._point(info)
        self._return += float(reward)
        if not (terminated or truncated):
            self.obs = next_obs
            return None
        finished, self._return = self._return, 0.0
        self.episodes += 1
        self.obs, info = self.env.reset()
        self._point(info)
        return finished


def evaluate(env, policy: Callable[[np.ndarray], object], episodes: int, seed: int) -> np.ndarray:
    """Returns of ``episodes`` full episodes of ``policy``, episode ``k`` reset with ``seed + k``.

    The same ``seed`` gives the same start states, so successive evaluations during training
    differ only by the policy.

    Args:
        env: a gymnasium environment kept for evaluation only.
        policy: ``(d_obs,)`` observation -> action, usually deterministic.
        episodes: number of episodes.
        seed: seed of the first episode's reset.

    Returns:
        ``(episodes,)`` float64 undiscounted returns.
    """
    returns = np.zeros(episodes)
    for k in range(episodes):
        obs, _ = env.reset(seed=int(seed) + k)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            returns[k] += float(reward)
            done = terminated or truncated
    return returns
