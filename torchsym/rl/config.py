"""The hyper-parameters every agent has; :class:`~torchsym.rl.SACConfig` and
:class:`~torchsym.rl.DQNConfig` add their own."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torchsym.models import check_width_rule

__all__ = ["AgentConfig", "int_at_least"]


def int_at_least(value, name: str, low: int) -> int:
    """``value`` as an int, or a ``ValueError`` naming ``name`` unless it is an int ``>= low``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
    return int(value)


@dataclass
class AgentConfig:
    """Hyper-parameters shared by every agent and variant.

    Attributes:
        hidden: hidden widths of every network (rounded up to multiples of ``|G|``).
        lr: Adam learning rate.
        gamma: discount.
        batch_size: transitions per update.
        buffer_size: replay capacity.
        learning_starts: uniformly random actions (and no updates) for this many steps.
        updates_per_step: gradient updates per environment step after ``learning_starts``.
        equivariant_width: ``"same"`` (the equivariant networks get these widths, so about
            ``1/|G|`` of plain's hidden-layer parameters) or ``"matched"`` (widths times
            ``sqrt(|G|)``: about plain's parameter count, at more arithmetic per step). Plain and
            augmenting agents ignore it.
    """

    hidden: tuple[int, ...] = (128, 128)
    lr: float = 1e-3
    gamma: float = 0.99
    batch_size: int = 256
    buffer_size: int = 200_000
    learning_starts: int = 1000
    updates_per_step: int = 1
    equivariant_width: str = "same"

    def check(self) -> AgentConfig:
        """``ValueError`` naming the first field out of range; ``hidden`` becomes a tuple of ints."""
        for name in ("batch_size", "buffer_size", "updates_per_step"):
            int_at_least(getattr(self, name), name, 1)
        int_at_least(self.learning_starts, "learning_starts", 0)
        if not (isinstance(self.lr, (int, float)) and self.lr > 0):
            raise ValueError(f"lr must be a number > 0, got {self.lr!r}")
        if not (isinstance(self.gamma, (int, float)) and 0 <= self.gamma <= 1):
            raise ValueError(f"gamma must be a number in [0, 1], got {self.gamma!r}")
        if not isinstance(self.hidden, (tuple, list)) or not self.hidden:
            raise ValueError(f"hidden must be a non-empty tuple of widths, got {self.hidden!r}")
        self.hidden = tuple(int_at_least(w, "hidden width", 1) for w in self.hidden)
        check_width_rule(self.equivariant_width)
        return self
