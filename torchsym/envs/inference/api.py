"""``infer_spec``: how a workspace group acts on an environment's state, observation and action.

For each candidate element :math:`g` of the workspace:

1. **State map.** MuJoCo envs: read off the model's kinematic tree (:mod:`.model`): the image
   of every body, joint and actuator under the world isometry :math:`G` that embeds :math:`g`.
   Envs whose state is one plain array (CartPole): a search over signed permutations of it,
   pruned by an exploration buffer's marginals and by the effector (:mod:`.arrays`).
2. **Observation map.** Fitted (:mod:`.fit`) on pairs of observations after one step from
   :math:`s` with :math:`a` and from :math:`g \\cdot s` with :math:`g \\cdot a`.
3. **Check.** The maps are checked against the simulator over a horizon, as
   :func:`torchsym.verify` checks a spec (the same engine): ``exact``, ``approximate`` or
   ``fails``, and which ``reward_*`` term of the env's ``info`` an element changes.

The elements that pass form the largest subgroup whose elements all pass; the spec built from
their maps (one field over the whole observation, one over the action, one over the state, of
the :func:`~torchsym.envs.specs.tabulated` kind) is an
:class:`~torchsym.envs.specs.EnvSymmetrySpec` like the built-in ones.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from torchsym._io import atomic_write_text
from torchsym._progress import progress_bar
from torchsym.groups.group import Group
from torchsym.transforms import element_label

from ..specs import EnvSymmetrySpec, Field, register_spec, tabulated
from ..verify import _Sim, _sample_states, check_maps
from .arrays import search_array_map
from .fit import affine_fit, common_origin
from .model import NoStateMap, StateMap, state_map

__all__ = ["ElementInference", "SpecInference", "infer_spec"]

_DTYPE = torch.float64


@dataclass
class ElementInference:
    """What :func:`infer_spec` found for one candidate element.

    Attributes:
        label: the element (``"mirror line 0 deg"``).
        element: its ``(d, d)`` workspace matrix.
        status: ``exact`` / ``approximate`` / ``fails`` (the simulator's verdict, as
            :func:`torchsym.verify`), or ``no map`` (no state map exists).
        reason: why it was dropped (empty when kept).
        kept: whether it is in the inferred group.
        pairs: how the joints map (``"hip_1 -> hip_4 (-)"``).
        one_step_error, max_error, reward_error: the simulator check's errors (NaN: not run).
        state_matrix, state_offset, action_map, obs_matrix, obs_offset: the maps
            (``action_map`` a matrix for Box actions, a permutation list for Discrete ones).
        undetermined: observation components that never varied in the samples the map was
            fitted on: their rows are a guess (left in place), which the simulator check only
            tests where they vary.
    """

    label: str
    element: list
    status: str
    reason: str = ""
    kept: bool = False
    pairs: list = field(default_factory=list)
    one_step_error: float = float("nan")
    max_error: float = float("nan")
    reward_error: float = float("nan")
    state_matrix: list | None = None
    state_offset: list | None = None
    action_map: list | None = None
    obs_matrix: list | None = None
    obs_offset: list | None = None
    undetermined: list = field(default_factory=list)


@dataclass
class SpecInference:
    """The result of :func:`infer_spec`: the inferred group and spec, and every candidate's fate.

    ``print`` it for the table; ``.spec`` is the :class:`EnvSymmetrySpec`; ``save``/``load``
    round-trip it through JSON; ``register()`` makes it the env's spec
    (:func:`torchsym.envs.get_spec`).
    """

    env_id: str
    dim: int
    group: Group
    elements: list
    obs_size: int
    act_size: int
    state_size: int
    discrete: bool
    obs_origin: list
    seconds: float
    params: dict = field(default_factory=dict)

    @property
    def kept(self) -> list[ElementInference]:
        return [e for e in self.elements if e.kept]

    @property
    def dropped(self) -> list[ElementInference]:
        return [e for e in self.elements if not e.kept]

    @property
    def spec(self) -> EnvSymmetrySpec:
        """The inferred :class:`EnvSymmetrySpec` of :attr:`group`."""
        kept = self.kept
        els = np.stack([np.asarray(e.element) for e in kept])
        group = self.group

        def table(attr, offsets=None):
            return np.stack([np.asarray(getattr(e, attr)) for e in kept]), (
                None if offsets is None else np.stack([np.asarray(getattr(e, offsets)) for e in kept]))

        obs, _ = table("obs_matrix")
        state, state_off = table("state_matrix", "state_offset")
        obs_field = Field("observation", tuple(range(self.obs_size)), tabulated(els, obs, name="observation"))
        state_field = Field("state", tuple(range(self.state_size)),
                            tabulated(els, state, offsets=state_off, name="state"))
        kwargs = {}
        if self.discrete:
            perms = [list(map(int, e.action_map)) for e in kept]

            def permutation(g, perms=perms):
                return perms[_index_of(els, g)]

            kwargs["action_permutation"] = permutation
        else:
            act, _ = table("action_map")
            kwargs["act_fields"] = (Field("action", tuple(range(self.act_size)), tabulated(els, act, name="action")),)
        return EnvSymmetrySpec(
            self.env_id, self.dim, (obs_field,), self.obs_size, act_size=self.act_size,
            state_fields=(state_field,), state_size=self.state_size,
            default_group_fn=lambda: group, obs_origin=np.asarray(self.obs_origin, dtype=np.float64),
            notes=f"inferred by torchsym.envs.infer_spec: {group.name} from {len(self.elements)} candidates",
            **kwargs,
        )

    def register(self) -> EnvSymmetrySpec:
        """Register :attr:`spec` for :attr:`env_id` (replacing a built-in one) and return it."""
        spec = self.spec
        register_spec(self.env_id, spec)
        return spec

    def to_dict(self) -> dict:
        return {
            "env_id": self.env_id, "dim": self.dim, "group": self.group.to_dict(),
            "obs_size": self.obs_size, "act_size": self.act_size, "state_size": self.state_size,
            "discrete": self.discrete, "obs_origin": self.obs_origin, "seconds": self.seconds,
            "params": self.params, "elements": [e.__dict__ for e in self.elements],
        }

    def save(self, path):
        """Write the inference as JSON (atomically); :meth:`load` reads it back."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=True))

    @classmethod
    def load(cls, path) -> "SpecInference":
        """Read a file written by :meth:`save` (``ValueError`` naming ``path`` if it is not one)."""
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"{path} is a directory, not an infer_spec file")
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise ValueError(f"{path} is not an infer_spec file (corrupt JSON: {type(exc).__name__})") from None
        try:
            elements = [ElementInference(**e) for e in d["elements"]]
            return cls(d["env_id"], int(d["dim"]), Group.from_dict(d["group"]), elements,
                       int(d["obs_size"]), int(d["act_size"]), int(d["state_size"]), bool(d["discrete"]),
                       list(d["obs_origin"]), float(d["seconds"]), dict(d.get("params", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path} is not an infer_spec file: {exc}") from None

    def __str__(self) -> str:
        lines = [f"SpecInference: {self.env_id}: {self.group.name} (order {self.group.order}) from "
                 f"{len(self.elements)} candidates in {self.seconds:.1f} s",
                 f"  {'element':<34} {'status':<12} {'1-step':>9} {'max':>9} {'reward':>9}  why dropped"]
        for e in self.elements:
            mark = "kept" if e.kept else e.reason
            lines.append(f"  {e.label:<34} {e.status:<12} {e.one_step_error:9.2e} {e.max_error:9.2e} "
                         f"{e.reward_error:9.2e}  {mark}")
        for e in self.kept:
            if e.pairs and e.label != "identity":
                lines.append(f"  {e.label}: " + "; ".join(e.pairs))
            if e.undetermined:
                lines.append(f"  {e.label}: observation components {e.undetermined} never varied in the "
                             "samples; their map is a guess")
        return "\n".join(lines)


def _index_of(els: np.ndarray, g) -> int:
    g = np.asarray(g.detach().cpu().numpy() if isinstance(g, torch.Tensor) else g, dtype=np.float64)
    err = np.abs(els - g).reshape(len(els), -1).max(1)
    k = int(np.argmin(err))
    if err[k] > 1e-6:
        raise ValueError(f"no inferred map for the element {np.round(g, 4).tolist()}")
    return k


# ----------------------------------------------------------------------------- the search


def _planar_normal(model) -> int | None:
    """The world axis every hinge turns about and every slide is perpendicular to, if any."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if any(t in (0, 1) for t in model.jnt_type):
        return None
    for n in (2, 1, 0):
        ok = True
        for j in range(model.njnt):
            a = data.xaxis[j]
            along = abs(a[n]) > 1 - 1e-9
            across = abs(a[n]) < 1e-9
            if (model.jnt_type[j] == 3 and not along) or (model.jnt_type[j] == 2 and not across):
                ok = False
                break
        if ok:
            return n
    return None


def _candidates(dim: int) -> Group:
    """The elements tried when no group is given: D8 (O(2) in 45-degree steps) in 2-D, the 48
    signed permutations (Oh) in 3-D."""
    return Group.o2().discretize(8) if dim == 2 else Group.octahedral(full=True)


def _embedding(n: int | None, dim: int, env_id: str):
    """``g -> G``: a ``dim``-D workspace element as a world isometry of the model, whose plane
    (if planar) has the world axis ``n`` as its normal."""
    if dim == 3:
        return lambda g: np.asarray(g, dtype=np.float64)
    if n is None:
        raise ValueError(f"a 2-D group needs a planar model, but {env_id}'s joints do not all move in "
                         "one coordinate plane; pass a 3-D group")
    axes = [i for i in range(3) if i != n]

    def embed(g):
        G = np.eye(3)
        G[np.ix_(axes, axes)] = np.asarray(g, dtype=np.float64)
        return G

    return embed


def _check_args(env_id, group, num_states, horizon, seed, rtol):
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a gymnasium id string, got {env_id!r}")
    if not (group is None or isinstance(group, Group)):
        raise TypeError(f"group must be None or a torchsym Group, got {type(group).__name__}")
    if isinstance(group, Group) and not group.is_finite:
        raise ValueError(f"group {group.name} is continuous: pass group.discretize(n)")
    for name, v, lo in (("num_states", num_states, 1), ("horizon", horizon, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f"{name} must be an int >= {lo}, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**31:
        raise ValueError(f"seed must be an int in [0, 2**31), got {seed!r}")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")


def infer_spec(
    env_id: str,
    group: Group | None = None,
    *,
    num_states: int = 32,
    horizon: int = 10,
    origin=None,
    seed: int = 0,
    rtol: float = 1e-2,
    atol: float = 1e-6,
    approx_atol: float = 1e-2,
    progress: bool = True,
) -> SpecInference:
    """Infer how ``group`` acts on ``env_id``'s state, observation and action, from the simulator.

    Args:
        env_id: a MuJoCo env (gymnasium's, gymnasium-robotics') or one whose state is a plain
            array ``env.unwrapped.state`` with a registered effector (CartPole-v1).
        group: the finite workspace group to lift; ``None`` tries every element of D8 (2-D: a
            planar model, or an array env's 2-D effector) or of Oh (3-D), keeping the largest
            subgroup that passes. Discovery's group: ``torchsym.discover(env_id).group``
            (discretised when continuous).
        num_states: start states of the simulator check (and a quarter of the pairs the
            observation map is fitted on, at least twice the observation's size).
        horizon: steps per check rollout.
        origin: the world point the isometries fix (default: the world origin).
        seed: seeds the sampled states and actions.
        rtol: tolerance of the geometric comparisons (relative; they only prune).
        atol, approx_atol: the simulator's ``exact`` / ``approximate`` thresholds (as
            :func:`torchsym.verify`).
        progress: a progress bar over the candidates.

    Returns:
        A :class:`SpecInference`; ``.spec`` is an :class:`~torchsym.envs.specs.EnvSymmetrySpec`
        for ``.group``, which :func:`torchsym.verify` checks as a built-in one.

    Raises:
        ValueError / TypeError: bad arguments, an env whose state cannot be set, a 2-D group for a
            non-planar model.
    """
    _check_args(env_id, group, num_states, horizon, seed, rtol)
    seed = int(seed)
    start = time.perf_counter()
    from ..effectors import get_effector, registered_effectors
    from ..actor import make_env

    env = make_env(env_id)
    try:
        model = _mujoco_model(env)
        if model is not None:
            # The tree decides first: a model with no image (FetchPush's arm) needs no simulator
            # access, and gymnasium-robotics envs cannot be set to a state (mocap-driven arms).
            normal = _planar_normal(model)
            dim = group.dim if group is not None else (2 if normal is not None else 3)
            embed = _embedding(normal, dim, env_id)
            candidates = group if group is not None else _candidates(dim)
            found = {}
            for k in range(candidates.order):
                try:
                    found[k] = state_map(model, embed(candidates.elements[k].numpy()), origin=origin, rtol=rtol)
                except NoStateMap as exc:
                    found[k] = exc
            if not any(isinstance(v, StateMap) and not v.is_identity for v in found.values()):
                return _without_simulator(env_id, dim, candidates, found, env, start, seed, rtol, origin)
        elif env_id not in registered_effectors():
            raise ValueError(f"{env_id} has no MuJoCo model and no registered effector: register one "
                             "(torchsym.envs.register_effector) to tie its state to a workspace")
        try:
            sim = _Sim(env, env_id)
        except ValueError as exc:
            mapped = [element_label(candidates.elements[k]) for k, v in found.items()
                      if isinstance(v, StateMap) and not v.is_identity] if model is not None else []
            raise ValueError(f"{env_id}: the model has state maps for {', '.join(mapped)}, but the "
                             f"simulator check cannot run: {exc}" if mapped else str(exc)) from None
        if model is not None and hasattr(env.observation_space, "spaces"):
            raise ValueError(f"{env_id} has a Dict observation ({sorted(env.observation_space.spaces)}): "
                             "inferring its map needs a flat one (gymnasium.wrappers.FlattenObservation "
                             "in a registered id)")
        rng = np.random.default_rng(seed)
        env.action_space.seed(seed)
        if not sim.mujoco:
            effector = get_effector(env_id)
            dim = int(getattr(effector, "dim", len(effector.point(env, env.reset(seed=seed)[0]))))
            if group is not None and group.dim != dim:
                raise ValueError(f"group {group.name} is {group.dim}-D, but {env_id}'s effector is {dim}-D")
            candidates = group if group is not None else _candidates(dim)
        states = _sample_states(env, sim, rng, max(4 * num_states, 256), 20, seed)
        if sim.mujoco:
            states += _at_the_limits(sim.raw.model, states, rng)
        discrete = hasattr(env.action_space, "n")
        act_size = int(env.action_space.n) if discrete else int(env.action_space.shape[0])
        obs_size = int(np.asarray(sim.set(states[0])).size)

        def effector_fn(s):
            obs = sim.set(s)
            return np.asarray(effector.point(env, obs), dtype=np.float64)

        results, maps = [], {}
        bar = progress_bar(range(candidates.order), progress=progress, desc=f"infer {env_id}", leave=False)
        for k in bar:
            g = candidates.elements[k].numpy()
            res = ElementInference(element_label(candidates.elements[k]), g.tolist(), "no map")
            results.append(res)
            try:
                if sim.mujoco:
                    sm = found[k]
                    if isinstance(sm, NoStateMap):
                        raise sm
                    S, b, amap, res.pairs = sm.state_matrix, sm.state_offset, sm.ctrl_matrix, sm.pairs
                else:
                    S, amap = search_array_map(sim, effector_fn, g, np.stack(states), env.action_space, rng)
                    b = np.zeros(len(S))
            except NoStateMap as exc:
                res.reason = f"no state map: {exc}"
                continue
            fit = _fit_obs(sim, env, states, S, b, amap, discrete, rng, obs_size)
            res.state_matrix, res.state_offset = S.tolist(), b.tolist()
            res.action_map = [int(i) for i in amap] if discrete else np.asarray(amap).tolist()
            if fit is None:
                res.status, res.reason = "fails", "the observation after a step is not a linear image of the original's"
                continue
            res.obs_matrix, res.obs_offset = fit[0].tolist(), fit[1].tolist()
            res.undetermined = fit[2]
            maps[k] = _element_fns(S, b, amap, fit[0], fit[1], discrete)
    finally:
        env.close()

    order = sorted(maps)
    checks = check_maps(env_id, [candidates.elements[k] for k in order], [maps[k] for k in order],
                        num_states=num_states, horizon=horizon, atol=atol, approx_atol=approx_atol,
                        seed=seed + 1, progress=progress, discrete=discrete)
    for k, c in zip(order, checks):
        res = results[k]
        res.status, res.one_step_error, res.max_error, res.reward_error = (
            c.status, c.one_step_error, c.max_error, c.reward_error)
        if c.status == "fails":
            res.reason = _why_fails(c, approx_atol)
    kept_group = _largest_subgroup(candidates, results)
    for k, res in enumerate(results):
        if res.status in ("exact", "approximate") and not _in(kept_group.elements, candidates.elements[k]):
            res.reason = res.reason or f"not in the largest subgroup that passes ({kept_group.name})"
        res.kept = res.status in ("exact", "approximate") and not res.reason
    kept = [r for r in results if r.kept]
    origin_obs, err = common_origin([np.asarray(r.obs_matrix) for r in kept], [np.asarray(r.obs_offset) for r in kept])
    # the observation maps of the kept elements act about one point (an affine group action)
    if err > approx_atol * max(1.0, float(np.abs(origin_obs).max(initial=0.0))):
        raise RuntimeError(f"the inferred observation maps of {env_id} share no fixed point (error {err:.2g})")
    seconds = time.perf_counter() - start
    params = {"num_states": num_states, "horizon": horizon, "seed": seed, "rtol": rtol, "atol": atol,
              "approx_atol": approx_atol, "origin": None if origin is None else np.asarray(origin).tolist(),
              "candidates": candidates.name}
    return SpecInference(env_id, dim, kept_group, results, obs_size, act_size, len(states[0]), discrete,
                         origin_obs.tolist(), seconds, params)


def _mujoco_model(env):
    """The env's ``mujoco.MjModel``, or ``None`` for an env without one (CartPole)."""
    model = getattr(env.unwrapped, "model", None)
    if model is None:
        return None
    import mujoco

    return model if isinstance(model, mujoco.MjModel) else None


def _without_simulator(env_id, dim, candidates, found, env, start, seed, rtol, origin) -> SpecInference:
    """Only the identity has a state map: the group is trivial, and every other element says why."""
    results = []
    for k in range(candidates.order):
        e = candidates.elements[k]
        v = found[k]
        res = ElementInference(element_label(e), e.numpy().tolist(), "no map")
        if isinstance(v, NoStateMap):
            res.reason = f"no state map: {v}"
        results.append(res)
    ident = results[candidates.identity_index]
    space = env.observation_space
    obs_size = int(sum(np.prod(s.shape) for s in space.spaces.values())) if hasattr(space, "spaces") else int(np.prod(space.shape))
    discrete = hasattr(env.action_space, "n")
    act_size = int(env.action_space.n) if discrete else int(env.action_space.shape[0])
    model = env.unwrapped.model
    n = int(model.nq + model.nv)
    ident.status, ident.kept = "exact", True
    ident.one_step_error = ident.max_error = ident.reward_error = 0.0
    ident.state_matrix, ident.state_offset = np.eye(n).tolist(), [0.0] * n
    ident.action_map = list(range(act_size)) if discrete else np.eye(act_size).tolist()
    ident.obs_matrix, ident.obs_offset = np.eye(obs_size).tolist(), [0.0] * obs_size
    params = {"seed": seed, "rtol": rtol, "origin": None if origin is None else np.asarray(origin).tolist(),
              "candidates": candidates.name}
    return SpecInference(env_id, dim, Group.trivial(dim), results, obs_size, act_size, n, discrete,
                         [0.0] * obs_size, time.perf_counter() - start, params)


def _act(amap, a, discrete: bool, dtype=np.float64):
    """The image of action ``a``: ``amap`` a permutation (Discrete) or a matrix (Box)."""
    return amap[int(a)] if discrete else np.asarray(np.asarray(amap) @ np.asarray(a, dtype=np.float64), dtype=dtype)


def _element_fns(S, b, amap, O, c, discrete):
    def state_fn(s):
        return S @ s + b

    def action_fn(a):
        return _act(amap, a, discrete)

    def obs_fn(o):
        return np.asarray(o, dtype=np.float64) @ O.T + c

    return state_fn, action_fn, obs_fn


def _pairs(sim, env, states, S, b, amap, discrete, rng, n):
    x, y = [], []
    for i in rng.integers(0, len(states), size=n):
        s = states[i]
        a = env.action_space.sample()
        sim.set(s)
        o, *_ = sim.step(a)
        sim.set(S @ s + b)
        ga = _act(amap, a, discrete, env.action_space.dtype)
        o2, *_ = sim.step(ga)
        x.append(np.asarray(o, dtype=np.float64).ravel())
        y.append(np.asarray(o2, dtype=np.float64).ravel())
    return np.stack(x), np.stack(y)


def _fit_obs(sim, env, states, S, b, amap, discrete, rng, obs_size, rounds: int = 4):
    """``(O, c)`` with ``obs(g.s) = O obs(s) + c``, or ``None`` if no such map.

    Fitted first on the observations of set states: exact where the observation is a function
    of the state, even when the dynamics are only approximately symmetric (InvertedPendulum's
    tilted pole). Kept if it also predicts the observation after a step from ``g.s`` with
    ``g.a``; otherwise (Ant's contact forces are computed while stepping) fitted on such step
    pairs. A component that never varies in the fitted pairs (a foot that never touched)
    leaves its column undetermined, so each step fit is checked on fresh pairs and refitted with
    them until it predicts them too."""
    n = max(2 * obs_size + 8, 64)
    idx = rng.integers(0, len(states), size=n)
    x = np.stack([np.asarray(sim.set(states[i]), dtype=np.float64).ravel() for i in idx])
    y = np.stack([np.asarray(sim.set(S @ states[i] + b), dtype=np.float64).ravel() for i in idx])
    O, c, residual = affine_fit(x, y)
    xv, yv = _pairs(sim, env, states, S, b, amap, discrete, rng, n)
    scale = max(1.0, float(np.abs(yv).max()))
    if residual <= 1e-9 * max(1.0, float(np.abs(y).max())) and float(np.abs(yv - xv @ O.T - c).max()) <= 1e-2 * scale:
        return O, c, _constant(np.concatenate([x, xv]), np.concatenate([y, yv]))
    x, y = xv, yv
    for _ in range(rounds):
        O, c, residual = affine_fit(x, y)
        scale = max(1.0, float(np.abs(y).max()))
        if residual > 1e-2 * scale:
            return None
        xv, yv = _pairs(sim, env, states, S, b, amap, discrete, rng, n)
        x, y = np.concatenate([x, xv]), np.concatenate([y, yv])
        if float(np.abs(yv - xv @ O.T - c).max()) <= 1e-6 * scale:
            return O, c, _constant(x, y)
    O, c, residual = affine_fit(x, y)
    return (O, c, _constant(x, y)) if residual <= 1e-2 * max(1.0, float(np.abs(y).max())) else None


def _constant(x: np.ndarray, y: np.ndarray) -> list[int]:
    """Components constant over both sides of the samples (their map cannot be read off them)."""
    return [int(i) for i in np.nonzero((np.ptp(x, 0) <= 1e-12) & (np.ptp(y, 0) <= 1e-12))[0]]


def _at_the_limits(model, states, rng) -> list:
    """Copies of some sampled states with limited joints pushed just past a limit, so that
    what only a limit makes vary (constraint forces in the observation) varies in the fit."""
    limited = [j for j in range(model.njnt) if model.jnt_limited[j] and model.jnt_type[j] in (2, 3)]
    out = []
    for s in states[: len(states) // 4] if limited else []:
        s = np.array(s, dtype=np.float64)
        for j in limited:
            lo, hi = model.jnt_range[j]
            side = rng.integers(0, 3)
            if side < 2:
                s[model.jnt_qposadr[j]] = (lo, hi)[side] + (0.01 if side else -0.01) * (hi - lo)
        out.append(s)
    return out


def _why_fails(check, approx_atol) -> str:
    parts = []
    if check.reward_terms:
        parts.append("changes the reward: " + ", ".join(t.removeprefix("reward_") for t in check.reward_terms))
    elif check.reward_error > approx_atol:
        parts.append(f"changes the reward (by up to {check.reward_error:.2g})")
    if check.termination_mismatches:
        parts.append(f"changes termination ({check.termination_mismatches} rollouts)")
    if check.one_step_error > approx_atol:
        parts.append(f"does not commute with the dynamics (one-step error {check.one_step_error:.2g})")
    return "; ".join(parts) or "fails the simulator check"


def _largest_subgroup(candidates: Group, results) -> Group:
    """A largest subgroup of ``candidates`` whose every element passed: grown greedily from the
    passing elements, smallest error first, each added when the group it generates passes."""
    ok = sorted((k for k, r in enumerate(results) if r.status in ("exact", "approximate")),
                key=lambda k: results[k].max_error)
    passed = candidates.elements[ok] if ok else candidates.elements[:0]
    best = Group.trivial(candidates.dim)
    for k in ok:
        e = candidates.elements[k]
        if _in(best.elements, e):
            continue
        sub = Group.from_matrices(torch.cat([best.elements, e[None]]), max_size=max(1000, candidates.order))
        if all(_in(passed, x) for x in sub.elements):
            best = sub
    return best


def _in(mats: torch.Tensor, e: torch.Tensor) -> bool:
    return bool(((mats - e).abs().flatten(1).max(1).values <= 1e-6).any())
