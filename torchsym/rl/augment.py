"""Data augmentation of replay batches by a symmetry group.

A symmetry :math:`g` of the MDP maps a transition to another valid transition with the same
reward and the same end flag:

.. math:: (s, a, r, s', d) \\mapsto (g \\cdot s,\\ \\rho_{act}(g)\\, a,\\ r,\\ g \\cdot s',\\ d),
          \\qquad g \\cdot s = o + \\rho_{obs}(g)\\, (s - o),

with :math:`o` the symmetry origin (``offset``) in observation coordinates. A discrete action
``a`` maps to :math:`\\pi_g(a)`, the permutation behind :math:`\\rho_{act}(g)`.

**Choice.** Each sampled transition is *replaced* by its image under one element drawn
uniformly from the whole group, identity included, independently per transition. The batch size
and the cost of an update stay those of the plain agent, and the sampled data follow the
group-symmetrised replay distribution (each orbit point as likely as the stored one). The
alternative, appending all :math:`|G|` images, multiplies the update cost by :math:`|G|`.
"""

from __future__ import annotations

import numpy as np
import torch

from torchsym.groups.representations import Representation
from torchsym.nn.basis import same_group
from torchsym.rl.replay import Batch

__all__ = ["Augmenter", "augment_batch"]


def _is_permutation(mats: torch.Tensor) -> bool:
    binary = bool(((mats == 0) | (mats == 1)).all())
    return binary and bool((mats.sum(1) == 1).all()) and bool((mats.sum(2) == 1).all())


class Augmenter:
    """Maps batches by group elements; the matrices are converted once.

    Args:
        obs_rep: representation on the observation, size ``d_obs``.
        act_rep: representation on the action, size ``d_act``; for a discrete action a
            permutation representation on the ``|A|`` actions.
        offset: ``(d_obs,)`` symmetry origin :math:`o` (``None``: zeros).

    Call it as ``augmenter(batch, generator)`` (a random element per transition) or
    ``augmenter.apply(batch, index)`` (``index`` ``(B,)`` element indices, into
    ``obs_rep.group.elements``).
    """

    def __init__(self, obs_rep: Representation, act_rep: Representation, offset=None):
        for name, rep in (("obs_rep", obs_rep), ("act_rep", act_rep)):
            if not isinstance(rep, Representation):
                raise TypeError(
                    f"{name} must be a torchsym Representation, got {type(rep).__name__}"
                )
        if not same_group(obs_rep.group, act_rep.group):
            raise ValueError(
                f"obs_rep and act_rep must be representations of the same group, got "
                f"{obs_rep.group!r} and {act_rep.group!r}"
            )
        self.order = obs_rep.group.order
        self.obs_mats = obs_rep.matrices.float()  # (|G|, d_obs, d_obs)
        self.act_mats = act_rep.matrices.float()  # (|G|, d_act, d_act)
        # rho(g) e_a = e_{pi_g(a)}: the 1 of column a sits in row pi_g(a)
        self.act_perms = act_rep.matrices.argmax(1) if _is_permutation(act_rep.matrices) else None
        d = obs_rep.size
        off = torch.zeros(d) if offset is None else torch.as_tensor(
            np.asarray(offset, dtype=np.float32))
        if off.shape != (d,):
            raise ValueError(f"offset must have shape (obs_rep.size={d},), got {tuple(off.shape)}")
        self.offset = off

    def _check(self, batch: Batch) -> None:
        d_obs, d_act = self.obs_mats.shape[-1], self.act_mats.shape[-1]
        if batch.obs.shape[-1] != d_obs or batch.next_obs.shape[-1] != d_obs:
            raise ValueError(
                f"batch.obs has {batch.obs.shape[-1]} features, but obs_rep.size is {d_obs}"
            )
        if batch.action.dtype == torch.long:
            if self.act_perms is None:
                raise ValueError(
                    "batch.action holds discrete actions, so act_rep must be a permutation "
                    "representation (representations.permutation)"
                )
        elif batch.action.shape[-1] != d_act:
            raise ValueError(
                f"batch.action has {batch.action.shape[-1]} features, but act_rep.size is {d_act}"
            )

    def apply(self, batch: Batch, index: torch.Tensor) -> Batch:
        """Transition ``i`` mapped by element ``index[i]``; ``index`` ``(B,)`` int64."""
        self._check(batch)
        m_obs = self.obs_mats[index]  # (B, d_obs, d_obs)

        def move(s: torch.Tensor) -> torch.Tensor:
            return self.offset + torch.einsum("bij,bj->bi", m_obs, s - self.offset)

        if batch.action.dtype == torch.long:
            action = self.act_perms[index, batch.action]
        else:
            action = torch.einsum("bij,bj->bi", self.act_mats[index], batch.action)
        return batch._replace(obs=move(batch.obs), action=action, next_obs=move(batch.next_obs))

    def __call__(self, batch: Batch, generator: torch.Generator | None = None) -> Batch:
        """Each transition replaced by its image under a uniformly random element."""
        index = torch.randint(0, self.order, (batch.obs.shape[0],), generator=generator)
        return self.apply(batch, index)


def augment_batch(
    batch: Batch,
    obs_rep: Representation,
    act_rep: Representation,
    offset=None,
    generator: torch.Generator | None = None,
) -> Batch:
    """``batch`` with each transition replaced by its image under a random group element.

    .. math:: (s, a, r, s', d) \\mapsto (o + \\rho_{obs}(g)(s - o),\\ \\rho_{act}(g)\\, a,\\ r,\\
              o + \\rho_{obs}(g)(s' - o),\\ d), \\qquad g \\sim \\mathrm{Uniform}(G)

    (identity included; discrete actions are permuted). One gather of ``(B, n, n)`` matrices and
    an ``einsum``; no loop over samples. For repeated use build an :class:`Augmenter` once.

    Args:
        batch: a :class:`~torchsym.rl.replay.Batch` of ``B`` transitions.
        obs_rep: representation of the group on the observation.
        act_rep: representation of the same group on the action.
        offset: ``(d_obs,)`` symmetry origin (``None``: zeros).
        generator: a seeded ``torch.Generator`` for the elements.

    Returns:
        A new :class:`Batch`; ``reward`` and ``terminated`` are the input's tensors.
    """
    return Augmenter(obs_rep, act_rep, offset)(batch, generator)
