"""Signed permutations of a plain state array that commute with one step (CartPole).

An env without a physics model (its state one array, ``env.unwrapped.state``) gives no
geometry to read, so the map is searched among signed permutations of the state, pruned by
what an exploration buffer already says before the simulator is asked:

1. a component and its image have the same marginal over a buffer explored with random actions
   (the reset and the actions are symmetric, so the buffer is too): their quantiles must agree
   to a fraction of the spread; a sign flip needs a marginal symmetric about 0;
2. the workspace element fixes how the effector moves: ``effector(S s) = g effector(s)``;
3. the action map is a permutation of the discrete actions (or a signed permutation of a Box's
   components), and the pair must commute with one step of the simulator.
"""

from __future__ import annotations

import itertools

import numpy as np

from .model import NoStateMap

__all__ = ["search_array_map"]

_MAX_COMPONENTS = 12
_QUANTILES = np.linspace(0.05, 0.95, 19)


def _compatible(states: np.ndarray, tol: float) -> np.ndarray:
    """``ok[i, j, s]``: component ``i`` may go to ``sign * component j`` (``s = 0``: +, 1: -)."""
    q = np.quantile(states, _QUANTILES, axis=0)            # (Q, n)
    q_neg = np.quantile(-states, _QUANTILES, axis=0)
    spread = np.maximum(q[-1] - q[0], 1e-12)
    n = states.shape[1]
    ok = np.zeros((n, n, 2), dtype=bool)
    for i in range(n):
        for j in range(n):
            scale = max(spread[i], spread[j])
            ok[i, j, 0] = np.abs(q[:, i] - q[:, j]).max() <= tol * scale
            ok[i, j, 1] = np.abs(q[:, i] - q_neg[:, j]).max() <= tol * scale
    return ok


def _signed_perms(ok: np.ndarray):
    """Every signed permutation allowed by ``ok`` (component ``i`` -> ``sign * perm[i]``)."""
    n = ok.shape[0]

    def extend(i, used, perm, signs):
        if i == n:
            yield list(perm), list(signs)
            return
        for j in range(n):
            if j in used:
                continue
            for s, sign in ((0, 1.0), (1, -1.0)):
                if ok[i, j, s]:
                    yield from extend(i + 1, used | {j}, perm + [j], signs + [sign])

    yield from extend(0, frozenset(), [], [])


def _matrix(perm, signs) -> np.ndarray:
    n = len(perm)
    m = np.zeros((n, n))
    m[perm, np.arange(n)] = signs  # component i lands on perm[i]
    return m


def search_array_map(sim, effector_fn, g: np.ndarray, states: np.ndarray, action_space,
                     rng: np.random.Generator, *, tol: float = 0.25, atol: float = 1e-2):
    """``(S, action_map)`` for the workspace element ``g``: ``S`` the state matrix, the action map
    a permutation list (Discrete) or a matrix (Box).

    Args:
        sim: the verify module's simulator access (``get``/``set``/``step``).
        effector_fn: ``fn(state) -> point``, the effector of a state set in the simulator.
        g: ``(d, d)`` workspace element.
        states: ``(N, n)`` exploration buffer of states.
        action_space: the env's action space.
        tol: marginal quantiles may differ by this fraction of the spread.
        atol: one-step agreement, relative to the state's spread.

    Raises:
        NoStateMap: no candidate survives (the reason names the stage).
    """
    n = states.shape[1]
    if n > _MAX_COMPONENTS:
        raise NoStateMap(f"a state of {n} components without a physics model is too large to search "
                         f"(at most {_MAX_COMPONENTS})")
    ok = _compatible(states, tol)
    probe = states[rng.choice(len(states), size=min(32, len(states)), replace=False)]
    want = np.stack([g @ effector_fn(s) for s in probe])
    scale = np.maximum(states.max(0) - states.min(0), 1e-12)
    survivors = []
    for perm, signs in _signed_perms(ok):
        S = _matrix(perm, signs)
        got = np.stack([effector_fn(S @ s) for s in probe])
        if np.abs(got - want).max() <= 1e-6 * max(1.0, np.abs(want).max()):
            survivors.append(S)
    if not survivors:
        raise NoStateMap("no permutation of the state with matching marginals moves the effector so")
    discrete = hasattr(action_space, "n")
    if discrete:
        action_maps = [list(p) for p in itertools.permutations(range(int(action_space.n)))]
    else:
        k = action_space.shape[0]
        lo, hi = action_space.low, action_space.high
        action_maps = []
        for perm in itertools.permutations(range(k)):
            for signs in itertools.product((1.0, -1.0), repeat=k):
                A = _matrix(list(perm), list(signs))
                box = np.sort(np.stack([A @ lo, A @ hi]), 0)
                if np.allclose(box[0], lo) and np.allclose(box[1], hi):
                    action_maps.append(A)
    trials = [(probe[i], action_space.sample()) for i in range(min(8, len(probe)))]
    best, best_err = None, np.inf
    for S in survivors:
        for amap in action_maps:
            err = 0.0
            for s, a in trials:
                sim.set(s)
                ref = sim.step(a)[0]
                sim.set(S @ s)
                ga = amap[int(a)] if discrete else np.asarray(amap @ a, dtype=action_space.dtype)
                err = max(err, float(np.max(np.abs(sim.step(ga)[0] - S @ ref) / scale)))
            if err < best_err:
                best, best_err = (S, amap), err
    if best is None or best_err > atol:
        raise NoStateMap(f"no state and action permutation commutes with one step "
                         f"(best relative error {best_err:.2g})")
    return best
