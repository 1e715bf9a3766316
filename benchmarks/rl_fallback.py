"""Why CartPole agents fall back after reaching the threshold: how often, and how their episodes end.

    .venv/bin/python benchmarks/rl_fallback.py [--out DIR] [--variants ...] [--from-step S]
    .venv/bin/python benchmarks/rl_fallback.py --replay VARIANT SEED STEP [--out DIR]

The first form reads the sample-efficiency benchmark's finished CartPole-v1 runs (default
``benchmarks/results/rl_sample_efficiency``; no training) and reports, per variant, the share of
evaluations from step ``S`` on (default: half the budget) at or above the threshold (475): the
mean over seeds of each run's share, with a 95 % bootstrap interval over seeds (the benchmark's:
2000 resamples),
and the paired difference to plain on the seeds both have. A variant that stays once it gets
there scores near 1; one that falls back and recovers scores about the share of time it spends
at 500.

The second form retrains one run of the benchmark (same variant, seed, group and
hyper-parameters, so the same network as the committed run at ``STEP``: one torch thread,
seeded) and plays its greedy policy from that run's ten evaluation start states. Per episode:
its length, what ended it (the pole past 12 degrees, the cart past 2.4, or the 500-step limit),
and the median over its steps of the action gap ``|Q(s, a1) - Q(s, a2)|`` relative to
``max |Q(s, .)|``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rl_sample_efficiency import AGENTS, RESULTS, TASKS, bootstrap, frame_group_path, group_path, run_dir

ENV = "CartPole-v1"
X_LIMIT, THETA_LIMIT = 2.4, 12 * 2 * np.pi / 360  # gymnasium's CartPole termination bounds


def late_shares(out: Path, variant: str, threshold: float, start: int) -> dict[int, float]:
    """Seed -> the share of a finished run's evaluations from ``start`` at or above ``threshold``."""
    shares = {}
    for path in sorted((out / "runs" / ENV / variant).glob("seed*/result.json")):
        r = json.loads(path.read_text())
        steps, curve = np.array(r["curve_steps"]), np.array(r["curve"])
        shares[int(r["seed"])] = float((curve[steps >= start] >= threshold).mean())
    return shares


def summary(out: Path, variants: list[str], start: int | None) -> str:
    task = TASKS[ENV]
    start = task.budget // 2 if start is None else start
    plain = late_shares(out, "plain", task.threshold, start)
    lines = [f"{ENV}: share of evaluations at or above {task.threshold:g} from step {start} on "
             "(mean over seeds [95 % bootstrap]); difference to plain on shared seeds",
             "", "| variant | seeds | share at the threshold | minus plain's |", "|---|---|---|---|"]
    for variant in variants:
        shares = late_shares(out, variant, task.threshold, start)
        if not shares:
            continue
        v = np.array(list(shares.values()))
        lo, hi = bootstrap(lambda x, _: x.mean(), v, v)
        diff = "-"
        shared = sorted(set(shares) & set(plain))
        if variant != "plain" and shared:
            a, b = np.array([shares[s] for s in shared]), np.array([plain[s] for s in shared])
            dlo, dhi = bootstrap(lambda x, y: x.mean() - y.mean(), a, b)
            diff = f"{a.mean() - b.mean():+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
        lines.append(f"| {variant} | {len(v)} | {v.mean():.2f} [{lo:.2f}, {hi:.2f}] | {diff} |")
    return "\n".join(lines)


def replay(out: Path, variant: str, seed: int, step: int) -> str:
    """Retrain one benchmark run to ``step`` and play its greedy policy (see the module docstring)."""
    import gymnasium as gym
    import torch

    from torchsym import Group
    from torchsym.rl import train
    from torchsym.rl.train import EVAL_SEED

    agent, extra = AGENTS[variant]
    if extra:
        raise SystemExit(f"--replay takes the variants without extra settings, not {variant!r}")
    group = Group.load((frame_group_path if variant.startswith("canonical") else group_path)(out, ENV))
    task = json.loads((run_dir(out, ENV, variant, seed) / "result.json").read_text())["task"]
    r = train(ENV, agent, steps=step, seed=seed, group=group, eval_every=task["eval_every"],
              eval_episodes=task["eval_episodes"], progress=False, **task.get("hparams", {}))
    learner, env = r.agent, gym.make(ENV)
    lines = [f"{variant} seed {seed} at step {step}: evaluation return {r.eval_returns[-1]:.1f}"]
    for k in range(task["eval_episodes"]):
        obs, _ = env.reset(seed=EVAL_SEED + 1000 * seed + k)
        gaps, done, n = [], False, 0
        while not done:
            with torch.no_grad():
                q = learner.q(learner._inputs(torch.as_tensor(obs, dtype=torch.float32))).numpy()
            gaps.append(abs(q[1] - q[0]) / max(1e-9, np.abs(q).max()))
            obs, _, terminated, truncated, _ = env.step(int(q.argmax()))
            done, n = terminated or truncated, n + 1
        why = ("cart past 2.4" if abs(obs[0]) > X_LIMIT else "pole past 12 deg") if terminated else "time limit"
        lines.append(f"  episode {k}: {n:3d} steps, ended by {why:16s} median relative action gap "
                     f"{np.median(gaps):.2e}")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS, help="the sample-efficiency benchmark's folder")
    ap.add_argument("--variants", nargs="+", default=["plain", "equivariant", "augment", "equivariant-matched",
                                                      "canonical", "plain-wide", "canonical-generic"],
                    choices=list(AGENTS))
    ap.add_argument("--from-step", type=int, default=None, help="first step counted (default: half the budget)")
    ap.add_argument("--replay", nargs=3, metavar=("VARIANT", "SEED", "STEP"))
    args = ap.parse_args(argv)
    if args.replay:
        variant, seed, step = args.replay
        if variant not in AGENTS:
            ap.error(f"--replay: variant must be one of {sorted(AGENTS)}, got {variant!r}")
        if not (seed.isdigit() and step.isdigit() and int(step) >= 1):
            ap.error(f"--replay: SEED and STEP must be integers (STEP >= 1), got {seed!r} {step!r}")
        if not (run_dir(args.out, ENV, variant, int(seed)) / "result.json").exists():
            ap.error(f"--replay: no finished run {variant} seed {seed} in {args.out}")
        print(replay(args.out, variant, int(seed), int(step)))
        return
    print(summary(args.out, args.variants, args.from_step))


if __name__ == "__main__":
    main()
