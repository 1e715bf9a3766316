"""Exploration throughput: one process, vector envs, and Ray workers, in one process.

    .venv/bin/python benchmarks/ray_exploration.py [--env FetchPush-v4] [--points 500] [--repeats 2]
        [--nodes 2]

``collect(env, points)`` with the env's own oversampling (FetchPush: 12x, so 6000 raw points
for 500), timed per call (the local Ray runtime started once before, its start reported apart),
configurations interleaved, ``--repeats`` times; reported: the median time, raw points per
second and the speed-up over one process, min / max. Each Ray call starts its workers afresh
(an actor imports torchsym and makes its env), which is the overhead a 1-worker run shows.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="FetchPush-v4")
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--nodes", type=int, default=2, help="simulated nodes of the multi-node check (one CPU each)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from torchsym.envs import collect
    from torchsym.envs.explore import EXPLORATION_DEFAULTS, OVERSAMPLE
    from torchsym.envs.ray_backend import ray_runtime

    start = time.perf_counter()
    ray = ray_runtime(num_cpus=2)
    print(f"local Ray runtime started in {time.perf_counter() - start:.1f} s")
    raw = args.points * EXPLORATION_DEFAULTS.get(args.env, {}).get("oversample", OVERSAMPLE)
    rows = {"one process": {}, "num_envs=2": {"num_envs": 2},
            "ray, 1 worker": {"backend": "ray", "num_workers": 1}, "ray, 2 workers": {"backend": "ray", "num_workers": 2}}
    times = {k: [] for k in rows}
    for _ in range(args.repeats):
        for name, kwargs in rows.items():
            t = time.perf_counter()
            collect(args.env, args.points, progress=False, **kwargs)
            times[name].append(time.perf_counter() - t)
    ray.shutdown()
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "_system_config": {"worker_niceness": 0}})
    for _ in range(args.nodes - 1):
        cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray_runtime(cluster.address)
    name = f"ray, {args.nodes} workers on {args.nodes} simulated nodes"
    times[name] = []
    try:
        for _ in range(args.repeats):
            t = time.perf_counter()
            collect(args.env, args.points, progress=False, backend="ray", num_workers=args.nodes,
                    address=cluster.address)
            times[name].append(time.perf_counter() - t)
    finally:
        ray.shutdown()
        cluster.shutdown()
    base = statistics.median(times["one process"])
    print(f"| {args.env}, {args.points} points ({raw:.0f} raw) | median | raw points / s | speed-up | min / max |")
    print("|---|---|---|---|---|")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"| {name} | {m:.1f} s | {raw / m:,.0f} | {base / m:.2f}x | {min(ts):.1f} / {max(ts):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
