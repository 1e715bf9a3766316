"""Exploration on Ray: each worker an actor with its own env and its share of the action grid.

``collect(env_id, n, backend="ray", num_workers=W)`` splits the exploration actor's work: worker
``w`` takes the grid combinations ``w, w + W, w + 2W, ...`` after its resets and draws its random
steps from its own seed (``SeedSequence(seed).spawn(W)[w]``), so the workers together cover the
grid as one actor does. Each gathers ``ceil(raw / W)`` raw points, streamed back in chunks, and
the buffer is their streams in worker order: the same for the same seed and ``W`` whatever the
timing, and the same coverage as the single-process buffer (``tests/test_ray.py`` compares them).

A worker that dies (its process killed, the node lost) is replaced by a new actor that redoes its
share from the start: the points are the same, and a ``RuntimeWarning`` says which worker was
replaced and how often. A local Ray runtime is started when none is running (``address=None``),
or the cluster at ``address`` is joined; Ray is imported only here (``pip install
'torchsym[ray]'``).
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np

__all__ = ["collect_ray", "ray_runtime", "ray_tasks"]

_HINT = "pip install 'torchsym[ray]'"
CHUNK = 500
"""Raw points a worker sends back per call (the progress bar moves per chunk)."""
MAX_RESTARTS = 3
"""Replacements per worker before the collection gives up."""


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"backend='ray' needs Ray: {_HINT}") from exc
    return ray


def ray_runtime(address: str | None = None, num_cpus: int | None = None):
    """The ``ray`` module with a runtime up: the running one, else a local one (``address=None``;
    ``num_cpus`` caps it) or the cluster at ``address``."""
    ray = _ray()
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False, "ignore_reinit_error": True}
        if address is not None:
            ray.init(address=address, **kwargs)
        else:
            # Ray starts its workers at niceness 15: beside other work on the machine they
            # starve (importing torch took 48 s instead of 3 next to two training processes).
            ray.init(num_cpus=num_cpus, _system_config={"worker_niceness": 0}, **kwargs)
    return ray


def ray_tasks(fn, calls, *, jobs: int, address: str | None = None, max_retries: int = 2):
    """Run ``fn(*args)`` for each ``args`` in ``calls`` as Ray tasks of one CPU each, on a local
    runtime of ``jobs`` CPUs (or the cluster at ``address``), and yield the results as they finish.
    A task whose worker dies is retried ``max_retries`` times; leaving early (an error, an
    interrupt) cancels the tasks still pending."""
    ray = ray_runtime(address, num_cpus=None if address else jobs)
    remote = ray.remote(num_cpus=1, max_retries=max_retries)(fn)
    pending = [remote.remote(*args) for args in calls]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


class _Explorer:
    """One worker: an env, the effector, and the exploration actor restricted to its share."""

    def __init__(self, env_id, effector, steps, seed, worker, workers, env_kwargs):
        from .actor import ExplorationActor, make_env, wrap_effector

        self.env = wrap_effector(make_env(env_id, **env_kwargs), copy.deepcopy(effector))
        own = np.random.SeedSequence(seed).spawn(workers)[worker]
        self.actor = ExplorationActor(self.env.action_space, steps, seed=int(own.generate_state(1)[0]),
                                      env_id=env_id)
        self.actor.share(worker, workers)
        self.env.action_space.seed(int(own.generate_state(2)[1]))
        _, info = self.env.reset(seed=seed + worker)
        self.pending = [info["effector_point"]]
        self.after_reset, self.ran = True, 0

    def run(self, n: int, max_steps: int | None):
        """The next ``n`` raw points (fewer if ``max_steps`` is reached) and the steps taken."""
        out, self.pending = self.pending[:n], self.pending[n:]
        while len(out) < n and (max_steps is None or self.ran < max_steps):
            _, _, terminated, truncated, info = self.env.step(self.actor.act(self.after_reset))
            self.ran += 1
            self.after_reset = False
            if not terminated:
                out.append(info["effector_point"])
            if terminated or truncated:
                _, info = self.env.reset()
                out.append(info["effector_point"])
                self.after_reset = True
        self.pending = out[n:] + self.pending
        return np.asarray(out[:n], dtype=np.float64), self.ran


def collect_ray(env_id, effector, target, steps, seed, num_workers, progress, max_steps, env_kwargs,
                address=None):
    """``(raw points, env steps)`` gathered by ``num_workers`` Ray actors (see the module)."""
    from .actor import ExplorationActor, make_env, progress_points

    probe = make_env(env_id, **env_kwargs)  # a clear error here, before any worker starts
    try:
        ExplorationActor(probe.action_space, steps, seed=seed, env_id=env_id)
    finally:
        probe.close()
    ray = ray_runtime(address)
    # one CPU per worker where the cluster has them; more workers than CPUs share them (an
    # actor that asked for a whole CPU would wait for one forever, and the buffer with it)
    per = min(1.0, float(ray.cluster_resources().get("CPU", 1.0)) / num_workers)
    remote = ray.remote(num_cpus=per, max_restarts=0)(_Explorer)
    quota = math.ceil(target / num_workers)
    step_quota = None if max_steps is None else math.ceil(max_steps / num_workers)

    def start(w):
        return remote.remote(env_id, effector, steps, seed, w, num_workers, env_kwargs)

    workers = [start(w) for w in range(num_workers)]
    got = [[] for _ in range(num_workers)]
    done = [False] * num_workers
    ran = [0] * num_workers
    restarts = [0] * num_workers
    inflight = {}

    def submit(w):
        want = min(CHUNK, quota - sum(len(c) for c in got[w]))
        inflight[workers[w].run.remote(want, step_quota)] = w

    try:
        with progress_points(num_workers * quota, progress, env_id) as bar:
            for w in range(num_workers):
                submit(w)
            while inflight:
                ready, _ = ray.wait(list(inflight), num_returns=1)
                w = inflight.pop(ready[0])
                try:
                    points, ran[w] = ray.get(ready[0])
                except ray.exceptions.RayActorError:
                    restarts[w] += 1
                    if restarts[w] > MAX_RESTARTS:
                        raise RuntimeError(f"{env_id}: exploration worker {w} died {restarts[w]} times") from None
                    bar.update(-sum(len(c) for c in got[w]))
                    got[w], ran[w] = [], 0
                    workers[w] = start(w)  # its share again, from the start: the same points
                    submit(w)
                    continue
                got[w].append(points)
                bar.update(len(points))
                have = sum(len(c) for c in got[w])
                if have >= quota or len(points) == 0 or (step_quota is not None and ran[w] >= step_quota):
                    done[w] = True
                else:
                    submit(w)
    finally:
        for actor in workers:
            ray.kill(actor)
    if any(restarts):
        warnings.warn(f"{env_id}: exploration worker(s) {[w for w, r in enumerate(restarts) if r]} died and "
                      f"were replaced ({sum(restarts)} time(s)); their shares were redone from the start",
                      RuntimeWarning, stacklevel=3)
    raw = [p for w in range(num_workers) for chunk in got[w] for p in chunk]
    return raw, sum(ran)
