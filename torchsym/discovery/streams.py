"""Online discovery on an environment's effector stream: :func:`explore_online` (the exploration
actor, stopped as soon as the symmetry is decided) and :func:`stream_tracker` (the tracker set up
for a stream along trajectories, which training uses too)."""

from __future__ import annotations

import contextlib
import copy

import numpy as np
import torch

from .._checks import check_int
from .._progress import progress_bar
from ..envs.buffer import coverage_subsample
from ..envs.effectors import _as_effector, get_effector
from ..envs.explore import EXPLORATION_DEFAULTS, OVERSAMPLE, _stream
from .online import OnlineDiscovery, OnlineReport

__all__ = ["explore_online", "stream_tracker"]

LAG = 250  # points a point waits before it becomes reference: longer than the built-in envs' episodes


def stream_tracker(env_id: str, dim: int, seed: int) -> OnlineDiscovery:
    """The tracker for an env's effector stream along trajectories: blocks, a lag of :data:`LAG`,
    and proposals on a wide-coverage subsample of the points seen, one per the env's
    ``oversample`` (as :func:`~torchsym.envs.collect` keeps: the raw stream is dense near the reset
    pose, and the batch test is made for a buffer spread over the visited region)."""
    oversample = EXPLORATION_DEFAULTS.get(env_id, {}).get("oversample", OVERSAMPLE)
    gen = torch.Generator().manual_seed(seed)

    def thin(points, k):
        return coverage_subsample(points, max(64, min(k, int(points.shape[0] / oversample))), generator=gen)

    return OnlineDiscovery(dim, seed=seed, split="blocks", lag=LAG, thin=thin)


def explore_online(env_id: str, *, max_points: int = 20_000, batch: int = 500, steps: int = 5, seed: int = 0,
                   progress: bool = True, tracker: OnlineDiscovery | None = None, effector=None,
                   env_kwargs: dict | None = None) -> OnlineReport:
    """Explore ``env_id`` with the paper's actor and discover its symmetry while exploring.

    The effector points go, in batches of ``batch`` and in stream order, to an
    :class:`~torchsym.discovery.online.OnlineDiscovery` (``split="blocks"`` and a lag of 250
    points, as the stream runs along trajectories; each proposal on a wide-coverage subsample of
    the points seen, one per ``oversample`` as :func:`~torchsym.envs.collect` keeps), and the exploration stops as soon as the
    tracker is decided, or at ``max_points``.

    Args:
        env_id: gymnasium id with a registered effector (as :func:`~torchsym.envs.collect`).
        max_points: the cap on the points explored.
        batch: points per tracker update (the stream is checked for a decision after each).
        steps, seed, effector: as :func:`~torchsym.envs.collect`.
        progress: a bar over the points, with the confirmed group.
        tracker: an :class:`OnlineDiscovery` to feed (default: a new one, seeded with ``seed``).
        env_kwargs: passed to ``gymnasium.make``, over the env's defaults in
            :data:`~torchsym.envs.explore.EXPLORATION_DEFAULTS`.

    Returns:
        The tracker's :class:`~torchsym.discovery.online.OnlineReport`, with ``steps`` the env
        steps taken.
    """
    max_points = check_int(max_points, "max_points", minimum=2, allow_none=False)
    batch = check_int(batch, "batch", minimum=1, allow_none=False)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
        raise ValueError(f"steps must be an int >= 2, got {steps!r}")
    seed = check_int(seed, "seed", minimum=0, allow_none=False)
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True or False, got {progress!r}")
    if tracker is not None and not isinstance(tracker, OnlineDiscovery):
        raise TypeError(f"tracker must be an OnlineDiscovery, got {type(tracker).__name__}")
    eff = get_effector(env_id) if effector is None else copy.deepcopy(_as_effector(effector))
    defaults = EXPLORATION_DEFAULTS.get(env_id, {})
    if tracker is None:
        tracker = stream_tracker(env_id, eff.dim, seed)
    elif tracker.dim != eff.dim:
        raise ValueError(f"tracker has dim {tracker.dim}, but {env_id}'s effector gives {eff.dim}-D points")
    env_kwargs = {**defaults.get("env_kwargs", {}), **(env_kwargs or {})}
    pending: list[np.ndarray] = []
    ran = seen = 0
    bar = progress_bar(total=max_points, progress=progress, desc=f"discovering {env_id}", unit="pt", leave=False)
    with bar, contextlib.closing(_stream(env_id, eff, steps, seed, None, env_kwargs)) as stream:
        for point, ran in stream:
            pending.append(point)
            seen += 1
            if len(pending) == batch or seen == max_points:
                tracker.update(torch.from_numpy(np.stack(pending)))
                bar.update(len(pending))
                bar.set_postfix_str(tracker.confirmed_group.name, refresh=False)
                pending = []
                if tracker.decided or seen >= max_points:
                    break
    report = tracker.report()
    report.steps = ran
    return report
