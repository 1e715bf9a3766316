"""Check a symmetry against the simulator: does :math:`g` commute with the dynamics?

Discovery only tests the *set* of end-effector points (paper Sec. III-B). A symmetry an agent can
rely on must also commute with the dynamics: for states :math:`s` and action sequences
:math:`a_1, \\dots, a_T`,

.. math:: \\mathrm{step}(g \\cdot s,\\ g \\cdot a) = g \\cdot \\mathrm{step}(s, a),
          \\qquad r(g \\cdot s, g \\cdot a) = r(s, a).

:func:`verify` samples states by running random actions from seeded resets, sets the simulator
to :math:`g \\cdot s` (MuJoCo ``qpos``/``qvel``; CartPole's ``state``), rolls out the mirrored
action sequence and measures, at every step of the horizon, the largest observation error
:math:`\\|g \\cdot o_t - o'_t\\|_\\infty` and the reward error. Each element is classed

* ``exact``: every error over the whole horizon is below ``atol``;
* ``approximate``: not exact, but the one-step observation error and every reward error are
  below ``approx_atol`` (a slightly broken symmetry, such as InvertedPendulum's tilted pole,
  whose mirror trajectories drift apart until one of them may end a step earlier: a
  termination mismatch after the first step is allowed, and the reward of that step is not
  compared);
* ``fails``: the one-step error or a reward disagrees, or one of the pair ends at the first step.

Errors are compared in observation space, so angles need no wrapping.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
import torch

from torchsym._io import atomic_write, atomic_write_text
from torchsym._progress import progress_bar
from torchsym.groups.group import Group
from torchsym.transforms import element_label

from .specs import EnvSymmetrySpec, get_spec

__all__ = ["ElementCheck", "DynamicsReport", "check_maps", "verify"]

STATUSES = ("exact", "approximate", "fails")


@dataclass
class ElementCheck:
    """The dynamics check of one group element.

    Attributes:
        index: the element's index in ``group.elements``.
        label: a short description (``"mirror line 90 deg"``).
        status: ``"exact"``, ``"approximate"`` or ``"fails"``.
        max_error: largest observation error over all states and steps.
        one_step_error: largest observation error after the first step.
        median_error: median over states of the error at the last step reached.
        reward_error: largest reward difference.
        termination_mismatches: rollouts where exactly one of the pair terminated.
        growth_median, growth_max: ``(horizon,)`` median / max error at each step (NaN where no
            rollout was still alive).
        reward_terms: the ``reward_*`` entries of the env's ``info`` the element changes.
    """

    index: int
    label: str
    status: str
    max_error: float
    one_step_error: float
    median_error: float
    reward_error: float
    termination_mismatches: int
    growth_median: list[float]
    growth_max: list[float]
    reward_terms: list[str] = field(default_factory=list)


@dataclass
class DynamicsReport:
    """What :func:`verify` found: one :class:`ElementCheck` per group element."""

    env_id: str
    group: Group
    checks: list[ElementCheck]
    params: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Whether no element fails (approximate elements pass)."""
        return all(c.status != "fails" for c in self.checks)

    @property
    def failing(self) -> list[ElementCheck]:
        return [c for c in self.checks if c.status == "fails"]

    def confirmed_group(self, *, allow_approximate: bool = True) -> Group:
        """The largest subgroup all of whose elements passed.

        The passing elements are closed under composition when the dynamics are a group action;
        if they are not (noise near the tolerance), elements are dropped, largest error first,
        until they are.
        """
        ok = {"exact", "approximate"} if allow_approximate else {"exact"}
        keep = sorted((c for c in self.checks if c.status in ok), key=lambda c: c.max_error)
        els = self.group.elements
        while keep:
            idx = [c.index for c in keep]
            sub = Group.from_matrices(els[idx]) if len(idx) > 1 else Group.trivial(self.group.dim)
            if sub.order == len(idx) or len(idx) == 1:
                return sub
            keep = keep[:-1]
        return Group.trivial(self.group.dim)

    def to_dict(self) -> dict:
        return {
            "env_id": self.env_id,
            "group": self.group.to_dict(),
            "passed": self.passed,
            "params": self.params,
            "checks": [c.__dict__ for c in self.checks],
        }

    def save(self, path):
        """Write the report as JSON (atomically)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=True))

    def __str__(self) -> str:
        p = self.params
        lines = [
            f"DynamicsReport: {self.env_id}, group {self.group.name} (order {self.group.order}); "
            f"{p.get('num_states')} states x horizon {p.get('horizon')}; exact < {p.get('atol'):g}, "
            f"approximate: one-step < {p.get('approx_atol'):g}",
            f"  {'element':<34} {'status':<12} {'1-step':>9} {'max':>9} {'median@T':>9} "
            f"{'reward':>9} {'term':>4}",
        ]
        for c in self.checks:
            flag = "  <-- FAILS" if c.status == "fails" else ""
            lines.append(
                f"  {c.label:<34} {c.status:<12} {c.one_step_error:9.2e} {c.max_error:9.2e} "
                f"{c.median_error:9.2e} {c.reward_error:9.2e} {c.termination_mismatches:>4}{flag}"
            )
        worst = max(self.checks, key=lambda c: c.max_error)
        growth = ", ".join("-" if math.isnan(v) else f"{v:.1e}" for v in worst.growth_median)
        lines.append(f"  error growth of {worst.label} (median per step): {growth}")
        lines.append(f"  {'passed' if self.passed else 'FAILED'}; confirmed group: "
                     f"{self.confirmed_group().name}")
        return "\n".join(lines)

    def plot(self, path, *, dpi: int = 110):
        """Error growth over the horizon, one line per non-identity element (log scale)."""
        from torchsym.plotting import _pyplot

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        steps = np.arange(1, self.params["horizon"] + 1)
        for c in self.checks:
            if c.label == "identity":
                continue
            y = np.maximum(np.asarray(c.growth_median, dtype=float), 1e-16)
            ax.semilogy(steps, y, marker="o", ms=3, lw=1, label=f"{c.label} ({c.status})")
        ax.axhline(self.params["atol"], color="k", ls="--", lw=0.8, label="exact tolerance")
        ax.set_xlabel("step")
        ax.set_ylabel("median |g.o - o'| (inf-norm)")
        ax.set_title(f"{self.env_id}: dynamics check of {self.group.name}", fontsize=9)
        ax.legend(fontsize=5, loc="best")
        fig.tight_layout()
        try:
            return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
        finally:
            plt.close(fig)


# ----------------------------------------------------------------------------- simulator access


class _Sim:
    """Get/set the full state of a MuJoCo env or CartPole, and step it without wrappers."""

    def __init__(self, env, env_id: str):
        self.env, self.raw = env, env.unwrapped
        self.mujoco = hasattr(self.raw, "set_state") and hasattr(self.raw, "data")
        if not self.mujoco and not hasattr(self.raw, "state"):
            raise ValueError(f"only the state of MuJoCo envs and of envs with a `state` array "
                             f"(CartPole) can be set; {env_id} is {type(self.raw).__name__}")

    def get(self) -> np.ndarray:
        if self.mujoco:
            return np.concatenate([self.raw.data.qpos, self.raw.data.qvel]).astype(np.float64)
        return np.asarray(self.raw.state, dtype=np.float64).copy()

    def set(self, state: np.ndarray) -> np.ndarray:
        """Set the state and return the observation it gives."""
        if self.mujoco:
            nq = self.raw.model.nq
            self.raw.data.qacc_warmstart[:] = 0  # no memory of the previous rollout
            self.raw.set_state(state[:nq], state[nq:])
            return np.asarray(self.raw._get_obs(), dtype=np.float64)
        self.raw.state = np.asarray(state, dtype=np.float64).copy()
        self.raw.steps_beyond_terminated = None
        return np.asarray(self.raw.state, dtype=np.float64).copy()

    def step(self, action):
        obs, reward, terminated, _, info = self.raw.step(action)
        terms = {k: v for k, v in info.items() if k.startswith("reward") and np.ndim(v) == 0}
        return np.asarray(obs, dtype=np.float64), float(reward), bool(terminated), terms


def _rollout(sim: _Sim, state, actions):
    """Observations ``(T+1, n)``, rewards ``(T,)``, the steps taken, whether the last one
    terminated, and the ``reward_*`` terms of each step's info."""
    obs = [sim.set(state)]
    rewards, infos, ended = [], [], False
    for a in actions:
        o, r, ended, terms = sim.step(a)
        obs.append(o)
        rewards.append(r)
        infos.append(terms)
        if ended:
            break
    return np.array(obs), np.array(rewards), len(rewards), ended, infos


def _sample_states(env, sim: _Sim, rng: np.random.Generator, n: int, warmup: int, seed: int):
    states = []
    for i in range(n):
        env.reset(seed=seed + i)
        for _ in range(int(rng.integers(0, warmup + 1))):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset(seed=seed + 10_000 + i)
        states.append(sim.get())
    return states


def _check_args(num_states, horizon, atol, approx_atol, seed):
    for name, v in (("num_states", num_states), ("horizon", horizon)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    for name, v in (("atol", atol), ("approx_atol", approx_atol)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise ValueError(f"{name} must be a number > 0, got {v!r}")
    if approx_atol < atol:
        raise ValueError(f"approx_atol ({approx_atol}) must be >= atol ({atol})")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an int, got {seed!r}")


def verify(
    env_id: str,
    group: Group | None = None,
    *,
    spec: EnvSymmetrySpec | None = None,
    num_states: int = 32,
    horizon: int = 10,
    warmup: int = 20,
    atol: float = 1e-6,
    approx_atol: float = 1e-2,
    seed: int = 0,
    progress: bool = True,
) -> DynamicsReport:
    """Check every element of ``group`` against ``env_id``'s dynamics.

    Args:
        env_id: an env whose state can be set (the MuJoCo envs and CartPole-v1).
        group: a finite group in the env's workspace dimension (discretise a continuous one);
            default: the spec's :meth:`~torchsym.envs.specs.EnvSymmetrySpec.default_group`.
        spec: the spec to check (default: the one registered for ``env_id``,
            :func:`torchsym.envs.specs.get_spec`), e.g. one :func:`torchsym.envs.infer_spec` made.
        num_states: sampled start states; each gets one random action sequence.
        horizon: steps per rollout (the error growth is reported per step).
        warmup: up to this many random steps after a seeded reset to sample a state.
        atol: largest observation / reward error of an ``exact`` element.
        approx_atol: largest one-step error of an ``approximate`` element.
        seed: seeds the resets, the warm-up and the action sequences.
        progress: show a tqdm bar over the elements.

    Returns:
        A :class:`DynamicsReport`; ``print`` it for the table, ``.confirmed_group()`` for the
        subgroup the dynamics confirm.

    Raises:
        ValueError: unknown env, a spec field that is not a representation of ``group``, a spec
            without a state map (FetchPush), bad arguments.
    """
    _check_args(num_states, horizon, atol, approx_atol, seed)
    if spec is None:
        spec = get_spec(env_id)
    elif not isinstance(spec, EnvSymmetrySpec):
        raise TypeError(f"spec must be an EnvSymmetrySpec, got {type(spec).__name__}")
    group = spec.default_group() if group is None else group
    if not isinstance(group, Group):
        raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
    spec.representations(group)  # every field a homomorphism of this group, or ValueError
    if spec.state_fields is None:
        raise ValueError(f"verify() cannot check {env_id}: {spec.no_state_reason}")

    def maps(k):
        g = group.elements[k]
        return (lambda s: spec.transform_state(g, s), lambda a: spec.transform_action(group, k, a),
                lambda o: spec.transform_obs(group, k, o))

    checks = check_maps(env_id, [group.elements[k] for k in range(group.order)],
                        [maps(k) for k in range(group.order)], num_states=num_states,
                        horizon=horizon, warmup=warmup, atol=atol, approx_atol=approx_atol,
                        seed=seed, progress=progress, discrete=spec.discrete)
    params = {"num_states": num_states, "horizon": horizon, "warmup": warmup, "atol": atol,
              "approx_atol": approx_atol, "seed": seed}
    return DynamicsReport(env_id, group, checks, params)


def check_maps(env_id: str, elements, maps, *, num_states: int = 32, horizon: int = 10,
               warmup: int = 20, atol: float = 1e-6, approx_atol: float = 1e-2, seed: int = 0,
               progress: bool = True, discrete: bool = False) -> list[ElementCheck]:
    """The dynamics check of explicit maps: ``maps[k] = (state_fn, action_fn, obs_fn)`` for the
    workspace element ``elements[k]`` (the engine of :func:`verify`; arguments as there).

    Each :class:`ElementCheck` also names, in ``reward_terms``, the ``reward_*`` entries of the
    env's ``info`` that the element changes (why a symmetry of the dynamics is not one of the
    task: Swimmer's forward reward under a turn)."""
    from .actor import make_env

    env = make_env(env_id)
    try:
        sim = _Sim(env, env_id)
        rng = np.random.default_rng(seed)
        env.action_space.seed(seed)
        states = _sample_states(env, sim, rng, num_states, warmup, seed)
        plans = [[env.action_space.sample() for _ in range(horizon)] for _ in states]
        refs = [_rollout(sim, s, p) for s, p in zip(states, plans)]
        checks = []
        bar = progress_bar(range(len(elements)), progress=progress, desc=f"verify {env_id}", leave=False)
        for k in bar:
            state_fn, action_fn, obs_fn = maps[k]
            errs = np.full((num_states, horizon), np.nan)
            reward_err, ends_first, mismatches, terms = 0.0, False, 0, {}
            for i, (s, plan, (obs, rew, steps, ended, info)) in enumerate(zip(states, plans, refs)):
                gplan = [action_fn(a) for a in plan]
                if not discrete:
                    gplan = [np.asarray(a, dtype=env.action_space.dtype) for a in gplan]
                gobs, grew, gsteps, gended, ginfo = _rollout(sim, state_fn(s), gplan)
                n = min(steps, gsteps)
                mismatch = (steps, ended) != (gsteps, gended)
                mapped = obs_fn(obs[1 : n + 1])
                errs[i, :n] = np.abs(mapped - gobs[1 : n + 1]).max(-1)
                # the step where only one of the pair ends is a termination mismatch, its reward
                # (0 against 1 for a survival bonus) not a reward error
                m = n - 1 if mismatch else n
                if m:
                    reward_err = max(reward_err, float(np.abs(rew[:m] - grew[:m]).max()))
                    for key in info[0]:
                        diff = max(abs(float(a[key]) - float(b[key])) for a, b in zip(info[:m], ginfo[:m]))
                        terms[key] = max(terms.get(key, 0.0), diff)
                if mismatch and n == 1:
                    ends_first = True  # one of the pair ended at the first step
                mismatches += int(mismatch)
            check = _classify(k, elements[k], errs, reward_err, ends_first, mismatches, atol, approx_atol)
            check.reward_terms = sorted(key for key, d in terms.items() if d > approx_atol)
            checks.append(check)
    finally:
        env.close()
    return checks


def _classify(k, g, errs, reward_err, ends_first, mismatches, atol, approx_atol) -> ElementCheck:
    # An approximate symmetry's pair drifts apart over the horizon, and near a termination
    # boundary (InvertedPendulum's |theta| = 0.2) one of them may end a step before the other:
    # allowed, except at the first step.
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            growth_median = np.nanmedian(errs, 0)
            growth_max = np.nanmax(errs, 0)
    last = np.array([row[~np.isnan(row)][-1] for row in errs if (~np.isnan(row)).any()])
    max_err = float(np.nanmax(errs)) if np.isfinite(errs).any() else 0.0
    one = float(np.nanmax(errs[:, 0])) if np.isfinite(errs[:, 0]).any() else 0.0
    if max_err <= atol and reward_err <= atol and mismatches == 0:
        status = "exact"
    elif one <= approx_atol and reward_err <= approx_atol and not ends_first:
        status = "approximate"
    else:
        status = "fails"
    return ElementCheck(
        index=k, label=element_label(torch.as_tensor(g)), status=status, max_error=max_err,
        one_step_error=one, median_error=float(np.median(last)) if last.size else 0.0,
        reward_error=reward_err, termination_mismatches=mismatches,
        growth_median=[float(v) for v in growth_median], growth_max=[float(v) for v in growth_max],
    )
