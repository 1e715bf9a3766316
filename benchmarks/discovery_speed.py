"""Speed of the candidate test: the paper's loop vs a cKDTree vs torchsym (one process).

    .venv/bin/python benchmarks/discovery_speed.py [--quick]

Buffer: a FetchPush-like workspace, 7500 points in an upper half-ball (a table blocks z -> -z)
of radius 0.5 (about the Fetch gripper's reach around its reset position) and, as a denser
case, 0.25; num_tests 500, epsilon 0.1, the paper's full candidate set: 3 x 185 rotations about
the coordinate axes + 3 coordinate reflections = 558 candidates.

(a) the paper's pseudo-code as written: a Python loop over candidates and tests, one numpy
    distance scan per test. Timed on a subset of candidates and extrapolated to 558 (printed).
(b) the same tests answered by one scipy cKDTree query (tree built once, included), with scipy's
    default of one worker (the issue's peer) and, for reference, with every core (torch uses them
    too: 2 threads on the 2-core machine of BENCHMARKS.md).
(c) torchsym paper mode, ``discover(points, method="paper", num_tests=500)``; its candidate-test
    stage alone is reported too.
Speeds are medians of several runs after untimed warm-up calls (both (b) and (c); the first
call of (c) in the process is printed too), quoted as ratios measured in this process; (b) and
(c) alternate in blocks of three calls, and (c) vs (b) is the median over the blocks of the
ratio of their medians.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.transforms import rotation_3d


def paper_candidates(increment=0.034):
    count = int(math.ceil(2 * math.pi / increment - 1e-12))
    angles = torch.arange(count, dtype=torch.float64) * increment
    mats = [rotation_3d(torch.eye(3, dtype=torch.float64)[i].expand(count, 3), angles) for i in range(3)]
    flips = torch.stack([torch.diag(torch.where(torch.arange(3) == i, -1.0, 1.0)) for i in range(3)]).double()
    return torch.cat(mats + [flips]).numpy()


def loop_confidences(buffer, mats, num_tests, eps, rng):
    out = []
    for m in mats:
        works = 0
        for _ in range(num_tests):
            a = buffer[rng.integers(len(buffer))]
            b = m @ a
            if np.sqrt(((buffer - b) ** 2).sum(axis=1)).min() <= eps:
                works += 1
        out.append(works / num_tests)
    return np.array(out)


def kdtree_confidences(buffer, mats, num_tests, eps, rng, workers=1):
    from scipy.spatial import cKDTree

    tree = cKDTree(buffer)
    idx = rng.integers(len(buffer), size=(len(mats), num_tests))
    queries = np.einsum("kij,ktj->kti", mats, buffer[idx]).reshape(-1, 3)
    dist, _ = tree.query(queries, k=1, distance_upper_bound=eps * (1 + 1e-12), workers=workers)
    return (dist <= eps).reshape(len(mats), num_tests).mean(axis=1)


def timed(fn, repeats, warmup=0):
    """Median seconds of ``repeats`` calls after ``warmup`` untimed ones, and the last output."""
    for _ in range(warmup):
        fn()
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 1e6 buffer")
    ap.add_argument("--device", default="cpu", help="device for torchsym (c); (a) and (b) run on the CPU")
    args = ap.parse_args(argv)
    global DEVICE
    DEVICE = args.device
    torch.set_num_threads(max(1, torch.get_num_threads()))
    eps, num_tests, n = 0.1, 500, 7500
    mats = paper_candidates()
    rng = np.random.default_rng(0)
    reps = 3 if args.quick else 5
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, torchsym on {DEVICE}; buffer {n} x 3, "
          f"{num_tests} tests, {len(mats)} candidates, epsilon {eps}")
    for radius in (0.5, 0.25):
        print(f"--- half-ball of radius {radius}")
        compare(demo_points("dome", n, seed=0) * radius, mats, eps, num_tests, rng, reps, 6 if args.quick else 12)

    sizes = [100_000] if args.quick else [100_000, 1_000_000]
    for m in sizes:
        big_t = demo_points("dome", m, seed=1) * 0.5
        big = big_t.double().numpy()
        big_t = big_t.to(DEVICE)
        tb, _ = timed(lambda: kdtree_confidences(big, mats, num_tests, eps, rng), 1 if m > 1e5 else 3, warmup=1)
        tc, r = timed(lambda: torchsym.discover(big_t, method="paper", num_tests=num_tests, epsilon=eps),
                      1 if m > 1e5 else 3, warmup=1)
        print(f"buffer {m:>8} (radius 0.5): (b) cKDTree {tb:7.2f} s   (c) torchsym {tc:7.2f} s "
              f"(tests {r.timings['test']:.2f} s)  (b)/(c) {tb / tc:5.2f}x")

    buffer_t = (demo_points("dome", n, seed=0) * 0.5).to(DEVICE)
    tcal, r = timed(lambda: torchsym.discover(buffer_t), 3 if args.quick else 5, warmup=1)
    stages = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in r.timings.items())
    print(f"calibrated mode on the 7500-point buffer (radius 0.5): {tcal:.2f} s ({stages}); group {r.group.name}")
    return 0


DEVICE = "cpu"


def _sync():
    if DEVICE.startswith("cuda"):
        torch.cuda.synchronize()


def compare(buffer_t, mats, eps, num_tests, rng, reps, subset):
    buffer = buffer_t.double().numpy()
    buffer_t = buffer_t.to(DEVICE)

    pick = np.linspace(0, len(mats) - 1, subset).astype(int)
    t_loop, _ = timed(lambda: loop_confidences(buffer, mats[pick], num_tests, eps, rng), 1)
    t_a = t_loop / subset * len(mats)
    print(f"(a) paper loop:   {t_a:8.2f} s  (extrapolated from {subset} candidates: {t_loop:.2f} s)")

    t_b2, _ = timed(lambda: kdtree_confidences(buffer, mats, num_tests, eps, rng, workers=-1), reps, warmup=2)

    stage = []

    def run_c():
        r = torchsym.discover(buffer_t, method="paper", num_tests=num_tests, epsilon=eps)
        _sync()
        stage.append(r.timings["test"])
        return r

    t_cold, _ = timed(run_c, 1)  # the first call in this process: caches and scratch buffers fill
    timed(run_c, 2)  # untimed warm-up, as (b)'s
    kdtree_confidences(buffer, mats, num_tests, eps, rng)
    stage.clear()
    # (b) and (c) alternate in blocks of three calls, so that both see the same machine (the shared
    # machines here swing by 30 % and more within a minute, which one block of (b) then one of (c)
    # turns into a swing of the ratio); the median of a block drops its first call, which pays for
    # the switch (the other method's large arrays freed and the heap trimmed: page faults)
    t_bs, t_cs, ratios = [], [], []
    for _ in range(reps):
        block_b, block_c = [], []
        for _ in range(3):
            t0 = time.perf_counter()
            conf_b = kdtree_confidences(buffer, mats, num_tests, eps, rng)
            block_b.append(time.perf_counter() - t0)
        for _ in range(3):
            t0 = time.perf_counter()
            rep = run_c()
            block_c.append(time.perf_counter() - t0)
        t_bs += block_b
        t_cs += block_c
        ratios.append(statistics.median(block_b) / statistics.median(block_c))
    t_b, t_c, t_ct = statistics.median(t_bs), statistics.median(t_cs), statistics.median(stage)
    ratio = statistics.median(ratios)
    print(f"(b) cKDTree:      {t_b * 1e3:8.1f} ms  (scipy's default, one worker)")
    print(f"    cKDTree, workers=-1 (every core, as torch's threads): {t_b2 * 1e3:.1f} ms")
    conf_c = np.concatenate([f.confidence.numpy() for f in rep.families])
    print(f"(c) torchsym:     {t_c * 1e3:8.1f} ms total, {t_ct * 1e3:.1f} ms candidate tests "
          f"(group assembly {rep.timings['group'] * 1e3:.1f} ms); group {rep.group.name}; "
          f"the process's first call {t_cold * 1e3:.1f} ms")
    diff = np.abs(conf_b - conf_c)
    se = np.sqrt(2 * np.clip(conf_b * (1 - conf_b), 1e-4, None) / num_tests)
    print(f"    confidences (b) vs (c): mean |diff| {diff.mean():.4f}, max {diff.max():.3f}, "
          f"share within 3 binomial SE {(diff <= 3 * se + 1e-9).mean():.3f}")
    print(f"    speed-up (c) vs (a): {t_a / t_c:8.0f}x   (c) vs (b): {ratio:6.1f}x (median of {reps} "
          f"alternating blocks; of all calls' medians {t_b / t_c:.1f}x)   [test stage alone: {t_a / t_ct:.0f}x, "
          f"{t_b / t_ct:.1f}x]   (c) vs (b, every core): {t_b2 / t_c:.1f}x")


if __name__ == "__main__":
    sys.exit(main())
