"""Soft actor-critic (Haarnoja et al. 2018): plain, equivariant, augmenting or canonicalising.

One update on a batch :math:`(s, a, r, s', d)`, with :math:`\\tilde a \\sim \\pi(\\cdot|s)`,
:math:`\\tilde a' \\sim \\pi(\\cdot|s')` and temperature :math:`\\alpha`:

.. math::
    y &= r + \\gamma (1 - d) \\big(\\min_i \\bar Q_i(s', \\tilde a')
         - \\alpha \\log\\pi(\\tilde a'|s')\\big)

    L_Q &= \\textstyle\\sum_i (Q_i(s, a) - y)^2, \\qquad
    L_\\pi = \\alpha \\log \\pi(\\tilde a|s) - \\min_i Q_i(s, \\tilde a), \\qquad
    L_\\alpha = -\\log\\alpha\\, (\\log\\pi(\\tilde a|s) + \\bar{\\mathcal H})

with target critics :math:`\\bar Q_i \\leftarrow (1-\\tau) \\bar Q_i + \\tau Q_i` and target entropy
:math:`\\bar{\\mathcal H} = -|A|`. The policy is a tanh-squashed Gaussian scaled to the action box,
:math:`a = c \\odot \\tanh(u) + m`, :math:`u \\sim \\mathcal N(\\mu(s), \\sigma(s)^2)`, with

.. math:: \\log\\pi(a|s) = \\log \\mathcal N(u; \\mu, \\sigma^2)
          - \\textstyle\\sum_j \\log\\big(c_j (1 - \\tanh^2 u_j)\\big).

Variants (same hyper-parameters): ``plain`` (MLPs), ``equivariant``
(:class:`~torchsym.models.EquivariantActor` and :class:`~torchsym.models.EquivariantCritic`),
``augment`` (MLPs, each sampled batch mapped by random group elements,
:mod:`torchsym.rl.augment`), ``canonical`` (the plain MLPs on canonical observations:
:class:`~torchsym.models.CanonicalActor` and :class:`~torchsym.models.CanonicalCritic` with a
frame, which may be one of a continuous group). Observations are centred by the symmetry origin before every network
in all variants, so the variants differ only by the network or the augmentation.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from torchsym.groups.representations import Representation
from torchsym.models import (
    CanonicalActor,
    CanonicalCritic,
    EquivariantActor,
    EquivariantCritic,
    PlainActor,
    PlainCritic,
)
from torchsym.nn.frames import Frame
from torchsym.rl.config import AgentConfig
from torchsym.rl.variants import AgentBase, polyak_, split_rows
from torchsym.rl.replay import Batch

__all__ = ["SAC", "SACConfig", "squashed_sample"]


@dataclass
class SACConfig(AgentConfig):
    """SAC hyper-parameters (shared by every variant): those of
    :class:`~torchsym.rl.config.AgentConfig` (``lr`` is that of actor, critics and temperature),
    and

    Attributes:
        tau: target-critic polyak rate.
        init_alpha: initial temperature.
        log_std_bounds: clamp of the Gaussian log-std.
    """

    tau: float = 0.005
    init_alpha: float = 0.1
    log_std_bounds: tuple[float, float] = (-10.0, 2.0)


def squashed_sample(
    mean: torch.Tensor, log_std: torch.Tensor, scale: torch.Tensor, shift: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Reparametrised action ``(..., d_act)`` and its log-density ``(...,)`` (see module doc)."""
    u = mean + log_std.exp() * torch.randn_like(mean)
    gauss = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    # log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), stable for large |u|
    log_jac = torch.log(scale) + 2 * (math.log(2.0) - u - F.softplus(-2 * u))
    return scale * torch.tanh(u) + shift, (gauss - log_jac).sum(-1)


def _check_squash_equivariant(act_rep: Representation, scale: torch.Tensor, shift: torch.Tensor,
                              variant: str = "equivariant"):
    """ValueError unless :math:`a = c \\odot \\tanh(u) + m` commutes with every rho_act(g)."""
    m = act_rep.matrices
    signed_perm = bool((m.abs().sum(1) == 1).all() and (m.abs().sum(2) == 1).all()) and bool(
        ((m == 0) | (m.abs() == 1)).all()
    )
    if not signed_perm:
        raise ValueError(
            f"agent={variant!r} needs act_rep ({act_rep.name}) to be a signed permutation "
            "representation: the tanh squash commutes only with signed permutations"
        )
    s, c = scale.double(), shift.double()
    if not (torch.allclose(m.abs() @ s, s.expand(m.shape[0], -1), atol=1e-6)
            and torch.allclose(m @ c, c.expand(m.shape[0], -1), atol=1e-6)):
        raise ValueError(
            f"agent={variant!r} needs action bounds that act_rep maps onto themselves, got "
            f"low={(c - s).tolist()}, high={(c + s).tolist()} (use symmetric bounds)"
        )


class SAC(AgentBase):
    """A SAC agent on one continuous (Box) action space.

    Args:
        variant: ``"plain"``, ``"equivariant"`` or ``"augment"``.
        obs_rep: representation of the symmetry group on the observation, size ``d_obs``.
        act_rep: representation of the same group on the action, size ``d_act``.
        low: ``(d_act,)`` lower action bounds.
        high: ``(d_act,)`` upper action bounds.
        config: hyper-parameters.
        offset: ``(d_obs,)`` symmetry origin (``None``: zeros).
        seed: seeds the augmentation generator (network init and sampling use torch's global
            generator: seed it before).
        frame: the ``canonical`` variant's :class:`~torchsym.nn.frames.Frame` on centred
            observations (:func:`torchsym.models.frame_for`); other variants take none.

    Methods take numpy observations ``(d_obs,)`` and give numpy actions ``(d_act,)``.
    """

    def __init__(self, variant: str, obs_rep: Representation, act_rep: Representation, low, high,
                 config: SACConfig | None = None, offset=None, seed: int = 0, frame: Frame | None = None):
        cfg = config or SACConfig()
        hidden = self._setup(variant, obs_rep, act_rep, cfg, offset, seed, frame)
        low = torch.as_tensor(np.asarray(low, dtype=np.float32))
        high = torch.as_tensor(np.asarray(high, dtype=np.float32))
        self.scale, self.shift = (high - low) / 2, (high + low) / 2
        group = obs_rep.group
        d_obs, d_act = obs_rep.size, act_rep.size
        if variant == "equivariant":
            _check_squash_equivariant(act_rep, self.scale, self.shift)
            self.actor = EquivariantActor(
                group, obs_rep, act_rep, hidden, log_std_bounds=cfg.log_std_bounds
            )
            self.critics = nn.ModuleList(
                [EquivariantCritic(group, obs_rep, act_rep, hidden) for _ in range(2)]
            )
        elif variant == "canonical":
            _check_squash_equivariant(act_rep, self.scale, self.shift, variant)
            self.actor = CanonicalActor(frame, PlainActor(d_obs, d_act, hidden, cfg.log_std_bounds))
            self.critics = nn.ModuleList(
                [CanonicalCritic(frame, PlainCritic(d_obs, d_act, hidden)) for _ in range(2)]
            )
        else:
            self.actor = PlainActor(d_obs, d_act, hidden, cfg.log_std_bounds)
            self.critics = nn.ModuleList([PlainCritic(d_obs, d_act, hidden) for _ in range(2)])
        self.targets = copy.deepcopy(self.critics).requires_grad_(False).eval()  # never trained
        self._critic_params = list(self.critics.parameters())
        self._target_params = list(self.targets.parameters())
        self.log_alpha = torch.tensor(math.log(cfg.init_alpha), requires_grad=True)
        self.target_entropy = -float(d_act)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr, foreach=True)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.lr, foreach=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)

    def networks(self) -> dict[str, nn.Module]:
        """The trained networks, by name."""
        return {"actor": self.actor, "critics": self.critics}

    def _policy(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.actor(self._inputs(obs))

    @staticmethod
    def _q(critics: nn.ModuleList, x, act: torch.Tensor) -> torch.Tensor:
        """``(B,)`` minimum over the twin critics of the inputs ``x`` (:meth:`_inputs`)."""
        return torch.min(critics[0](x, act), critics[1](x, act)).squeeze(-1)

    @torch.no_grad()
    def explore(self, obs: np.ndarray, step: int = 0) -> np.ndarray:
        """An action sampled from the policy."""
        mean, log_std = self._policy(torch.as_tensor(obs, dtype=torch.float32))
        return squashed_sample(mean, log_std, self.scale, self.shift)[0].numpy()

    @torch.no_grad()
    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action :math:`c \\odot \\tanh(\\mu(s)) + m`."""
        mean, _ = self._policy(torch.as_tensor(obs, dtype=torch.float32))
        return (self.scale * torch.tanh(mean) + self.shift).numpy()

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step of critics, actor and temperature; the detached losses."""
        if self.augmenter is not None:
            batch = self.augmenter(batch, self.generator)
        alpha = self.log_alpha.exp().detach()
        # One actor forward on [s'; s] (the actor is unchanged until its own step below): its
        # weights are built once per update. The s' half only feeds the critics' target (no_grad).
        both = self._inputs(torch.cat([batch.next_obs, batch.obs]))
        n = len(batch.obs)
        x2, x = split_rows(both, n)
        mean, log_std = self.actor(both)
        with torch.no_grad():
            next_a, next_logp = squashed_sample(mean[:n], log_std[:n], self.scale, self.shift)
            soft_v = self._q(self.targets, x2, next_a) - alpha * next_logp
            y = batch.reward + self.config.gamma * (1.0 - batch.terminated) * soft_v
        q_loss = sum(F.mse_loss(c(x, batch.action).squeeze(-1), y) for c in self.critics)
        self.critic_opt.zero_grad(set_to_none=True)
        q_loss.backward()
        self.critic_opt.step()

        a, logp = squashed_sample(mean[n:], log_std[n:], self.scale, self.shift)
        for p in self._critic_params:  # the actor's gradient passes through, no weight grads
            p.requires_grad_(False)  # (a loop over the list: Module.requires_grad_ walks the tree)
        pi_loss = (alpha * logp - self._q(self.critics, x, a)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        pi_loss.backward()
        self.actor_opt.step()
        for p in self._critic_params:
            p.requires_grad_(True)

        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()

        polyak_(zip(self._target_params, self._critic_params), self.config.tau)
        return {"q_loss": q_loss.detach(), "pi_loss": pi_loss.detach(), "alpha": alpha}
