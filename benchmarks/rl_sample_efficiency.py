"""Sample efficiency of equivariant and augmenting agents against the plain agent.

    .venv/bin/python benchmarks/rl_sample_efficiency.py [--quick] [--envs ...] [--seeds N]
        [--variants ...] [--jobs 2] [--backend local|ray] [--address ADDR] [--out DIR]
        [--summarise] [--hold K] [--hparams KEY=VALUE ...]

Per environment (SAC on InvertedPendulum-v5 and Reacher-v5, Double DQN on CartPole-v1), each
variant (plain, equivariant, augment; the same hyper-parameters, ``torchsym.rl.DEFAULTS``, tuned
on the plain agent only) is trained for a fixed step budget from each seed. A fourth variant,
``equivariant-matched``, is the equivariant agent with ``equivariant_width="matched"``: hidden
widths times ``sqrt(|G|)``, about plain's parameter count (at equal widths an equivariant layer
has ``1/|G|`` of plain's coefficients). A control, ``plain-wide`` (run only when named in
``--variants``), is the plain agent at those widths: it tells a gain of the symmetry from a gain
of the width. ``canonical`` is the plain agent on canonical observations (a frame of the group,
:mod:`torchsym.nn.frames`): its group is the continuous one where discovery finds one and the
dynamics confirm its discretisation (Reacher: O(2); ``groups/<env>.frame.json``). Measured per run,
from its learning curve (the evaluation return: mean over the evaluation episodes, deterministic
policy, every ``eval_every`` steps from step 0):

* steps to *hold* the threshold (the headline): the first evaluation step from which ``K``
  consecutive evaluations (``--hold K``, default 3) are at or above it
  (:func:`torchsym.rl.steps_to_hold`);
* steps to *first* reach it, one evaluation at or above it (:func:`torchsym.rl.steps_to_threshold`);
  a run that never holds (reaches) it is *censored* at the budget on that metric;
* the area under the learning curve: the mean evaluation return over the budget (trapezoid);
* the final return (mean of the last three evaluations) and the return at step 0;
* training wall-clock per environment step (acting, storing and updating; evaluations excluded).

Summary per variant: medians over seeds; the ratios of median steps (hold, first hit) to the
plain agent's and the differences of median area and final return, each with a 95 % bootstrap
interval (2000 resamples of the seeds, the same resample for both variants and every metric:
seed ``k`` shares its evaluation start states across variants). A median that is censored makes
the ratio a bound (marked ``>=`` / ``<=``). The summary reads every figure off each finished
run's recorded curve (``result.json``'s, the full-precision copy of ``log.csv``'s
``eval_return``), so it rebuilds from the committed runs without training.

Each run writes ``OUT/runs/<env>/<variant>/seed<k>/`` (``log.csv`` flushed per evaluation,
``config.json``, and ``result.json`` once finished). Finished runs are skipped when the command is
run again, so a killed benchmark resumes; ``--summarise`` only rebuilds the tables and plots from
the finished runs. The default ``OUT`` is ``benchmarks/results/rl_sample_efficiency/`` and is
committed: the table's raw data travel with it, and a benchmark longer than one sitting resumes
on another machine. Outputs: ``OUT/summary.md`` (also printed; it says how many of the planned
runs have finished), ``OUT/summary.json``, ``OUT/curves_<env>.png`` (mean +- std over seeds); a
selection other than the default (``--envs``, ``--variants`` or ``--seeds`` given otherwise, or
``--hold`` other than 3) writes ``summary_<envs>_<variants>[_<N>seeds][_hold<K>].md`` and the
like instead, so that a side run leaves the full table's files alone.
``--hparams KEY=VALUE ...`` overrides ``torchsym.rl.DEFAULTS`` for every run of the command
(values read as JSON: ``target_tau=0.005``, ``hidden=[256,256]``); they are part of each run's
recorded task, so give such a run its own ``--out`` (a folder holding runs of other settings is
refused, as for another budget).
``--quick`` writes to ``runs/rl_sample_efficiency_quick/`` (not committed).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
AGENTS = {  # benchmark variant -> (train()'s agent, extra hyper-parameters)
    "plain": ("plain", {}),
    "equivariant": ("equivariant", {}),
    "augment": ("augment", {}),
    # the equivariant networks at sqrt(|G|) x the widths: about plain's parameter count
    "equivariant-matched": ("equivariant", {"equivariant_width": "matched"}),
    # a capacity control: plain networks at equivariant-matched's widths (so about |G| times
    # plain's parameters); does the matched agent gain from the symmetry or from the width?
    "plain-wide": ("plain", {"width": "matched"}),
    # the plain networks on canonical observations (a frame of the group: O(2) itself on Reacher)
    "canonical": ("canonical", {}),
    # a control: the canonical agent with a frame direction chosen without knowledge of the task
    # (finite groups: a seeded random direction; SO(2) / O(2): a seeded random equivariant
    # reference and handedness; not the spec's frame field)
    "canonical-generic": ("canonical", {"frame": "generic"}),
    # no group given: discovered from the agent's own effector stream during training and taken
    # up as it is confirmed (torchsym.rl.online); its curve counts every env step, while the
    # other variants' groups cost an exploration run before training (1000 points, 3000 steps)
    "augment-online": ("augment", {"group": "online"}),
    "canonical-online": ("canonical", {"group": "online"}),
}
CONTROLS = ("plain-wide", "canonical-generic", "augment-online", "canonical-online")
"""Variants run only when named (``--variants plain-wide``); summaries list them where they ran."""
VARIANTS = tuple(v for v in AGENTS if v not in CONTROLS)
RESULTS = ROOT / "benchmarks" / "results" / "rl_sample_efficiency"
HOLD = 3
"""Consecutive evaluations at or above the threshold that count as holding it (``--hold``)."""


@dataclass(frozen=True)
class Task:
    threshold: float
    seeds: int
    budget: int
    eval_every: int
    eval_episodes: int
    hparams: dict = field(default_factory=dict)  # overrides of torchsym.rl.DEFAULTS (--hparams)


TASKS = {
    "InvertedPendulum-v5": Task(950.0, 10, 30_000, 1000, 10),
    "CartPole-v1": Task(475.0, 20, 40_000, 1000, 10),
    "Reacher-v5": Task(-6.0, 10, 30_000, 1000, 50),
    # no built-in spec: the one torchsym.envs.infer_spec finds (groups/<env>.spec.json);
    # threshold gymnasium's reward threshold for the env, 5 evaluation episodes of up to 1000 steps
    "InvertedDoublePendulum-v5": Task(9100.0, 10, 20_000, 1000, 5),
}
NAMED_ONLY = ("InvertedDoublePendulum-v5",)
"""Envs run only when named (``--envs``): the default table stays the built-in specs'."""
DEFAULT_ENVS = tuple(e for e in TASKS if e not in NAMED_ONLY)
QUICK = {  # a check that the whole pipeline runs: 2 seeds, short budgets (mostly censored)
    "InvertedDoublePendulum-v5": Task(9100.0, 2, 2000, 1000, 2),
    "InvertedPendulum-v5": Task(950.0, 2, 3000, 1000, 5),
    "CartPole-v1": Task(475.0, 2, 4000, 1000, 5),
    "Reacher-v5": Task(-6.0, 2, 5000, 1000, 20),
}


# ----------------------------------------------------------------------------- runs


def run_dir(out: Path, env_id: str, variant: str, seed: int) -> Path:
    return out / "runs" / env_id / variant / f"seed{seed}"


def run_one(out: str, env_id: str, variant: str, seed: int, task: dict) -> dict:
    """Train one run into its folder and write its ``result.json`` (in a worker process)."""
    from torchsym.rl import train

    folder = run_dir(Path(out), env_id, variant, seed)
    if folder.exists():  # a run killed before its result.json: start it again
        shutil.rmtree(folder)
    from torchsym import Group

    group = Group.load((frame_group_path if variant.startswith("canonical") else group_path)(Path(out), env_id))
    spec = benchmark_spec(Path(out), env_id)
    agent, extra = AGENTS[variant]
    if extra.get("width") == "matched":  # the plain agent at the matched widths
        from torchsym.rl import DEFAULTS
        from torchsym.models import hidden_widths

        extra = {"hidden": hidden_widths(DEFAULTS[env_id]["hidden"], group.order, "matched")}
    if extra.get("frame") == "generic":
        from torchsym.envs import get_spec
        from torchsym.models import frame_for

        extra = {"frame": frame_for(spec or get_spec(env_id), group, generic=True)}
    extra = dict(extra)
    group = extra.pop("group", group)
    r = train(env_id, agent, steps=task["budget"], seed=seed, out=folder, group=group, spec=spec,
              eval_every=task["eval_every"], eval_episodes=task["eval_episodes"], progress=False,
              **{**extra, **task.get("hparams", {})})
    result = {
        "env_id": env_id, "variant": variant, "seed": seed, "task": task,
        **r.metrics(task["threshold"], HOLD, task["budget"]),
        "ms_per_step": r.ms_per_step, "wall_time": r.wall_time,
        "parameters": sum(r.config["parameters"].values()),
        "curve_steps": r.steps.tolist(), "curve": r.eval_returns.tolist(),
        "group_events": r.group_events,
    }
    tmp = folder / "result.json.tmp"
    tmp.write_text(json.dumps(result) + "\n")
    tmp.replace(folder / "result.json")
    return result


def group_path(out: Path, env_id: str) -> Path:
    return out / "groups" / f"{env_id}.json"


def benchmark_spec(out: Path, env_id: str):
    """``None`` for an env with a registered spec; else the spec :func:`torchsym.envs.infer_spec`
    finds (seed 0, from scratch), saved in ``groups/<env>.spec.json`` for every run to load."""
    from torchsym.envs import SpecInference, infer_spec, registered_specs

    if env_id in registered_specs():
        return None
    path = out / "groups" / f"{env_id}.spec.json"
    if not path.exists():
        result = infer_spec(env_id, seed=0, progress=False)
        path.parent.mkdir(parents=True, exist_ok=True)
        result.save(path)
        print(f"{env_id}: no built-in spec; inferred {result.group.name} from the simulator "
              f"({path.name})", flush=True)
    return SpecInference.load(path).spec


def benchmark_group(out: Path, env_id: str):
    """The largest group discovery finds and the dynamics check confirms, saved for the runs.

    Reacher: discovery on a kinematic fingertip buffer (O(2)), discretised to D8; the pendulum:
    discovery on an exploration buffer (the mirror x -> -x). CartPole has no Box action space for
    the exploration actor, so its group is its spec's (push left <-> right), the one group here
    that is not discovered. Each is then checked against the simulator by ``torchsym.verify``
    and only its confirmed subgroup is used; a discovered group the spec cannot represent, or
    of which the dynamics confirm nothing, stops the benchmark (there is no hand-written
    fallback).
    """
    import torchsym
    from torchsym.envs.specs import get_spec

    path = group_path(out, env_id)
    if path.exists():
        return torchsym.Group.load(path)
    if env_id == "CartPole-v1":
        group, how = get_spec(env_id).default_group(), "the spec's mirror"
    else:
        source = "kinematics" if env_id == "Reacher-v5" else "explore"
        found = torchsym.discover(env_id, source=source, seed=0, progress=False).group
        group = found.discretize(8) if not found.is_finite else found
        how = f"discovered ({source} buffer): {found.name}" + (
            f", discretised to {group.name}" if not found.is_finite else "")
    try:
        report = torchsym.verify(env_id, group, spec=benchmark_spec(out, env_id), progress=False)
    except ValueError as exc:  # the spec cannot lift it (e.g. a mirror off the cart's axis)
        raise SystemExit(f"{env_id}: {how}, which the spec cannot represent: {exc}") from None
    confirmed = report.confirmed_group()
    if confirmed.order == 1:
        raise SystemExit(f"{env_id}: {how}; the dynamics check confirms no element of it")
    path.parent.mkdir(parents=True, exist_ok=True)
    (path.parent / f"{env_id}.verify.txt").write_text(f"group: {how}\n{report}\n")
    confirmed.save(path)
    print(f"{env_id}: {how}; dynamics check confirms {confirmed.name} (order {confirmed.order})",
          flush=True)
    return confirmed


def frame_group_path(out: Path, env_id: str) -> Path:
    return out / "groups" / f"{env_id}.frame.json"


def frame_group(out: Path, env_id: str):
    """The ``canonical`` agent's group: the continuous group discovery finds where the dynamics
    check confirms the whole of its discretisation (Reacher: O(2), whose frame needs no
    discretising), else :func:`benchmark_group`'s."""
    import torchsym

    path = frame_group_path(out, env_id)
    if path.exists():
        return torchsym.Group.load(path)
    group = confirmed = benchmark_group(out, env_id)
    if env_id != "CartPole-v1":
        source = "kinematics" if env_id == "Reacher-v5" else "explore"
        found = torchsym.discover(env_id, source=source, seed=0, progress=False).group
        if not found.is_finite and found.discretize(8) == confirmed:
            group = found
    group.save(path)
    print(f"{env_id}: the canonical agent's frame uses {group.name}", flush=True)
    return group


def load_result(out: Path, env_id: str, variant: str, seed: int, task: Task) -> dict | None:
    path = run_dir(out, env_id, variant, seed) / "result.json"
    if not path.exists():
        return None
    result = json.loads(path.read_text())
    want = {k: v for k, v in asdict(task).items() if k != "seeds"}
    got = {"hparams": {}, **{k: v for k, v in result["task"].items() if k != "seeds"}}
    if got != want:
        sys.exit(f"{path} was run with {got}, not {want}: use another --out")
    return result


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def run_all(out: Path, tasks: dict[str, Task], variants, jobs: int, backend: str = "local",
            address: str | None = None) -> None:
    todo = [
        (env_id, variant, seed)
        for seed in range(max(t.seeds for t in tasks.values()))
        for env_id, task in tasks.items() if seed < task.seeds
        for variant in variants
        if load_result(out, env_id, variant, seed, task) is None
    ]
    print(f"{len(todo)} runs to do in {out} ({jobs} processes)", flush=True)
    if not todo:
        return
    t0 = time.perf_counter()

    def report(i, r):
        hit, hold = r["steps_to_threshold"], r["steps_to_hold"]
        print(f"[{i}/{len(todo)}] {r['env_id']} {r['variant']} seed {r['seed']}: "
              f"{'threshold first at ' + str(hit) if hit is not None else 'threshold never reached'}, "
              f"{'held from ' + str(hold) if hold is not None else 'never held'}, "
              f"AUC {r['auc']:.1f}, {r['ms_per_step']:.2f} ms/step, {r['wall_time']:.0f} s "
              f"(elapsed {time.perf_counter() - t0:.0f} s)", flush=True)

    args = [(str(out), e, v, s, asdict(tasks[e])) for e, v, s in todo]
    if backend == "ray":
        return _run_on_ray(args, report, jobs, address)
    if jobs == 1:
        for i, a in enumerate(args, 1):
            report(i, run_one(*a))
        return
    # A killed benchmark must not leave its workers running (they would go on writing results,
    # perhaps from older code, into OUT): SIGTERM becomes KeyboardInterrupt, which terminates them.
    signal.signal(signal.SIGTERM, _interrupt)
    pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn"))
    try:
        futures = [pool.submit(run_one, *a) for a in args]
        for i, f in enumerate(as_completed(futures), 1):
            report(i, f.result())
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def _run_on_ray(args, report, jobs: int, address: str | None) -> None:
    """Each run a Ray task with one CPU: on a local runtime of ``jobs`` CPUs, or on the cluster
    at ``address`` (as many at once as it has CPUs). A task whose worker dies is retried
    (``max_retries``); ``run_one`` starts a run without its ``result.json`` from scratch."""
    from torchsym.envs.ray_backend import ray_tasks

    if __name__ != "__main__":  # loaded as a module (the tests): its workers cannot import it by name
        from ray import cloudpickle

        cloudpickle.register_pickle_by_value(sys.modules[__name__])
    for i, result in enumerate(ray_tasks(run_one, args, jobs=jobs, address=address), 1):
        report(i, result)


# ----------------------------------------------------------------------------- summary


def bootstrap(stat, a: np.ndarray, b: np.ndarray, n: int = 2000, seed: int = 0):
    """95 % interval of ``stat(a[idx], b[idx])`` over seed resamples ``idx`` (paired)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), size=(n, len(a)))
    values = np.array([stat(a[i], b[i]) for i in idx])
    return tuple(np.percentile(values, [2.5, 97.5]))


def run_metrics(result: dict, task: Task, k: int) -> dict:
    """One finished run's figures, read off its recorded curve (censored steps: ``None``)."""
    from torchsym.rl import area_under_curve, final_return, steps_to_hold, steps_to_threshold

    steps, curve = np.asarray(result["curve_steps"]), np.asarray(result["curve"], dtype=float)
    if steps.size == 0 or steps[0] != 0:
        raise ValueError(f"{result['env_id']} {result['variant']} seed {result['seed']}: the curve "
                         "has no evaluation at step 0")
    return {
        "first": steps_to_threshold(steps, curve, task.threshold),
        "hold": steps_to_hold(steps, curve, task.threshold, k),
        "auc": area_under_curve(steps, curve, task.budget),
        "final": final_return(curve, 3),
        "initial": float(curve[0]),
    }


def summarise_variant(results: list[dict], task: Task, k: int = HOLD) -> dict:
    metrics = [run_metrics(r, task, k) for r in results]
    s = {"seeds": [r["seed"] for r in results], "runs": len(results),
         "ms_per_step": float(np.median([r["ms_per_step"] for r in results])),
         "parameters": results[0]["parameters"],
         "curves": (np.array(results[0]["curve_steps"]), np.array([r["curve"] for r in results]))}
    for key in ("first", "hold"):  # censored at the budget
        done = np.array([m[key] is not None for m in metrics])
        steps = np.array([m[key] if m[key] is not None else task.budget for m in metrics], dtype=float)
        s.update({f"{key}_steps": steps, f"{key}_done": done, f"{key}_count": int(done.sum()),
                  f"median_{key}": float(np.median(steps)),
                  f"median_{key}_censored": bool(np.median(steps) >= task.budget)})
    for key in ("auc", "final", "initial"):
        s[key] = np.array([m[key] for m in metrics])
        s[f"median_{key}"] = float(np.median(s[key]))
    return s


def compare(s: dict, base: dict) -> dict:
    """Ratios of median steps (hold, first hit) and differences of median area and final return
    to ``base``, on shared seeds, with paired bootstrap intervals."""
    shared = sorted(set(s["seeds"]) & set(base["seeds"]))
    pick = lambda d, key: d[key][[d["seeds"].index(k) for k in shared]]  # noqa: E731
    ratio = lambda x, y: np.median(x) / np.median(y)  # noqa: E731
    diff = lambda x, y: np.median(x) - np.median(y)  # noqa: E731
    out = {"paired": len(shared)}
    for name, key, stat in (("hold_ratio", "hold_steps", ratio), ("first_ratio", "first_steps", ratio),
                            ("auc_diff", "auc", diff), ("final_diff", "final", diff)):
        a, b = pick(s, key), pick(base, key)
        out[name], out[f"{name}_ci"] = float(stat(a, b)), tuple(map(float, bootstrap(stat, a, b)))
    return out


def fmt_steps(s: dict, key: str, budget: int) -> str:
    return f">= {budget}" if s[f"median_{key}_censored"] else f"{s[f'median_{key}']:.0f}"


def fmt_ratio(c: dict, s: dict, base: dict, key: str) -> str:
    if s[f"median_{key}_censored"] and base[f"median_{key}_censored"]:
        return "n/a (both censored)"
    mark = ">= " if s[f"median_{key}_censored"] else "<= " if base[f"median_{key}_censored"] else ""
    lo, hi = c[f"{key}_ratio_ci"]
    return f"{mark}{c[f'{key}_ratio']:.2f} [{lo:.2f}, {hi:.2f}]"


def fmt_diff(c: dict, key: str) -> str:
    lo, hi = c[f"{key}_diff_ci"]
    return f"{c[f'{key}_diff']:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def summarise(out: Path, tasks: dict[str, Task], variants, quick: bool, suffix: str = "",
              k: int = HOLD) -> str:
    lines = [
        "# RL sample efficiency: plain vs equivariant vs augment vs equivariant-matched vs canonical"
        + (" (--quick)" if quick else ""),
        "",
        "Same hyper-parameters for every variant (tuned on plain"
        + "".join(f"; {e}: {', '.join(f'{k}={v!r}' for k, v in t.hparams.items())} over the defaults"
                  for e, t in tasks.items() if t.hparams)
        + "). Hold: the first evaluation "
        f"step from which {k} consecutive evaluations (mean returns) are at or above the "
        "threshold; first hit: the first evaluation step at or above it; a run that never holds "
        "(reaches) it is censored at the budget (counted as the budget); held / reached: runs "
        "that do. Ratio: median steps / plain's median steps, 95 % paired bootstrap over seeds "
        "(< 1 is better). AUC: mean evaluation return over the budget; dAUC: median AUC - "
        "plain's (> 0 is better). Final: mean of the last three evaluations, median over seeds; "
        "dFinal: median final - plain's. Step 0: the return before any learning, median over "
        "seeds. ms/step: training wall-clock per env step "
        "(evaluation excluded), median over seeds, 1 torch thread per run. equivariant-matched: "
        "the equivariant agent at sqrt(|G|) x the hidden widths (about plain's parameters); "
        "plain-wide (a control, where it ran): the plain agent at those widths. canonical: the "
        "plain networks on canonical observations (a frame of the group named in brackets where "
        "it is not the row's); canonical-generic (a control, where it ran): a frame chosen "
        "without the spec's frame field (a finite group's along a seeded random direction; "
        "O(2)'s a seeded random equivariant reference and handedness).",
        "",
        "| env | variant | held | median steps to hold | hold ratio vs plain [95% CI] | reached | "
        "median first hit | first-hit ratio vs plain [95% CI] | median AUC | "
        "dAUC vs plain [95% CI] | median final | dFinal vs plain [95% CI] | median step 0 | "
        "ms/step | params |",
        "|" + "---|" * 15,
    ]
    summary, done = {}, 0
    listed = list(variants) + [c for c in CONTROLS if c not in variants]  # controls where they ran
    for env_id, task in tasks.items():
        per = {}
        for v in listed:
            results = [r for seed in range(task.seeds)
                       if (r := load_result(out, env_id, v, seed, task)) is not None]
            done += len(results) if v in variants else 0
            if results:
                per[v] = summarise_variant(results, task, k)
        if not per:
            continue
        summary[env_id] = {}
        for v, s in per.items():
            row = {"hold_k": k, "held": s["hold_count"], "reached": s["first_count"]}
            row.update({key: s[key] for key in (
                "runs", "median_hold", "median_hold_censored", "median_first", "median_first_censored",
                "median_auc", "median_final", "median_initial", "ms_per_step", "parameters")})
            hold = first = dauc = dfinal = "-"
            if v != "plain" and "plain" in per:
                c = compare(s, per["plain"])
                hold, first = fmt_ratio(c, s, per["plain"], "hold"), fmt_ratio(c, s, per["plain"], "first")
                dauc, dfinal = fmt_diff(c, "auc"), fmt_diff(c, "final")
                row.update({key: list(val) if isinstance(val, tuple) else val for key, val in c.items()})
            summary[env_id][v] = row
            gp = group_path(out, env_id)
            gname = json.loads(gp.read_text()).get("name", "?") if gp.exists() else "?"
            fp = frame_group_path(out, env_id)
            label = v
            if v.startswith("canonical") and fp.exists() and (fname := json.loads(fp.read_text()).get("name")) != gname:
                label = f"{v} ({fname})"
            lines.append(
                f"| {env_id} ({gname}; thr {task.threshold:g}, budget {task.budget}) | {label} | "
                f"{s['hold_count']}/{s['runs']} | {fmt_steps(s, 'hold', task.budget)} | {hold} | "
                f"{s['first_count']}/{s['runs']} | {fmt_steps(s, 'first', task.budget)} | {first} | "
                f"{s['median_auc']:.1f} | {dauc} | {s['median_final']:.1f} | {dfinal} | "
                f"{s['median_initial']:.1f} | {s['ms_per_step']:.2f} | {s['parameters']} |"
            )
        plot_curves(out / f"curves_{env_id}{suffix}.png", env_id, task, per)
    planned = sum(t.seeds for t in tasks.values()) * len(variants)
    if done < planned:
        lines[1:1] = ["", f"**Partial: {done} of the {planned} planned runs have finished**; "
                      "the benchmark resumes where it stopped when run again.", ""]
    table = "\n".join(lines) + "\n"
    (out / f"summary{suffix}.md").write_text(table)
    (out / f"summary{suffix}.json").write_text(json.dumps(summary, indent=2) + "\n")
    return table


def plot_curves(path: Path, env_id: str, task: Task, per: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for v, s in per.items():
        steps, curves = s["curves"]
        mean, std = curves.mean(0), curves.std(0)
        ax.plot(steps, mean, label=f"{v} ({len(curves)} seeds)")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.axhline(task.threshold, color="k", ls="--", lw=0.8, label=f"threshold {task.threshold:g}")
    ax.set(xlabel="environment steps", ylabel="evaluation return",
           title=f"{env_id}: mean +- std over seeds")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ----------------------------------------------------------------------------- main


def parse_hparams(ap, items: list[str], tasks) -> dict:
    """``KEY=VALUE`` items as a dict (values as JSON, else strings), checked against each env's
    agent configuration before any run starts."""
    from torchsym.envs import get_spec
    from torchsym.rl.train import _config  # what train() checks its hyper-parameters with

    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            ap.error(f"--hparams takes KEY=VALUE items, got {item!r}")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    for env_id in tasks:
        discrete = env_id not in NAMED_ONLY and get_spec(env_id).discrete
        try:
            _config(discrete, env_id, out)
        except ValueError as exc:
            ap.error(f"--hparams for {env_id}: {exc}")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), choices=list(TASKS),
                    help=f"default: {' '.join(DEFAULT_ENVS)}; {' '.join(NAMED_ONLY)} runs only when named")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(AGENTS),
                    help=f"default: {' '.join(VARIANTS)}; the control {' '.join(CONTROLS)} runs only when named")
    ap.add_argument("--seeds", type=int, help="seeds per env (default: 10, CartPole 20)")
    ap.add_argument("--quick", action="store_true", help="2 seeds, short budgets: a few minutes")
    ap.add_argument("--jobs", type=int, default=2, help="processes running runs (default 2; with "
                    "--backend ray the CPUs of the local runtime)")
    ap.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="local: a process pool; ray: each run a Ray task (pip install 'torchsym[ray]')")
    ap.add_argument("--address", default=None, help="with --backend ray: the cluster to join (default: a local runtime)")
    ap.add_argument("--out", type=Path, help="output folder (default benchmarks/results/rl_sample_efficiency)")
    ap.add_argument("--summarise", action="store_true", help="only summarise finished runs")
    ap.add_argument("--hold", type=int, default=HOLD, metavar="K",
                    help=f"consecutive evaluations at the threshold that hold it (default {HOLD})")
    ap.add_argument("--hparams", nargs="+", default=[], metavar="KEY=VALUE",
                    help="overrides of torchsym.rl.DEFAULTS for every run, values as JSON (e.g. target_tau=0.005)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.seeds is not None and args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.hold < 1:
        ap.error(f"--hold must be >= 1, got {args.hold}")
    base = QUICK if args.quick else TASKS
    tasks = {e: base[e] for e in args.envs}
    if args.hparams:
        hparams = parse_hparams(ap, args.hparams, tasks)
        tasks = {e: Task(**{**asdict(t), "hparams": hparams}) for e, t in tasks.items()}
    if args.seeds is not None:
        tasks = {e: Task(**{**asdict(t), "seeds": args.seeds}) for e, t in tasks.items()}
    default = ROOT / "runs" / "rl_sample_efficiency_quick" if args.quick else RESULTS
    out = args.out or default
    out.mkdir(parents=True, exist_ok=True)
    if not args.summarise:
        for env_id in tasks:
            benchmark_group(out, env_id)
            if any(v.startswith("canonical") for v in args.variants):
                frame_group(out, env_id)
        run_all(out, tasks, args.variants, args.jobs, args.backend, args.address)
    # a selection other than the default table (fewer envs, other variants, more seeds, another
    # hold length) writes its own summary files, not over the full table's
    selection = list(args.envs) == list(DEFAULT_ENVS) and list(args.variants) == list(VARIANTS)
    suffix = "" if selection and args.seeds is None else "_" + "_".join(
        ["+".join(args.envs), "+".join(args.variants)] + ([f"{args.seeds}seeds"] if args.seeds else []))
    suffix += f"_hold{args.hold}" if args.hold != HOLD else ""
    table = summarise(out, tasks, args.variants, args.quick, suffix, args.hold)
    print("\n" + table)
    print(f"runs, summary{suffix}.md, summary{suffix}.json and curves_<env>{suffix}.png in {out}")


if __name__ == "__main__":
    main()
