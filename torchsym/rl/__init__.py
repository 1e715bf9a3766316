"""Reinforcement learning with the symmetries of an environment: SAC, DQN and a training loop.

``train("InvertedPendulum-v5", "equivariant", steps=20_000)`` trains SAC with equivariant actor
and critics for the group of the environment's spec and returns its learning curve. Each agent
comes in four variants with the same hyper-parameters: ``plain`` networks, ``equivariant``
networks (weight sharing), ``augment`` (plain networks, replay batches mapped by random group
elements) and ``canonical`` (plain networks on observations canonicalised by a frame); the
networks are those of :mod:`torchsym.models`.

* ``replay.py``: :class:`ReplayBuffer` (preallocated tensors, seeded uniform sampling),
  :class:`Batch`.
* ``rollout.py``: :class:`EnvLoop` (one environment into the buffer, resets at episode ends),
  :func:`evaluate`.
* ``augment.py``: :func:`augment_batch`, :class:`Augmenter`.
* ``variants.py``: the agent variants (:data:`VARIANTS`), what every agent sets up alike
  (:class:`~torchsym.rl.variants.AgentBase`) and its networks' input (every
  network, the plain baselines included, lives in :mod:`torchsym.models`).
* ``config.py``: :class:`AgentConfig`, the hyper-parameters every agent has.
* ``sac.py``: :class:`SAC`, :class:`SACConfig`; ``dqn.py``: :class:`DQN`, :class:`DQNConfig`.
* ``log.py``: the flushed CSV log (:class:`CsvLog`, :func:`read_log`) and the figures read off a
  curve: :func:`steps_to_threshold` (first hit), :func:`steps_to_hold` (``k`` evaluations in a
  row), :func:`area_under_curve`, :func:`final_return`.
* ``train.py``: :func:`train`, :class:`TrainResult`, the per-environment :data:`DEFAULTS`.

gymnasium (and mujoco for the MuJoCo tasks) is imported only when :func:`train` makes an
environment (``pip install 'torchsym[envs]'``).
"""

from torchsym.rl.augment import Augmenter, augment_batch
from torchsym.rl.config import AgentConfig
from torchsym.rl.dqn import DQN, DQNConfig
from torchsym.rl.log import (
    COLUMNS,
    CsvLog,
    area_under_curve,
    final_return,
    read_log,
    steps_to_hold,
    steps_to_threshold,
)
from torchsym.rl.variants import VARIANTS
from torchsym.rl.replay import Batch, ReplayBuffer
from torchsym.rl.rollout import EnvLoop, evaluate
from torchsym.rl.sac import SAC, SACConfig
from torchsym.rl.train import DEFAULTS, TrainResult, train

__all__ = [
    "COLUMNS",
    "DEFAULTS",
    "DQN",
    "VARIANTS",
    "AgentConfig",
    "Augmenter",
    "Batch",
    "CsvLog",
    "DQNConfig",
    "EnvLoop",
    "ReplayBuffer",
    "SAC",
    "SACConfig",
    "TrainResult",
    "area_under_curve",
    "augment_batch",
    "evaluate",
    "final_return",
    "read_log",
    "steps_to_hold",
    "steps_to_threshold",
    "train",
]
