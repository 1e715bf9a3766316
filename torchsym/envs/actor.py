"""The exploration actor (paper Sec. III-A), and the env it acts in: made by id, its effector
point in ``info``.

The actor splits each dimension of a Box action space into ``steps`` values from low to high and
enumerates their combinations in nested-loop order (the first dimension is the outer loop, as in
``itertools.product``); a Discrete action space's grid is its actions. After every reset it takes the next combination (cycling); on every other
step it takes a uniformly random one of the combinations. :func:`torchsym.envs.collect` runs it
in this process, in vector-env workers or on Ray workers (:mod:`torchsym.envs.ray_backend`).
"""

from __future__ import annotations

import numpy as np

from .._progress import progress_bar

__all__ = ["ExplorationActor", "make_env", "progress_points", "wrap_effector"]

_EXTRA_HINT = "install the environment extra: pip install 'torchsym[envs]'"


def _gym():
    try:
        import gymnasium
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(f"torchsym.envs needs gymnasium and mujoco: {_EXTRA_HINT}") from exc
    return gymnasium


class ExplorationActor:
    """The paper's exploration actor over a Box (or Discrete) action space.

    Args:
        action_space: a ``gymnasium.spaces.Box`` with finite bounds, or a
            ``gymnasium.spaces.Discrete`` (its grid is every action, whatever ``steps``).
        steps: values per action dimension (>= 2: low and high are always included).
        seed: seed of the numpy Generator that draws the random steps.
        env_id: name used in error messages.

    Attributes:
        grid: ``(steps ** n, n)`` array of the combinations, nested-loop order.

    Example:
        >>> import gymnasium as gym
        >>> actor = ExplorationActor(gym.spaces.Box(-1.0, 1.0, (2,)), steps=3)
        >>> actor.grid[:4].tolist()
        [[-1.0, -1.0], [-1.0, 0.0], [-1.0, 1.0], [0.0, -1.0]]
    """

    def __init__(self, action_space, steps: int = 5, *, seed: int = 0, env_id: str | None = None):
        gym = _gym()
        name = env_id or "the environment"
        if not isinstance(action_space, (gym.spaces.Box, gym.spaces.Discrete)):
            raise TypeError(
                f"the exploration actor needs a Box or Discrete action space; {name} has "
                f"{action_space!r} ({type(action_space).__name__})"
            )
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
            raise ValueError(f"steps must be an int >= 2, got {steps!r}")
        self.steps = steps
        self.rng = np.random.default_rng(seed)
        self.cursor = 0
        self.offset, self.stride = 0, 1
        if isinstance(action_space, gym.spaces.Discrete):
            start = int(action_space.start)
            self.grid = np.arange(start, start + int(action_space.n), dtype=action_space.dtype)[:, None]
            self.shape = ()
            return
        low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError(f"the exploration actor needs finite action bounds; {name} has "
                             f"low={low.tolist()}, high={high.tolist()}")
        n = low.size
        if steps ** n > 10_000_000:
            raise ValueError(f"steps={steps} over {n} action dimensions gives {steps ** n} "
                             "combinations; use fewer steps")
        axes = [np.linspace(low[i], high[i], steps) for i in range(n)]
        mesh = np.meshgrid(*axes, indexing="ij")  # "ij" + C-order ravel = itertools.product order
        self.grid = np.stack([m.reshape(-1) for m in mesh], axis=1).astype(action_space.dtype)
        self.shape = action_space.shape

    def share(self, worker: int, workers: int) -> None:
        """Take only the combinations ``worker, worker + workers, ...`` after resets: one of
        ``workers`` actors that together sweep the grid (the Ray backend's workers)."""
        if not (isinstance(workers, int) and workers >= 1 and isinstance(worker, int) and 0 <= worker < workers):
            raise ValueError(f"worker must be in [0, workers), got worker={worker!r}, workers={workers!r}")
        self.offset, self.stride = worker, workers

    @property
    def num_combinations(self) -> int:
        return self.grid.shape[0]

    def reset_action(self) -> np.ndarray:
        """The next combination in nested-loop order (cycling), for the step after a reset."""
        a = self.grid[(self.offset + self.stride * self.cursor) % self.num_combinations]
        self.cursor += 1
        return a.reshape(self.shape).copy()

    def random_action(self) -> np.ndarray:
        """A uniformly random combination, for a step not right after a reset."""
        return self.grid[self.rng.integers(self.num_combinations)].reshape(self.shape).copy()

    def act(self, after_reset: bool) -> np.ndarray:
        return self.reset_action() if after_reset else self.random_action()

    def act_batch(self, after_reset: np.ndarray) -> np.ndarray:
        """Actions for a vector env: sub-envs that were just reset take the next combinations
        (in sub-env index order), the others random ones."""
        return np.stack([self.act(bool(r)) for r in after_reset])


_WRAPPER = None


def wrap_effector(env, effector):
    """``env`` wrapped so that ``info["effector_point"]`` holds the effector point, ``(d,)``
    float64, after the reset and after every step.

    The point is computed where the env lives: inside the worker process of an
    ``AsyncVectorEnv``, whose ``info`` then stacks it to ``(num_envs, d)``.
    """
    global _WRAPPER
    if _WRAPPER is None:
        gym = _gym()

        class EffectorWrapper(gym.Wrapper):
            def __init__(self, env, effector):
                super().__init__(env)
                self.effector = effector

            def reset(self, **kwargs):
                obs, info = self.env.reset(**kwargs)
                self.effector.reset(self.env, obs)
                return obs, {**info, "effector_point": self._point(obs)}

            def step(self, action):
                obs, reward, terminated, truncated, info = self.env.step(action)
                info = {**info, "effector_point": self._point(obs)}
                return obs, reward, terminated, truncated, info

            def _point(self, obs):
                # a copy: an effector may return a view of the simulator's live state (qpos[:2]),
                # which the next step would overwrite in every row recorded so far
                return np.array(self.effector.point(self.env, obs), dtype=np.float64).reshape(-1)

        _WRAPPER = EffectorWrapper
    return _WRAPPER(env, effector)


def make_env(env_id: str, **kwargs):
    """``gymnasium.make(env_id)``, registering gymnasium-robotics first for its ids (Fetch...)."""
    gym = _gym()
    if env_id not in gym.registry:
        try:
            import gymnasium_robotics
        except ImportError:
            gymnasium_robotics = None
        if gymnasium_robotics is not None:
            gym.register_envs(gymnasium_robotics)
        elif env_id.startswith(("Fetch", "HandManipulate", "Adroit", "PointMaze", "AntMaze")):
            raise ImportError(f"{env_id} lives in gymnasium-robotics: {_EXTRA_HINT}")
    return gym.make(env_id, **kwargs)


def progress_points(total, progress, env_id):
    """The progress bar over the raw points an exploration gathers."""
    return progress_bar(total=total, progress=progress, desc=f"exploring {env_id}", unit="pt", leave=False)
