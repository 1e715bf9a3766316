"""Anytime-valid bounds on a running mean: the decision of online discovery.

Online discovery looks at its evidence after every batch, as often as its user likes, and stops
when it is decided. A fixed-sample interval looked at that often is wrong far more often than its
level says (each look is another chance to cross). A *confidence sequence* is an interval for
every time at once: with probability at least ``1 - alpha`` it covers the mean at **all** times,
so a decision taken the first time it excludes a value is as valid as one taken at a fixed size.

:class:`ConfidenceSequence` is the predictable plug-in empirical-Bernstein sequence of
Waudby-Smith and Ramdas ("Estimating means of bounded random variables by betting", JRSS-B 2024,
Thm. 2) for values in ``[0, 1]``, for ``K`` streams at once. With ``mu_t`` and ``sigma_t^2``
the running mean and variance (each started from a prior point at ``1/2`` and ``1/4``), the
bet ``lambda_t = min(sqrt(2 log(2/alpha) / (sigma_{t-1}^2 t log(1 + t))), 1/2)`` is fixed before
``x_t`` is seen, ``v_t = 4 (x_t - mu_{t-1})^2`` and ``psi(l) = (-log(1 - l) - l) / 4``:

    centre_t = sum lambda_i x_i / sum lambda_i,
    radius_t = (log(2 / alpha) + sum v_i psi(lambda_i)) / sum lambda_i.

The bound rests on a nonnegative supermartingale that needs only each value's mean *given the
past*, not independence: for a stream whose conditional means ``m_t`` vary (points along
trajectories), the sequence covers their ``lambda``-weighted running average. Every running sum
is a cumulative sum, so a batch of ``T`` values costs ``O(T K)`` tensor work and no loop.
"""

from __future__ import annotations

import math

import torch

__all__ = ["ConfidenceSequence"]

_MAX_BET = 0.5  # lambda's cap: the paper's c = 1/2


class ConfidenceSequence:
    """Time-uniform bounds on the running means of ``K`` streams of values in ``[low, high]``.

    Args:
        streams: ``K``, the number of streams updated together.
        alpha: the probability that a stream's bounds fail to cover its mean at some time (both
            sides together).
        low, high: the range of the values (a paired difference of two hit/miss outcomes lies in
            ``[-1, 1]``).
        dtype, device: of the running sums.
    """

    def __init__(self, streams: int, alpha: float, *, low: float = 0.0, high: float = 1.0,
                 dtype=torch.float64, device=None):
        if not 0 < alpha < 1:
            raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
        if not high > low:
            raise ValueError(f"high must exceed low, got low={low!r}, high={high!r}")
        self.alpha, self.low, self.span = float(alpha), float(low), float(high - low)
        self.log_term = math.log(2.0 / self.alpha)
        zeros = torch.zeros(int(streams), dtype=dtype, device=device)
        self.count = 0
        self._sum_x, self._sum_sq = zeros.clone(), zeros.clone()  # for mu_t and sigma_t^2
        self._sum_lx, self._sum_l, self._sum_vpsi = zeros.clone(), zeros.clone(), zeros.clone()

    def update(self, values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Take ``(T, K)`` values in time order; return the ``(T, K)`` lower and upper bounds on each
        stream's mean after each of them (in the values' own units)."""
        x = ((values.to(self._sum_x) - self.low) / self.span).clamp(0.0, 1.0)
        t_len = x.shape[0]
        t = torch.arange(self.count + 1, self.count + t_len + 1, dtype=x.dtype, device=x.device)[:, None]
        sum_x = self._sum_x + x.cumsum(0)
        mu = (0.5 + sum_x) / (t + 1)  # mu_t, after x_t
        mu_prev = torch.cat([((0.5 + self._sum_x) / (self.count + 1))[None], mu[:-1]])
        sum_sq = self._sum_sq + (x - mu).pow(2).cumsum(0)
        var = (0.25 + sum_sq) / (t + 1)  # sigma_t^2
        var_prev = torch.cat([((0.25 + self._sum_sq) / (self.count + 1))[None], var[:-1]])
        bet = torch.sqrt(2 * self.log_term / (var_prev * t * torch.log1p(t))).clamp_max(_MAX_BET)
        psi = (-torch.log1p(-bet) - bet) / 4
        sum_lx = self._sum_lx + (bet * x).cumsum(0)
        sum_l = self._sum_l + bet.cumsum(0)
        sum_vpsi = self._sum_vpsi + (4 * (x - mu_prev).pow(2) * psi).cumsum(0)
        centre = sum_lx / sum_l
        radius = (self.log_term + sum_vpsi) / sum_l
        if t_len:
            self.count += t_len
            self._sum_x, self._sum_sq = sum_x[-1], sum_sq[-1]
            self._sum_lx, self._sum_l, self._sum_vpsi = sum_lx[-1], sum_l[-1], sum_vpsi[-1]
        lower = (centre - radius).clamp_min(0.0) * self.span + self.low
        upper = (centre + radius).clamp_max(1.0) * self.span + self.low
        return lower, upper
