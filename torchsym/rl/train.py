"""``train(env_id, agent)``: one seeded run of SAC (Box actions) or DQN (discrete actions).

The symmetry comes from the environment's spec (:func:`torchsym.envs.specs.get_spec`): its group
(``spec.default_group()`` unless ``group`` is given), the representations on observation and
action, and the symmetry origin ``spec.obs_offset``. Every variant gets the same
hyper-parameters (:data:`DEFAULTS` for the environment, overridden by ``**hparams``).

Seeding: ``seed`` sets torch's global generator (network init, policy noise), the replay and
augmentation generators, the exploration generator, the first ``env.reset`` and
``env.action_space``; the evaluation environment resets episode ``k`` of every evaluation with
``EVAL_SEED + 1000 * seed + k``. The same seed reproduces a run exactly (one CPU thread).

Example:
    >>> result = train("CartPole-v1", "equivariant", steps=20_000, progress=False)  # doctest: +SKIP
    >>> result.steps_to_threshold(475)  # doctest: +SKIP
    >>> result.metrics(475)  # first hit, hold, area, final and step-0 returns  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from torchsym._progress import progress_bar
from torchsym.groups.group import Group
from torchsym.models import frame_for
from torchsym.rl.config import int_at_least as _int
from torchsym.rl.dqn import DQN, DQNConfig
from torchsym.rl.online import ONLINE_AGENTS, OnlineGroup
from torchsym.rl.log import (
    CsvLog,
    area_under_curve,
    final_return,
    steps_to_hold,
    steps_to_threshold,
)
from torchsym.rl.variants import VARIANTS
from torchsym.rl.replay import ReplayBuffer
from torchsym.rl.rollout import EnvLoop, evaluate
from torchsym.rl.sac import SAC, SACConfig

__all__ = ["CONTINUOUS_CHECK", "DEFAULTS", "EVAL_SEED", "TrainResult", "train"]

EVAL_SEED = 1_000_000
"""Offset of the evaluation environment's seeds (away from the training seeds)."""

CONTINUOUS_CHECK = 8
"""A continuous group given to the ``canonical`` agent is discretised with ``n = 8`` (D8 for
O(2)) for its representations (sizes, hidden-width rounding) and the dynamics check; its frame
uses the continuous group itself."""

DEFAULTS: dict[str, dict] = {
    # Tuned on the plain agent only, used by every variant. Plain, seeds 0-1 (0-3 for CartPole),
    # first evaluation at the threshold: InvertedPendulum 950 at 11k / 15k steps; CartPole 475
    # at 20k / 18k / 12k / 19k; Reacher -6 (50 episodes) at 8k / 10k.
    "InvertedPendulum-v5": dict(hidden=(64, 64), lr=1e-3, batch_size=256, learning_starts=1000),
    "CartPole-v1": dict(hidden=(128, 128), lr=1e-3, batch_size=64, target_every=200,
                        eps_steps=5000, learning_starts=1000),
    "Reacher-v5": dict(hidden=(128, 128), lr=1e-3, batch_size=256, learning_starts=1000),
}
"""Hyper-parameters per environment (the rest from :class:`SACConfig` / :class:`DQNConfig`)."""


@dataclass
class TrainResult:
    """The learning curve and summary of one run.

    Attributes:
        steps: ``(E,)`` environment steps of the evaluations (0 first, ``steps`` last).
        eval_returns: ``(E,)`` mean evaluation returns.
        rows: the log rows (:data:`torchsym.rl.log.COLUMNS`).
        config: what ``out/config.json`` holds.
        wall_time: seconds for the whole run; train_time: the same without evaluations.
        agent: the trained :class:`~torchsym.rl.SAC` or :class:`~torchsym.rl.DQN`.
        train_cpu_time: CPU seconds of this process without evaluations (robust to other
            processes on a shared machine, unlike ``train_time``).
        group_events: with ``group="online"``, every proposal, confirmation, take-up and
            refusal of a group, with its env ``step`` (:mod:`torchsym.rl.online`); else empty.
    """

    steps: np.ndarray
    eval_returns: np.ndarray
    rows: list[dict]
    config: dict
    wall_time: float
    train_time: float
    agent: object = field(repr=False, default=None)
    train_cpu_time: float = 0.0
    group_events: list[dict] = field(default_factory=list)

    @property
    def ms_per_step(self) -> float:
        """Training milliseconds per environment step (acting, storing, updating)."""
        return 1e3 * self.train_time / max(1, self.config["steps"])

    @property
    def cpu_ms_per_step(self) -> float:
        """As :attr:`ms_per_step`, in CPU time of this process."""
        return 1e3 * self.train_cpu_time / max(1, self.config["steps"])

    def steps_to_threshold(self, threshold: float) -> int | None:
        """First evaluation step whose return is ``>= threshold``; ``None`` if never."""
        return steps_to_threshold(self.steps, self.eval_returns, threshold)

    def steps_to_hold(self, threshold: float, k: int = 3) -> int | None:
        """First evaluation step from which ``k`` consecutive returns are ``>= threshold``;
        ``None`` if never (:func:`torchsym.rl.steps_to_hold`)."""
        return steps_to_hold(self.steps, self.eval_returns, threshold, k)

    def auc(self, budget: int | None = None) -> float:
        """Mean evaluation return over ``[0, budget]`` (default: the whole run)."""
        return area_under_curve(self.steps, self.eval_returns, budget or self.config["steps"])

    def final_return(self, last: int = 3) -> float:
        """Mean return of the last ``last`` evaluations (:func:`torchsym.rl.final_return`)."""
        return final_return(self.eval_returns, last)

    @property
    def initial_return(self) -> float:
        """The evaluation return at step 0, before any learning."""
        if len(self.steps) == 0 or self.steps[0] != 0:
            raise ValueError("the curve has no evaluation at step 0")
        return float(self.eval_returns[0])

    def metrics(self, threshold: float, k: int = 3, budget: int | None = None) -> dict:
        """The run's figures at ``threshold``: ``steps_to_threshold`` (first hit),
        ``steps_to_hold`` (``k`` consecutive evaluations), ``auc`` (over ``budget``, default
        the whole run), ``final_return`` (mean of the last three evaluations) and
        ``initial_return`` (at step 0)."""
        return {
            "steps_to_threshold": self.steps_to_threshold(threshold),
            "steps_to_hold": self.steps_to_hold(threshold, k),
            "hold_k": int(k),
            "auc": self.auc(budget),
            "final_return": self.final_return(),
            "initial_return": self.initial_return,
        }


# ----------------------------------------------------------------------------- validation


def _get_spec(env_id, spec=None, progress: bool = True):
    """The registered spec (``spec=None``), the inferred one (``"infer"``) or ``spec`` itself."""
    if not isinstance(env_id, str):
        raise ValueError(f"env_id must be an environment id string, got {env_id!r}")
    from torchsym.envs.specs import EnvSymmetrySpec, get_spec

    if isinstance(spec, EnvSymmetrySpec):
        if spec.env_id != env_id:
            raise ValueError(f"spec is {spec.env_id}'s, not {env_id}'s")
        return spec
    if isinstance(spec, str) and spec == "infer":
        from torchsym.rl.inferred import inferred_spec

        try:
            return inferred_spec(env_id, progress=progress)[0].spec
        except (ValueError, TypeError) as exc:
            raise ValueError(f"spec='infer' for {env_id}: {exc}") from None
    if spec is not None:
        raise ValueError(f"spec must be None, 'infer' or an EnvSymmetrySpec, got {spec!r}")
    try:
        return get_spec(env_id)
    except (KeyError, ValueError) as exc:
        raise ValueError(f"env_id {env_id!r} has no symmetry spec: {exc}; spec='infer' infers one "
                         "from the simulator") from None


def _config(discrete: bool, env_id: str, hparams: Mapping):
    cls = DQNConfig if discrete else SACConfig
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(hparams) - names)
    if unknown:
        raise ValueError(
            f"unknown hyper-parameter(s) {unknown} for {cls.__name__.removesuffix('Config')} on "
            f"{env_id}; valid: {sorted(names)}"
        )
    return cls(**{**DEFAULTS.get(env_id, {}), **hparams}).check()  # before any output is written


def _prepare_out(out) -> Path | None:
    """A new or empty folder, or the folder of an incomplete run (``config.json`` with a status
    other than ``"complete"``), whose files are then replaced: an interrupted run is rerun in
    place; a finished one is never overwritten."""
    if out is None:
        return None
    out = Path(out)
    if out.exists() and out.is_dir() and _incomplete(out):
        for name in RUN_FILES:
            (out / name).unlink(missing_ok=True)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"out {str(out)!r} already exists and is not an empty folder (nor an incomplete "
                         f"run's); choose a new folder or delete it")
    out.mkdir(parents=True, exist_ok=True)
    return out


RUN_FILES = ("log.csv", "config.json")


def _incomplete(out: Path) -> bool:
    """Whether ``out`` holds only a run's files and its ``config.json`` says it did not finish."""
    names = {p.name for p in out.iterdir()}
    if "config.json" not in names or not names <= set(RUN_FILES):
        return False
    try:
        status = json.loads((out / "config.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return False
    return status in ("running", "interrupted", "failed")


def _write_config(out: Path | None, config: dict, status: str) -> None:
    if out is not None:
        from torchsym._io import atomic_write_text

        atomic_write_text(out / "config.json", json.dumps({**config, "status": status}, indent=2) + "\n")


# ----------------------------------------------------------------------------- train


def train(
    env_id: str,
    agent: str = "equivariant",
    steps: int = 20_000,
    seed: int = 0,
    out: str | Path | None = None,
    group: Group | str | None = None,
    eval_every: int = 1000,
    eval_episodes: int = 10,
    progress: bool = True,
    check_dynamics: bool = True,
    frame=None,
    spec=None,
    **hparams,
) -> TrainResult:
    """Train one agent on one environment and return its learning curve.

    Args:
        env_id: a gymnasium id with a symmetry spec (``"InvertedPendulum-v5"``,
            ``"CartPole-v1"``, ``"Reacher-v5"``, ...).
        agent: ``"plain"``, ``"equivariant"``, ``"augment"`` or ``"canonical"`` (see
            :mod:`torchsym.rl.sac`).
        steps: environment steps.
        seed: seed of everything in the run (see the module docstring).
        out: a new (or empty) folder for ``log.csv`` (one row per evaluation, flushed) and
            ``config.json`` (its ``status``: ``"running"``, then ``"complete"``, or
            ``"interrupted"`` / ``"failed"``); the folder of an incomplete run is reused (rerun
            in place); ``None`` writes nothing.
        group: the symmetry group (default ``spec.default_group()``, for the ``canonical`` agent
            ``spec.frame_group()``); finite, except for the ``canonical`` agent, whose frame may
            be one of SO(2) or O(2) (see :data:`CONTINUOUS_CHECK`). ``"discover"``: the group
            :func:`torchsym.discover` finds for the env (cached on disk, see
            :mod:`torchsym.rl.discovered`), a continuous one discretised with
            :data:`CONTINUOUS_CHECK` rotations for the weight-sharing agents; a ``UserWarning``
            names the elements where it differs from the spec's group, and the discovered one
            is used. ``"online"``: discovered during training from the agent's own effector
            stream and taken up in place as it is confirmed (``augment`` and ``canonical``
            agents; :mod:`torchsym.rl.online`): no exploration phase, every env step counted.
        eval_every: steps between evaluations (also one at step 0 and one at the end).
        eval_episodes: episodes per evaluation (deterministic policy, separate environment).
        progress: show a tqdm progress bar.
        check_dynamics: for every agent but ``plain``, check the group
            against the simulator first (:func:`torchsym.verify`, 8 states, horizon 5) and
            raise ``ValueError`` if the dynamics contradict an element; an approximate
            element gives a ``UserWarning``. Skipped for envs whose state cannot be set.
        frame: the ``canonical`` agent's :class:`~torchsym.nn.frames.Frame` (default
            ``frame_for(spec, group)``).
        spec: the symmetry spec: ``None``, the one registered for ``env_id``; ``"infer"``, the
            one :func:`torchsym.envs.infer_spec` finds from the simulator (cached on disk, see
            :mod:`torchsym.rl.inferred`; its group is the default group); or an
            :class:`~torchsym.envs.specs.EnvSymmetrySpec`.
        **hparams: fields of :class:`~torchsym.rl.SACConfig` (Box actions) or
            :class:`~torchsym.rl.DQNConfig` (discrete actions).

    Returns:
        A :class:`TrainResult`.
    """
    if agent not in VARIANTS:
        raise ValueError(f"agent must be one of {VARIANTS}, got {agent!r}")
    steps = _int(steps, "steps", 1)
    seed = _int(seed, "seed", 0)
    eval_every = _int(eval_every, "eval_every", 1)
    eval_episodes = _int(eval_episodes, "eval_episodes", 1)
    if not isinstance(progress, bool):
        raise ValueError(f"progress must be a bool, got {progress!r}")
    if group is not None and group not in ("discover", "online") and not isinstance(group, Group):
        raise ValueError(f"group must be a torchsym Group, 'discover', 'online' or None, got {group!r}")
    online = isinstance(group, str) and group == "online"
    if online and agent not in ONLINE_AGENTS:
        raise ValueError(f"group='online' grows the group during training, which agents {ONLINE_AGENTS} can take up "
                         f"in place; got agent={agent!r} (the equivariant layers are built for one group: use "
                         f"group='discover' for it)")
    spec_source = "registered" if spec is None else ("inferred" if isinstance(spec, str) else "given")
    spec = _get_spec(env_id, spec, progress)
    cfg = _config(bool(spec.discrete), env_id, hparams)
    spec_group = spec.frame_group() if agent == "canonical" else spec.default_group()
    if online:
        group = Group.trivial(spec.dim)  # until the stream confirms one
    elif isinstance(group, str):
        group = _discovered(env_id, agent, spec_group, progress)
    if group is None:  # a frame can use a continuous group (Reacher: O(2) rather than D8)
        group = spec_group
    # a continuous group (the canonical variant's frame can use one) is represented, and checked
    # against the dynamics, through its discretisation
    finite = group if group.is_finite or agent != "canonical" else group.discretize(CONTINUOUS_CHECK)
    obs_rep, act_rep = spec.representations(finite)
    if frame is not None and agent != "canonical":
        raise ValueError(f"frame is for agent='canonical', got it with agent={agent!r}")
    if agent == "canonical" and frame is None:
        frame = frame_for(spec, group)
    if not isinstance(check_dynamics, bool):
        raise ValueError(f"check_dynamics must be a bool, got {check_dynamics!r}")
    checks = check_dynamics and agent != "plain" and spec.state_fields is not None
    if checks and not online:
        _check_dynamics(env_id, finite, spec)
    out = _prepare_out(out)

    import gymnasium as gym

    env, eval_env = gym.make(env_id), gym.make(env_id)
    if online:
        from torchsym.envs import get_effector, wrap_effector

        env = wrap_effector(env, get_effector(env_id))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        _check_spaces(env, env_id, obs_rep, act_rep, bool(spec.discrete))
        torch.manual_seed(seed)
        learner = _make_agent(agent, env, spec, obs_rep, act_rep, cfg, seed, frame)
        watcher = None
        if online:
            watcher = OnlineGroup(env_id, spec, learner, seed=seed, continuous_check=CONTINUOUS_CHECK,
                                  check=(lambda g: _check_dynamics(env_id, g, spec)) if checks else None)
        config = {
            "env_id": env_id, "agent": agent, "steps": steps, "seed": seed,
            "group": "online" if online else group.name, "spec": spec_source,
            "group_order": None if online or not group.is_finite else group.order,
            "eval_every": eval_every, "eval_episodes": eval_episodes,
            "eval_seed": EVAL_SEED + 1000 * seed,
            "algorithm": "DQN" if spec.discrete else "SAC",
            "hparams": dataclasses.asdict(cfg),
            "parameters": {k: sum(p.numel() for p in m.parameters())
                           for k, m in learner.networks().items()},
            "torch": torch.__version__,
        }
        _write_config(out, config, "running")
        try:
            result = _loop(env, eval_env, learner, config, cfg, out, progress, watcher)
        except KeyboardInterrupt:
            _write_config(out, config, "interrupted")  # log.csv holds every evaluation so far
            raise
        except Exception:
            _write_config(out, config, "failed")
            raise
        if watcher is not None:
            config["group_events"] = result.group_events = watcher.events
            config["group_final"] = watcher.group.name
        _write_config(out, config, "complete")
        return result
    finally:
        torch.set_num_threads(threads)
        env.close()
        eval_env.close()


def _discovered(env_id: str, agent: str, spec_group: Group, progress: bool) -> Group:
    """The discovered group as the agent uses it, with a warning where it differs from the spec's."""
    import warnings

    from torchsym.rl.discovered import compare_groups, discovered_group

    try:
        group, _ = discovered_group(env_id, progress=progress)
    except (ValueError, TypeError) as exc:  # TypeError: an action space the exploration actor cannot sweep
        raise ValueError(f"group='discover' for {env_id}: {exc}") from None
    if not group.is_finite and agent != "canonical":
        group = group.discretize(CONTINUOUS_CHECK)
    differs = compare_groups(group, spec_group)
    if differs:
        warnings.warn(f"{env_id}: {differs}; training on the discovered group", stacklevel=3)
    return group


_CHECKED: dict[tuple, tuple] = {}  # key -> (the spec, which holds the id alive; approximate labels)


def _check_dynamics(env_id: str, group: Group, spec) -> None:
    """Refuse a group the dynamics contradict; warn about approximate elements (cached per
    spec object and group)."""
    import warnings

    from torchsym.envs.verify import verify

    key = (env_id, id(spec), group.elements.numpy().tobytes())
    if key not in _CHECKED:
        report = verify(env_id, group, spec=spec, num_states=8, horizon=5, progress=False)
        if report.failing:
            raise ValueError(
                f"the dynamics of {env_id} contradict {len(report.failing)} element(s) of "
                f"{group.name}: {', '.join(c.label for c in report.failing)}; train on "
                f"report.confirmed_group() from torchsym.verify, or pass check_dynamics=False"
            )
        _CHECKED[key] = (spec, [c.label for c in report.checks if c.status == "approximate"])
    approximate = _CHECKED[key][1]
    if approximate:
        warnings.warn(f"{env_id}: the symmetry is only approximate for {', '.join(approximate)} "
                      "(torchsym.verify shows the error growth)", UserWarning, stacklevel=3)


def _check_spaces(env, env_id: str, obs_rep, act_rep, discrete: bool) -> None:
    import gymnasium as gym

    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box) or obs_space.shape != (obs_rep.size,):
        raise ValueError(
            f"env_id {env_id!r}: observation space {obs_space} does not match the spec's "
            f"obs_rep of size {obs_rep.size} (train needs a flat Box observation)"
        )
    kind = gym.spaces.Discrete if discrete else gym.spaces.Box
    size = act_space.n if discrete else act_space.shape
    if not isinstance(act_space, kind) or size != (act_rep.size if discrete else (act_rep.size,)):
        raise ValueError(
            f"env_id {env_id!r}: action space {act_space} does not match the spec's act_rep "
            f"of size {act_rep.size}"
        )


def _make_agent(variant, env, spec, obs_rep, act_rep, cfg, seed, frame=None):
    offset = np.asarray(spec.obs_offset, dtype=np.float64)
    if spec.discrete:
        return DQN(variant, obs_rep, act_rep, cfg, offset=offset, seed=seed, frame=frame)
    space = env.action_space
    return SAC(variant, obs_rep, act_rep, space.low, space.high, cfg, offset=offset, seed=seed, frame=frame)


def _loop(env, eval_env, agent, config: dict, cfg, out: Path | None, progress: bool,
          watcher: OnlineGroup | None = None) -> TrainResult:
    """Act, store, update; evaluate every ``eval_every`` steps into the log; with a ``watcher``
    (``group="online"``), feed it the effector stream and let it grow the agent's group."""
    steps, seed, eval_every = config["steps"], config["seed"], config["eval_every"]
    buffer = ReplayBuffer(cfg.buffer_size, env.observation_space.shape[0],
                          None if config["algorithm"] == "DQN" else env.action_space.shape[0],
                          seed=seed)
    loop = EnvLoop(env, buffer, seed, on_point=None if watcher is None else watcher.record)

    def run_eval() -> np.ndarray:
        nets = list(agent.networks().values())
        for net in nets:
            net.eval()  # equivariant layers cache their expanded weights in eval mode
        try:
            return evaluate(eval_env, agent.greedy, config["eval_episodes"], config["eval_seed"])
        finally:
            for net in nets:
                net.train()

    log = CsvLog(out / "log.csv" if out is not None else None)
    bar = progress_bar(total=steps, progress=progress, leave=False,
                       desc=f"{config['env_id']} {config['agent']} seed={seed}")
    start, cpu_start = time.perf_counter(), time.process_time()
    eval_time, eval_cpu, recent, last_t, last_step = 0.0, 0.0, [], start, 0
    try:
        for step in range(steps + 1):
            if step % eval_every == 0 or step == steps:
                t0, c0 = time.perf_counter(), time.process_time()
                returns = run_eval()
                now = time.perf_counter()
                eval_time += now - t0
                eval_cpu += time.process_time() - c0
                log.write(step=step, episode=loop.episodes, eval_return=float(returns.mean()),
                          eval_std=float(returns.std()),
                          train_return=float(np.mean(recent)) if recent else None,
                          wall_time=now - start,
                          steps_per_s=(step - last_step) / max(1e-9, t0 - last_t))
                recent, last_t, last_step = [], now, step
                bar.set_postfix(eval_return=f"{returns.mean():.1f}")
            if step == steps:
                break
            if step < cfg.learning_starts:
                action = env.action_space.sample()
            else:
                action = agent.explore(loop.obs, step)
            finished = loop.step(action)
            if finished is not None:
                recent.append(finished)
            if watcher is not None:
                before = watcher.group
                watcher.after_step(step + 1)
                if watcher.group is not before:
                    bar.set_postfix(group=watcher.group.name)
            if step + 1 >= cfg.learning_starts:
                for _ in range(cfg.updates_per_step):
                    agent.update(buffer.sample(cfg.batch_size))
            if (step + 1) % 100 == 0:
                bar.update(100)
    finally:
        bar.close()
        log.close()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start - eval_cpu
    curve_steps = np.array([r["step"] for r in log.rows])
    curve = np.array([r["eval_return"] for r in log.rows])
    return TrainResult(curve_steps, curve, log.rows, config, wall, wall - eval_time, agent, cpu)
