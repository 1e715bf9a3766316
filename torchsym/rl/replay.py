"""A uniform replay buffer of preallocated tensors, and the batch it samples.

Only ``terminated`` is stored as the episode end of a transition: a time-limit truncation is not
a terminal state, so the value target keeps bootstrapping through it,

.. math:: y = r + \\gamma\\, (1 - \\mathrm{terminated})\\, V(s').
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

__all__ = ["Batch", "ReplayBuffer"]


class Batch(NamedTuple):
    """A batch of ``B`` transitions.

    Attributes:
        obs: ``(B, d_obs)`` float32.
        action: ``(B, d_act)`` float32 (continuous) or ``(B,)`` int64 (discrete).
        reward: ``(B,)`` float32.
        next_obs: ``(B, d_obs)`` float32, the true next observation (never a reset observation).
        terminated: ``(B,)`` float32, 1 where ``next_obs`` is terminal (not merely truncated).
    """

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return int(value)


class ReplayBuffer:
    """Ring buffer of transitions with uniform sampling from a seeded generator.

    Args:
        capacity: the most transitions kept; the oldest are overwritten first.
        obs_dim: observation size ``d_obs``.
        action_dim: action size ``d_act``, or ``None`` for a discrete action (an index).
        seed: seed of the sampling generator.

    Example:
        >>> buf = ReplayBuffer(100, obs_dim=4, action_dim=None, seed=0)
        >>> buf.add([0.0] * 4, 1, 1.0, [0.1] * 4, terminated=False)
        >>> buf.sample(8).action.shape
        torch.Size([8])
    """

    def __init__(self, capacity: int, obs_dim: int, action_dim: int | None, seed: int = 0):
        self.capacity = _positive_int(capacity, "capacity")
        obs_dim = _positive_int(obs_dim, "obs_dim")
        self.discrete = action_dim is None
        self.obs = torch.zeros(self.capacity, obs_dim)
        self.next_obs = torch.zeros(self.capacity, obs_dim)
        if self.discrete:
            self.action = torch.zeros(self.capacity, dtype=torch.long)
        else:
            self.action = torch.zeros(self.capacity, _positive_int(action_dim, "action_dim"))
        self.reward = torch.zeros(self.capacity)
        self.terminated = torch.zeros(self.capacity)
        self.generator = torch.Generator().manual_seed(int(seed))
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, obs, action, reward: float, next_obs, terminated: bool) -> None:
        """Store one transition (numpy arrays, lists or tensors; copied as float32)."""
        i = self._next
        self.obs[i] = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        self.next_obs[i] = torch.as_tensor(np.asarray(next_obs, dtype=np.float32))
        if self.discrete:
            self.action[i] = int(action)
        else:
            self.action[i] = torch.as_tensor(np.asarray(action, dtype=np.float32))
        self.reward[i] = float(reward)
        self.terminated[i] = float(bool(terminated))
        self._next = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        batch_size = _positive_int(batch_size, "batch_size")
        if self._size == 0:
            raise ValueError("cannot sample from an empty ReplayBuffer: add transitions first")
        idx = torch.randint(0, self._size, (batch_size,), generator=self.generator)
        return Batch(
            self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx],
            self.terminated[idx],
        )
