"""Exploration and kinematic sampling speed, and the default `make run` job's wall time.

    .venv/bin/python benchmarks/exploration_speed.py [--quick]

Steps per second of the exploration actor (one env, and gymnasium's AsyncVectorEnv with 2
processes) for InvertedPendulum-v5, Reacher-v5 and FetchPush-v4; kinematic points per second
(torchsym.envs.sample_kinematics) at 1e5 and 1e6 points; and the wall time of
``torchsym discover`` with no argument (what ``make run`` runs). Medians of a few runs.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from torchsym.envs import collect, sample_kinematics


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller runs, no 1e6 kinematic buffer")
    args = ap.parse_args(argv)
    reps = 1 if args.quick else 3
    print("exploration actor: raw steps per second (collect gathers 3 x buffer_size steps)")
    for env, n in (("InvertedPendulum-v5", 2000), ("Reacher-v5", 2000), ("FetchPush-v4", 500)):
        for num_envs in (1, 2):
            t = timed(lambda: collect(env, n, seed=0, num_envs=num_envs, progress=False), reps)
            print(f"  {env:<20} num_envs={num_envs}: {3 * n / t:8.0f} steps/s ({t:.2f} s for {3 * n} steps, "
                  "including start-up and subsampling)", flush=True)
    print("kinematic sampling (float32, CPU, after the first call builds the chain)")
    sizes = (100_000,) if args.quick else (100_000, 1_000_000)
    for env in ("Reacher-v5", "FetchPush-v4"):
        sample_kinematics(env, 10, seed=0)
        for n in sizes:
            t = timed(lambda: sample_kinematics(env, n, seed=0), reps)
            print(f"  {env:<20} {n:>8} points: {t:6.2f} s ({n / t:9.0f} points/s)", flush=True)
    exe = Path(sys.executable).with_name("torchsym")
    t = timed(lambda: subprocess.run([str(exe), "discover", "--quiet"], check=True, capture_output=True), reps)
    print(f"`torchsym discover` (the make run job, Reacher-v5, 1000 points): {t:.2f} s end to end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
