"""Double DQN (van Hasselt et al. 2016): plain, equivariant, augmenting or canonicalising.

One update on a batch :math:`(s, a, r, s', d)`, online network :math:`Q`, target :math:`\\bar Q`:

.. math:: y = r + \\gamma (1 - d)\\, \\bar Q\\big(s', \\arg\\max_b Q(s', b)\\big), \\qquad
          L = \\mathrm{Huber}(Q(s, a) - y),

with :math:`\\bar Q \\leftarrow Q` every ``target_every`` updates (or, with ``target_tau``, the
Polyak average :math:`\\bar Q \\leftarrow (1 - \\tau) \\bar Q + \\tau Q` after every update) and
:math:`\\varepsilon`-greedy exploration, :math:`\\varepsilon` linear from ``eps_start`` to
``eps_end`` over ``eps_steps`` environment steps.

Variants (same hyper-parameters): ``plain`` (an MLP), ``equivariant``
(:class:`~torchsym.models.EquivariantQNetwork`, :math:`Q(g \\cdot s) = P(g)\\, Q(s)`), ``augment``
(the MLP, each sampled batch mapped by random group elements, :mod:`torchsym.rl.augment`),
``canonical`` (the MLP on canonical observations, :class:`~torchsym.models.CanonicalQNetwork`).
Observations are centred by the symmetry origin before the network in all variants.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from torchsym.groups.representations import Representation
from torchsym.models import CanonicalQNetwork, EquivariantQNetwork, mlp
from torchsym.nn.frames import Frame
from torchsym.rl.config import AgentConfig, int_at_least
from torchsym.rl.variants import AgentBase, polyak_, split_rows
from torchsym.rl.replay import Batch

__all__ = ["DQN", "DQNConfig"]


@dataclass
class DQNConfig(AgentConfig):
    """Double-DQN hyper-parameters (shared by every variant): those of
    :class:`~torchsym.rl.config.AgentConfig` (with a batch of 64 and 50 000 transitions by
    default), and

    Attributes:
        target_every: updates between copies of the online network into the target.
        target_tau: ``None`` (copies every ``target_every`` updates), or a rate in ``(0, 1]``:
            after every update the target moves that fraction of the way to the online network
            (a Polyak average, as SAC's critics; ``target_every`` is then unused): the target
            drifts instead of jumping to each fresh copy.
        eps_start, eps_end, eps_steps: linear exploration schedule over environment steps.
        max_grad_norm: gradient-norm clip.
    """

    batch_size: int = 64
    buffer_size: int = 50_000
    target_every: int = 200
    target_tau: float | None = None
    eps_start: float = 1.0
    eps_end: float = 0.02
    eps_steps: int = 5000
    max_grad_norm: float = 10.0

    def check(self) -> DQNConfig:
        """``ValueError`` naming the first field out of range (see :meth:`AgentConfig.check`)."""
        super().check()
        int_at_least(self.target_every, "target_every", 1)
        tau = self.target_tau
        if tau is not None and (isinstance(tau, bool) or not isinstance(tau, (int, float)) or not 0 < tau <= 1):
            raise ValueError(f"target_tau must be None or a number in (0, 1], got {tau!r}")
        return self


class DQN(AgentBase):
    """A Double-DQN agent on one discrete action space of ``|A|`` actions.

    Args:
        variant: ``"plain"``, ``"equivariant"`` or ``"augment"``.
        obs_rep: representation of the symmetry group on the observation, size ``d_obs``.
        act_rep: a permutation representation of the same group on the ``|A|`` actions.
        config: hyper-parameters.
        offset: ``(d_obs,)`` symmetry origin (``None``: zeros).
        seed: seeds the exploration and augmentation generators (network init uses torch's
            global generator: seed it before).
        frame: the ``canonical`` variant's :class:`~torchsym.nn.frames.Frame` on centred
            observations, with permuted actions (:func:`torchsym.models.frame_for`).

    Methods take numpy observations ``(d_obs,)`` and give integer actions.
    """

    def __init__(self, variant: str, obs_rep: Representation, act_rep: Representation,
                 config: DQNConfig | None = None, offset=None, seed: int = 0, frame: Frame | None = None):
        cfg = config or DQNConfig()
        hidden = self._setup(variant, obs_rep, act_rep, cfg, offset, seed, frame)
        group = obs_rep.group
        self.n_actions = act_rep.size
        if variant == "equivariant":
            self.q = EquivariantQNetwork(group, obs_rep, act_rep, hidden)
        elif variant == "canonical":
            self.q = CanonicalQNetwork(frame, mlp(obs_rep.size, self.n_actions, hidden))
        else:
            self.q = mlp(obs_rep.size, self.n_actions, hidden)
        # Never trained: eval mode, so an equivariant target expands its weights once per copy.
        self.target = copy.deepcopy(self.q).requires_grad_(False).eval()
        self._pairs = list(zip(self.target.parameters(), self.q.parameters()))
        self.opt = torch.optim.Adam(self.q.parameters(), lr=cfg.lr)
        self.rng = np.random.default_rng(int(seed))
        self.updates = 0

    def networks(self) -> dict[str, nn.Module]:
        """The trained networks, by name."""
        return {"q": self.q}

    def epsilon(self, step: int) -> float:
        """Exploration rate at environment step ``step``."""
        cfg = self.config
        frac = min(1.0, step / max(1, cfg.eps_steps))
        return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)

    @torch.no_grad()
    def greedy(self, obs: np.ndarray) -> int:
        """:math:`\\arg\\max_a Q(s, a)`."""
        q = self.q(self._inputs(torch.as_tensor(obs, dtype=torch.float32)))
        return int(q.argmax())

    def explore(self, obs: np.ndarray, step: int) -> int:
        """:math:`\\varepsilon`-greedy action at environment step ``step``."""
        if self.rng.random() < self.epsilon(step):
            return int(self.rng.integers(self.n_actions))
        return self.greedy(obs)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step, then the target's copy (every ``target_every``) or Polyak step; the
        detached loss."""
        if self.augmenter is not None:
            batch = self.augmenter(batch, self.generator)
        cfg = self.config
        n = len(batch.obs)
        # one forward of the online network on [s; s']: its weights are built once per update
        # (and the canonical variant's frame applied once)
        both = self._inputs(torch.cat([batch.obs, batch.next_obs]))
        q_all = self.q(both)
        q_s, q_s2 = q_all[:n], q_all[n:]  # q_s2 is only read under no_grad
        with torch.no_grad():
            best = q_s2.argmax(-1, keepdim=True)
            next_q = self.target(split_rows(both, n)[1]).gather(-1, best).squeeze(-1)
            y = batch.reward + cfg.gamma * (1.0 - batch.terminated) * next_q
        q = q_s.gather(-1, batch.action[:, None]).squeeze(-1)
        loss = F.smooth_l1_loss(q, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.q.parameters(), cfg.max_grad_norm)
        self.opt.step()
        self.updates += 1
        if cfg.target_tau is not None:
            polyak_(self._pairs, cfg.target_tau)
        elif self.updates % cfg.target_every == 0:
            self.target.load_state_dict(self.q.state_dict())
        return {"q_loss": loss.detach()}
