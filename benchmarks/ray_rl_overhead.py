"""The RL benchmark on Ray against its process pool, on the same runs: the whole command's wall time.

    .venv/bin/python benchmarks/ray_rl_overhead.py [--repeats 3] [--seeds 2]
        [--envs InvertedPendulum-v5 CartPole-v1] [--variants plain augment] [--full]

Runs ``rl_sample_efficiency.py --quick`` (``--full``: the benchmark's own budgets) on the same
selection into a fresh folder, once with
``--jobs 2`` (two worker processes) and once with ``--backend ray`` (a local runtime of 2 CPUs,
one task per run), alternating which goes first, ``--repeats`` times. Each figure is a whole
command (start-up, Ray's runtime included, down to the summary table); the ratio Ray / pool is
taken pair by pair, and its median [min, max] reported.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCH = Path(__file__).with_name("rl_sample_efficiency.py")


def timed(extra: list[str], selection: list[str]) -> float:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(BENCH), *selection, "--out", out, *extra], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--envs", nargs="+", default=["InvertedPendulum-v5", "CartPole-v1"])
    ap.add_argument("--variants", nargs="+", default=["plain", "augment"])
    ap.add_argument("--full", action="store_true", help="the benchmark's budgets, not --quick's")
    args = ap.parse_args(argv)
    selection = ([] if args.full else ["--quick"]) + ["--envs", *args.envs, "--variants", *args.variants, "--seeds", str(args.seeds)]
    configs = {"pool": ["--jobs", "2"], "ray": ["--backend", "ray", "--jobs", "2"]}
    times = {k: [] for k in configs}
    for r in range(args.repeats):
        for name in (("pool", "ray") if r % 2 == 0 else ("ray", "pool")):
            times[name].append(timed(configs[name], selection))
            print(f"repeat {r}: {name} {times[name][-1]:.1f} s", flush=True)
    ratios = [a / b for a, b in zip(times["ray"], times["pool"])]
    runs = len(args.envs) * len(args.variants) * args.seeds
    print(f"\n| {runs} {'full' if args.full else 'quick'} runs ({' '.join(args.envs)}; {' '.join(args.variants)}; {args.seeds} seeds) "
          "| median | min / max |")
    print("|---|---|---|")
    for name, ts in times.items():
        label = "two worker processes (--jobs 2)" if name == "pool" else "Ray tasks, local runtime of 2 CPUs"
        print(f"| {label} | {statistics.median(ts):.1f} s | {min(ts):.1f} / {max(ts):.1f} |")
    print(f"| Ray / processes, paired | {statistics.median(ratios):.3f}x | {min(ratios):.3f} / {max(ratios):.3f} |")


if __name__ == "__main__":
    main()
