"""Wall-clock per environment step of the equivariant and augmenting agents, relative to plain.

    .venv/bin/python benchmarks/rl_step_speed.py [--envs ...] [--variants ...] [--repeats 5] [--steps 1200]

The sample-efficiency benchmark reports each run's ms/step, but its runs live in different
processes, minutes apart, on a shared machine. This one measures the ratio the issue asks for in
one process: for each environment, ``torchsym.rl.train`` runs each variant (plain, equivariant,
augment, equivariant-matched, canonical; the benchmark's variants, hyper-parameters and
groups; ``--variants`` picks some, plain always among them) for
``--steps`` steps, the variants
interleaved, ``--repeats`` times; updates start after 200 steps so the figure is dominated by
training steps (act, env step, store, one update), and evaluations are excluded. Reported:
median ms/step per variant (wall-clock) and the median of the per-repeat ratios to plain, in
wall-clock and in CPU time of the process (one torch thread, so CPU time is the work done; it does
not move when other processes share the cores, wall-clock does).

Groups: ``benchmarks/results/rl_sample_efficiency/groups/<env>.json`` when the sample-efficiency
benchmark has saved one (``<env>.frame.json`` for the canonical agent), else the spec's
(Reacher's O(2) discretised to D8).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from rl_sample_efficiency import AGENTS, RESULTS, VARIANTS, frame_group_path, group_path

ENVS = ("InvertedPendulum-v5", "CartPole-v1", "Reacher-v5")


def benchmark_group(env_id: str, variant: str = "plain"):
    """The sample-efficiency benchmark's group of ``variant`` (the canonical agent's frame may use
    a continuous one), else the spec's."""
    from torchsym import Group
    from torchsym.envs.specs import get_spec

    path = (frame_group_path if variant == "canonical" else group_path)(RESULTS, env_id)
    if path.exists():
        return Group.load(path)
    group = get_spec(env_id).default_group()
    return group if group.is_finite else group.discretize(8)


def measure(env_id: str, repeats: int, steps: int, variants=VARIANTS) -> tuple[dict, dict]:
    """``(wall ms/step, CPU ms/step)``, each ``{variant: [one per repeat]}``."""
    from torchsym.rl import train

    groups = {v: benchmark_group(env_id, v) for v in variants}
    ms: dict[str, list[float]] = {v: [] for v in variants}
    cpu: dict[str, list[float]] = {v: [] for v in variants}
    for r in range(repeats):
        for v in variants:
            agent, extra = AGENTS[v]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # the pendulum's approximate mirror
                result = train(env_id, agent, steps=steps, seed=r, group=groups[v], eval_every=steps,
                               eval_episodes=1, progress=False, learning_starts=200, **extra)
            ms[v].append(result.ms_per_step)
            cpu[v].append(result.cpu_ms_per_step)
    return ms, cpu


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--repeats", type=int, default=5, help="interleaved repeats (default 5)")
    ap.add_argument("--steps", type=int, default=1200, help="steps per run (default 1200)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                    help="variants to time (plain is always timed: the ratios' baseline)")
    args = ap.parse_args(argv)
    variants = ["plain"] + [v for v in args.variants if v != "plain"]
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    if args.steps < 400:
        ap.error(f"--steps must be >= 400 (updates start at 200), got {args.steps}")
    others = variants[1:]
    print(f"| env | group | ms/step {' / '.join(variants)} | "
          + " | ".join(f"{v} / plain (wall, CPU)" for v in others) + " |")
    print("|---|---|---|" + "---|" * len(others))
    for env_id in args.envs:
        ms, cpu = measure(env_id, args.repeats, args.steps, variants)

        def ratio(d, v):
            return float(np.median(np.array(d[v]) / np.array(d["plain"])))

        per_step = " / ".join(f"{float(np.median(ms[v])):.2f}" for v in variants)
        ratios = " | ".join(f"{ratio(ms, v):.2f}x, {ratio(cpu, v):.2f}x" for v in others)
        print(f"| {env_id} | {benchmark_group(env_id).name} | {per_step} | {ratios} |", flush=True)


if __name__ == "__main__":
    main()
