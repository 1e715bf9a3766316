"""Discovery on many environments and seeds at once: what a user runs on a new robot family.

``discover_envs(env_ids, seeds=3)`` runs ``discover(env_id, seed=s)`` for every pair, in parallel:
a pool of local processes (``backend="local"``, ``jobs`` of them) or Ray tasks (``backend="ray"``,
on a local runtime or the cluster at ``address``; one CPU each, retried if their worker dies).
Each job explores and decides in its own process, so the reports are the ones a plain call
gives, whichever backend ran them. A job that fails (an env that cannot be made, say) becomes
a row with its error; the others go on.

The result, :class:`EnvSurvey`, holds one report per pair and a summary: per environment the
group found on each seed and whether the seeds agree. ``save(out)`` writes
``out/<env_id>/seed<k>/report.json`` and ``group.json`` and ``out/summary.md`` /
``summary.json``. Environments or effectors registered by your own module reach the workers
through ``imports`` (module names or ``.py`` files, imported in each worker first), as
``torchsym --import`` does for the command line.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from .._checks import check_int
from .._io import atomic_write_text
from .._progress import progress_bar
from .api import BACKENDS
from .report import SymmetryReport

__all__ = ["EnvSurvey", "discover_envs"]



def _import_all(imports) -> None:
    from .._modules import import_module_or_file

    for name in imports:
        import_module_or_file(name)


def _job(env_id: str, seed: int, kwargs: dict, imports: tuple) -> dict:
    """One ``discover`` call, in whichever process runs it: the report as a dict, or the error."""
    import warnings

    from .api import discover

    t0 = time.perf_counter()
    try:
        _import_all(imports)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an inconclusive report says so in its own fields
            report = discover(env_id, seed=seed, progress=False, **kwargs)
        return {"env_id": env_id, "seed": seed, "seconds": time.perf_counter() - t0, "report": report.to_dict()}
    except Exception as exc:  # noqa: BLE001 - one env's failure is its row, not the survey's end
        return {"env_id": env_id, "seed": seed, "seconds": time.perf_counter() - t0,
                "error": f"{type(exc).__name__}: {exc}"}


@dataclass
class EnvSurvey:
    """The reports of :func:`discover_envs`: ``reports[(env_id, seed)]``, ``errors`` likewise."""

    reports: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    env_ids: tuple = ()
    seeds: tuple = ()
    wall_seconds: float = 0.0

    def rows(self) -> list[dict]:
        """One summary row per environment: the group per seed, and whether the seeds agree."""
        out = []
        for env_id in self.env_ids:
            groups = {s: self.reports[env_id, s].group.name for s in self.seeds if (env_id, s) in self.reports}
            common = Counter(groups.values()).most_common(1)
            out.append({
                "env_id": env_id,
                "groups": groups,
                "group": common[0][0] if common else None,
                "agree": f"{common[0][1] if common else 0}/{len(self.seeds)}",
                "conclusive": sum(self.reports[env_id, s].conclusive for s in groups),
                "points": sorted({self.reports[env_id, s].num_points for s in groups}),
                "seconds": [round(self.seconds[env_id, s], 1) for s in self.seeds if (env_id, s) in self.seconds],
                "errors": {s: self.errors[env_id, s] for s in self.seeds if (env_id, s) in self.errors},
            })
        return out

    def table(self) -> str:
        """The summary as a Markdown table."""
        lines = ["| env | group (most seeds) | seeds agreeing | conclusive | group per seed | seconds per seed |",
                 "|---|---|---|---|---|---|"]
        for r in self.rows():
            per = ", ".join([f"{s}: {g}" for s, g in r["groups"].items()]
                            + [f"{s}: failed ({e})" for s, e in r["errors"].items()])
            lines.append(f"| {r['env_id']} | {r['group'] or '-'} | {r['agree']} | {r['conclusive']}/{len(self.seeds)} "
                         f"| {per} | {', '.join(map(str, r['seconds']))} |")
        return "\n".join(lines)

    def __str__(self) -> str:
        return (f"{len(self.env_ids)} env(s) x {len(self.seeds)} seed(s) in {self.wall_seconds:.0f} s"
                f"{f', {len(self.errors)} failed' if self.errors else ''}\n{self.table()}")

    def save(self, out) -> Path:
        """Write every report (``out/<env_id>/seed<k>/report.json``, ``group.json``) and the summary
        (``out/summary.md``, ``out/summary.json``); each file atomically."""
        out = Path(out)
        for (env_id, seed), report in self.reports.items():
            run = out / env_id / f"seed{seed}"
            run.mkdir(parents=True, exist_ok=True)
            report.save(run / "report.json")
            report.group.save(run / "group.json")
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "summary.md", self.table() + "\n")
        atomic_write_text(out / "summary.json", json.dumps({"rows": self.rows(), "wall_seconds": self.wall_seconds}, indent=1))
        return out


def _check_envs(env_ids, imports) -> tuple:
    from ..envs.effectors import get_effector, registered_effectors

    _import_all(imports)
    if env_ids is None:
        env_ids = registered_effectors()
    if isinstance(env_ids, str) or not all(isinstance(e, str) for e in env_ids) or not env_ids:
        raise TypeError(f"env_ids must be a non-empty list of env id strings (or None: every registered "
                        f"effector's), got {env_ids!r}")
    for env_id in env_ids:
        get_effector(env_id)  # a clear error naming the registered ones, before any work
    return tuple(dict.fromkeys(env_ids))


def discover_envs(env_ids=None, seeds=1, *, backend: str = "local", jobs: int = 2, address: str | None = None,
                  imports=(), progress: bool = True, **discover_kwargs) -> EnvSurvey:
    """Run :func:`torchsym.discover` on every environment and seed, in parallel.

    Args:
        env_ids: gymnasium ids with a registered end-effector abstraction; ``None``: every one
            registered (:func:`torchsym.envs.registered_effectors`).
        seeds: a number ``k`` (seeds ``0 .. k-1``) or a list of seeds.
        backend: ``"local"`` (a pool of ``jobs`` spawned processes, so a script calling this
            needs the usual ``if __name__ == "__main__":`` guard; ``jobs=1`` runs in this one) or
            ``"ray"`` (each pair a Ray task with one CPU: a local runtime of ``jobs`` CPUs, or the
            cluster at ``address``, as many at once as it has CPUs; ``pip install 'torchsym[ray]'``).
        imports: modules (dotted names or ``.py`` files) each worker imports first: where your own
            environments and effectors are registered.
        progress: a bar over the finished jobs.
        **discover_kwargs: passed to every :func:`~torchsym.discover` call (``buffer_size``,
            ``source``, ``method``, ...); not ``seed`` or ``progress``.

    Returns:
        An :class:`EnvSurvey` (``print`` it for the summary; ``save(out)`` writes the reports).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    jobs = check_int(jobs, "jobs", minimum=1, allow_none=False)
    if address is not None and backend != "ray":
        raise ValueError(f"address={address!r} is for backend='ray'")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True or False, got {progress!r}")
    for name in ("seed", "progress", "backend", "online"):
        if name in discover_kwargs:
            raise ValueError(f"discover_envs runs each seed itself: {name}= is not a discover argument here")
    if isinstance(seeds, bool) or not isinstance(seeds, (int, list, tuple, range)):
        raise TypeError(f"seeds must be a number of seeds or a list of them, got {seeds!r}")
    seeds = tuple(range(check_int(seeds, "seeds"))) if isinstance(seeds, int) else tuple(
        check_int(s, "seeds", minimum=0, allow_none=False) for s in seeds)
    if not seeds:
        raise ValueError("seeds is empty")
    if isinstance(imports, str):
        imports = (imports,)
    # .py files by absolute path: a worker may start in another directory
    imports = tuple(str(Path(i).resolve()) if str(i).endswith(".py") else str(i) for i in imports)
    env_ids = _check_envs(env_ids, imports)
    _check_kwargs(discover_kwargs)
    pairs = [(e, s) for s in seeds for e in env_ids]
    survey = EnvSurvey(env_ids=env_ids, seeds=seeds)
    t0 = time.perf_counter()
    with progress_bar(total=len(pairs), progress=progress, desc="discover", unit="env") as bar:
        for r in _run(pairs, discover_kwargs, imports, backend, jobs, address):
            key = (r["env_id"], r["seed"])
            survey.seconds[key] = r["seconds"]
            if "error" in r:
                survey.errors[key] = r["error"]
            else:
                survey.reports[key] = SymmetryReport.from_dict(r["report"])
            bar.update(1)
    survey.wall_seconds = time.perf_counter() - t0
    return survey


def _check_kwargs(kwargs: dict) -> None:
    """The discover arguments, checked once here rather than failing the same way in every job."""
    import inspect

    from .api import SOURCES, _validate, discover
    from .candidates import ANGLE_INCREMENT

    allowed = set(inspect.signature(discover).parameters) - {"points"}
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise TypeError(f"discover() has no argument(s) {unknown}")
    _validate(kwargs.get("method", "calibrated"), kwargs.get("epsilon"), kwargs.get("threshold"),
              kwargs.get("num_tests"), kwargs.get("angle_increment", ANGLE_INCREMENT), 0)
    check_int(kwargs.get("buffer_size"), "buffer_size", minimum=4)
    if kwargs.get("source", "explore") not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {kwargs['source']!r}")


def _run(pairs, kwargs, imports, backend, jobs, address):
    """The jobs' results as they finish."""
    args = [(e, s, kwargs, imports) for e, s in pairs]
    if backend == "ray":
        from ..envs.ray_backend import ray_tasks

        yield from ray_tasks(_job, args, jobs=jobs, address=address)
        return
    if jobs == 1 or len(args) == 1:
        for a in args:
            yield _job(*a)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    with ProcessPoolExecutor(min(jobs, len(args)), mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_job, *a) for a in args]
        try:
            for f in as_completed(futures):
                yield f.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise
