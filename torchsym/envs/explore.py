""":func:`collect`, which fills an effector buffer with the exploration actor's points
(:mod:`torchsym.envs.actor`): in this process, in vector-env worker processes, or on Ray workers
(:mod:`torchsym.envs.ray_backend`)."""

from __future__ import annotations

import contextlib
import copy
import math
import warnings

import numpy as np
import torch

from .actor import ExplorationActor, _gym, make_env, progress_points, wrap_effector
from .buffer import coverage_subsample
from .effectors import _as_effector, get_effector

__all__ = ["EXPLORATION_DEFAULTS", "collect"]

OVERSAMPLE = 3.0  # raw points gathered per kept point, unless the env's defaults say otherwise

EXPLORATION_DEFAULTS: dict[str, dict] = {
    # FetchPush's own 50-step episodes fill a blob around the reset pose that is nearly round:
    # its front/back asymmetry (the arm reaches ~0.1 m farther toward -x) is about what the
    # calibrated test resolves, and the group found changed with the seed (Cinfv, Cinf, C2v, Cs).
    # 200-step walks reach the arm's limits; 12x oversampling keeps as many walks in the raw
    # stream as 50-step episodes at 3x, for 4x the steps. Even so the calibrated answer varies
    # (at 5000 points Cs on about half the seeds, a false C2v on a third: docs/limitations.md).
    "FetchPush-v4": {"oversample": 12.0, "env_kwargs": {"max_episode_steps": 200}},
}
"""Per-env exploration settings that :func:`collect` uses where its caller gives none:
``oversample`` and ``env_kwargs`` (merged under the caller's own ``env_kwargs``)."""

def _check_args(env_id, buffer_size, steps, seed, num_envs, max_steps, oversample):
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a gymnasium id string, got {type(env_id).__name__}")
    for name, value, minimum in (("buffer_size", buffer_size, 1), ("steps", steps, 2),
                                 ("seed", seed, 0), ("num_envs", num_envs, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int)
                                  or max_steps < 1):
        raise ValueError(f"max_steps must be None or an int >= 1, got {max_steps!r}")
    if not (isinstance(oversample, (int, float)) and oversample >= 1 and math.isfinite(oversample)):
        raise ValueError(f"oversample must be a number >= 1, got {oversample!r}")


def collect(env_id: str, buffer_size: int, *, steps: int = 5, seed: int = 0, num_envs: int = 1,
            progress: bool = True, max_steps: int | None = None, oversample: float | None = None,
            effector=None, env_kwargs: dict | None = None, backend: str = "local",
            num_workers: int = 2, address: str | None = None) -> torch.Tensor:
    """Run the exploration actor on ``env_id`` and return a buffer of end-effector points.

    The actor (:class:`ExplorationActor`) records the effector point at the reset and after
    every step, except the final state of a *terminated* episode (the env declared it outside the
    valid set: e.g. InvertedPendulum's pole past 0.2 rad); the final state of a *truncated*
    episode (time limit) is kept. After either, the env is reset and the next grid combination is
    taken. ``ceil(oversample * buffer_size)`` raw points are gathered and
    :func:`~torchsym.envs.buffer.coverage_subsample` keeps ``buffer_size`` of them with wide
    coverage (farthest-point sampling after de-duplication): the raw stream is dense near the
    reset pose, and a buffer spread evenly over the visited region is what the membership test
    needs (Sec. III-A: "a well crafted subset ... with wide coverage").

    Args:
        env_id: gymnasium id with a registered effector (see
            :func:`~torchsym.envs.registered_effectors`), e.g. ``"Reacher-v5"``.
        buffer_size: points in the returned buffer.
        steps: grid values per action dimension.
        seed: seeds the env resets and the actor: the same seed gives the same buffer.
        num_envs: > 1 runs that many envs in worker processes (``gymnasium.vector.
            AsyncVectorEnv``); one actor serves all sub-envs (a reset anywhere takes the next
            combination, in sub-env order). The buffer depends on ``num_envs``.
        progress: show a tqdm bar over the raw points.
        max_steps: stop after this many env steps (summed over sub-envs) even if fewer raw
            points were gathered (a warning says so).
        oversample: raw points gathered per kept point (>= 1; 1 keeps the raw stream). ``None``:
            the env's entry in :data:`EXPLORATION_DEFAULTS`, else 3.
        effector: override the registered effector (an object or function, as for
            :func:`~torchsym.envs.register_effector`).
        env_kwargs: passed to ``gymnasium.make``, over the env's defaults in
            :data:`EXPLORATION_DEFAULTS` (FetchPush-v4: ``max_episode_steps=200``).
        backend: ``"local"`` (this process, or ``num_envs`` worker processes) or ``"ray"``:
            ``num_workers`` Ray actors, each with its own env and its share of the grid
            (:mod:`torchsym.envs.ray_backend`; ``pip install 'torchsym[ray]'``). The buffer
            depends on ``num_workers``, not on timing.
        num_workers: Ray actors (``backend="ray"``).
        address: a Ray cluster to join (``backend="ray"``); ``None`` starts a local runtime
            unless one is running.

    Returns:
        ``(N, d)`` float64 tensor, ``N = buffer_size`` unless ``max_steps`` cut the run short.

    Raises:
        ValueError: unknown env id (lists the registered ones) or bad arguments.
        TypeError: the env's action space is not a Box.
    """
    defaults = EXPLORATION_DEFAULTS.get(env_id, {}) if isinstance(env_id, str) else {}
    if oversample is None:
        oversample = defaults.get("oversample", OVERSAMPLE)
    _check_args(env_id, buffer_size, steps, seed, num_envs, max_steps, oversample)
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "ray":
        if isinstance(num_workers, bool) or not isinstance(num_workers, int) or num_workers < 1:
            raise ValueError(f"num_workers must be an int >= 1, got {num_workers!r}")
        if num_envs != 1:
            raise ValueError(f"num_envs={num_envs} is for backend='local'; with Ray give num_workers")
        if address is not None and not isinstance(address, str):
            raise TypeError(f"address must be a str such as 'ray://host:10001' or None, got {address!r}")
    eff = get_effector(env_id) if effector is None else copy.deepcopy(_as_effector(effector))
    raw_target = int(math.ceil(oversample * buffer_size))
    env_kwargs = {**defaults.get("env_kwargs", {}), **(env_kwargs or {})}
    if backend == "ray":
        from .ray_backend import collect_ray

        raw, ran = collect_ray(env_id, eff, raw_target, steps, seed, num_workers, progress, max_steps,
                               env_kwargs, address)
    elif num_envs == 1:
        raw, ran = _collect_single(env_id, eff, raw_target, steps, seed, progress, max_steps,
                                   env_kwargs)
    else:
        raw, ran = _collect_vector(env_id, eff, raw_target, steps, seed, num_envs, progress,
                                   max_steps, env_kwargs)
    if not raw:
        raise RuntimeError(f"{env_id}: no effector point recorded in {ran} steps")
    points = torch.from_numpy(np.stack(raw[:raw_target]))
    if points.shape[0] < raw_target:
        warnings.warn(f"{env_id}: max_steps={max_steps} stopped the collection at "
                      f"{points.shape[0]} of {raw_target} raw points", RuntimeWarning, stacklevel=2)
    gen = torch.Generator().manual_seed(seed)
    return coverage_subsample(points, buffer_size, generator=gen)


def _collect_single(env_id, eff, target, steps, seed, progress, max_steps, env_kwargs):
    raw: list[np.ndarray] = []
    ran = 0
    with progress_points(target, progress, env_id) as bar, contextlib.closing(
            _stream(env_id, eff, steps, seed, max_steps, env_kwargs)) as stream:
        for point, ran in stream:
            raw.append(point)
            bar.update(1)
            if len(raw) >= target:
                break
    return raw, ran


def _stream(env_id, eff, steps, seed, max_steps, env_kwargs):
    """The actor's effector points in stream order, each with the env steps taken so far: the
    reset's, then one per step (none for a terminated step's final state), then the next reset's."""
    env = wrap_effector(make_env(env_id, **env_kwargs), eff)
    ran = 0
    try:
        actor = ExplorationActor(env.action_space, steps, seed=seed, env_id=env_id)
        env.action_space.seed(seed)
        _, info = env.reset(seed=seed)
        yield info["effector_point"], ran
        after_reset = True
        while max_steps is None or ran < max_steps:
            _, _, terminated, truncated, info = env.step(actor.act(after_reset))
            ran += 1
            after_reset = False
            if not terminated:
                yield info["effector_point"], ran
            if terminated or truncated:
                _, info = env.reset()
                yield info["effector_point"], ran
                after_reset = True
    finally:
        env.close()


def _collect_vector(env_id, eff, target, steps, seed, num_envs, progress, max_steps, env_kwargs):
    gym = _gym()

    def make(i):
        def thunk():
            return wrap_effector(make_env(env_id, **env_kwargs), copy.deepcopy(eff))
        return thunk

    # Check the action space here, in this process, for a clear error before forking workers.
    probe = make_env(env_id, **env_kwargs)
    try:
        actor = ExplorationActor(probe.action_space, steps, seed=seed, env_id=env_id)
    finally:
        probe.close()
    envs = gym.vector.AsyncVectorEnv([make(i) for i in range(num_envs)],
                                     autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
    raw: list[np.ndarray] = []
    ran = 0
    try:
        _, info = envs.reset(seed=seed)
        raw.extend(info["effector_point"])
        after_reset = np.ones(num_envs, dtype=bool)
        # NEXT_STEP autoreset: the step after a done resets that sub-env (its action is ignored)
        # and returns the reset observation; the grid action goes to the step after that.
        resetting = np.zeros(num_envs, dtype=bool)
        with progress_points(target, progress, env_id) as bar:
            bar.update(num_envs)
            while len(raw) < target and (max_steps is None or ran < max_steps):
                actions = actor.act_batch(after_reset & ~resetting)
                _, _, terminated, truncated, info = envs.step(actions)
                ran += int((~resetting).sum())
                pts = info["effector_point"]
                after_reset = resetting.copy()  # the ones reset by this call act from the grid next
                keep = resetting | ~terminated
                for i in np.flatnonzero(keep):
                    raw.append(pts[i])
                bar.update(int(keep.sum()))
                resetting = (terminated | truncated) & ~resetting
    finally:
        envs.close()
    return raw, ran
