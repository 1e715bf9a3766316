"""Points and env steps online discovery needs to decide, against the paper's batch buffers.

    .venv/bin/python benchmarks/online_points.py [--seeds 5] [--envs InvertedPendulum-v5,Reacher-v5]
                                                 [--cap 20000] [--json OUT]
    .venv/bin/python benchmarks/online_points.py --clouds [--seeds 5] [--names square,box] [--json OUT]
    .venv/bin/python benchmarks/online_points.py --cost

For each env and seed, ``torchsym.discovery.explore_online`` runs the paper's exploration actor and
stops when the tracker is decided (or at ``--cap`` points). Reported per env: how often it
decided, how often the confirmed group is the right one (InvertedPendulum: holds the cart
mirror x -> -x; Reacher: O(2); FetchPush: holds the left/right mirror y -> -y, the group the
batch test finds on the kinematic workspace), the median and range of the points and env steps
it took (over decided seeds), and the batch baseline: the paper's buffer size times the
oversampling ``collect`` uses to fill it (the env steps a batch buffer costs). Seeds 500+ (not
used in development).

``--clouds``: the demo clouds (:mod:`torchsym.datasets`) as streams, each moved to a random
offset (uniform in a box of side 10) and turned by a random angle about z, replayed in batches of
500 through ``discover(points, online=True)`` (20 000 points in 2-D, 16 000 in 3-D). Reported:
decided, the right group (the cloud's own), points to decide, and the centre's error (in the
directions the group moves) over the point spacing at the decision. Point seeds 600000+,
placements 610000+.

``--cost``: one tracker fed a 200 000-point stream of the square (D4, a hypothesis under watch the
whole time) in batches of 1000; the seconds of each update that raised no proposal, median over
the updates in each stretch of the stream, as ratios to the first stretch's (one process): the
cost of an update does not grow with the stream once the reference reservoir is full. Then the
tracker's whole CPU time over a training-length stream (30 000 points of the demo band and ring,
fed 500 at a time as ``train(group="online")`` feeds it; seeds 630000+).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from torchsym.discovery import explore_online
from torchsym.envs.explore import EXPLORATION_DEFAULTS, OVERSAMPLE

PAPER_BUFFER = {"InvertedPendulum-v5": 1000, "Reacher-v5": 1000, "FetchPush-v4": 5000}
SEED0 = 500


def _cell(median, span) -> str:
    """``median [min-max]``, or ``-`` when nothing was decided."""
    return "-" if median is None else f"{median:,.0f} [{span[0]:,}-{span[1]:,}]"


def _right(env_id: str, group) -> bool:
    if env_id == "Reacher-v5":
        return group.name == "O(2)"
    if group.order == 1:
        return False
    d = group.dim
    flip = 0 if env_id == "InvertedPendulum-v5" else 1  # the cart's x; the gripper's y
    mirror = torch.eye(d, dtype=torch.float64)
    mirror[flip, flip] = -1.0
    return group.contains(mirror, atol=0.02)


CLOUDS = {"square": "D4", "rectangle": "D2", "triangle": "D3", "pinwheel": "C4", "reacher": "O(2)", "ell": "C1",
          "box": "D2h", "cube": "Oh", "cylinder": "Dinfh", "dome": "Cinfv"}


def _clouds(seeds: int, names: list[str]) -> list[dict]:
    import math

    import torchsym
    from torchsym.datasets import DEMOS, demo_points

    rows = []
    for name in names:
        truth, dim = CLOUDS[name], DEMOS[name][0]
        runs = []
        for k in range(seeds):
            n = 20_000 if dim == 2 else 16_000
            pts = demo_points(name, n, seed=600_000 + k).double()
            gen = torch.Generator().manual_seed(610_000 + k)
            theta = float(torch.rand(1, generator=gen)) * 2 * math.pi
            turn = torch.eye(dim, dtype=torch.float64)
            turn[:2, :2] = torch.tensor([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
            offset = (torch.rand(dim, generator=gen, dtype=torch.float64) - 0.5) * 10
            t0 = time.perf_counter()
            rep = torchsym.discover(pts @ turn.T + offset, online=True, seed=k)
            seconds = time.perf_counter() - t0
            right = rep.group.name == truth
            err = None
            if rep.centre is not None and rep.decided_at:
                from scipy.spatial import ConvexHull

                spacing = (ConvexHull(pts.numpy()).volume / rep.decided_at) ** (1 / dim)
                # the clouds' symmetry centres are at the origin (the ell has none), in the
                # directions the group moves: the dome's height along its axis is no centre
                from torchsym.discovery.centre import moved_directions

                elements = rep.group.elements if rep.group.is_finite else rep.group.discretize(8).elements
                basis = moved_directions(elements.double())
                err = float((basis.T @ (rep.centre - offset)).norm()) / spacing
            runs.append({"seed": k, "group": rep.group.name, "right": right, "decided_at": rep.decided_at,
                         "centre_error": err, "seconds": seconds})
            print(f"  {name} seed {k}: {rep.group.name} decided_at={rep.decided_at} centre/spacing={err} "
                  f"({seconds:.1f} s)", flush=True)
        decided = [r["decided_at"] for r in runs if r["decided_at"]]
        errs = [r["centre_error"] for r in runs if r["centre_error"] is not None]
        rows.append({"cloud": name, "truth": truth, "seeds": seeds, "decided": len(decided),
                     "right": sum(r["right"] for r in runs),
                     "points_median": statistics.median(decided) if decided else None,
                     "points_range": [min(decided), max(decided)] if decided else None,
                     "centre_median": statistics.median(errs) if errs else None, "centre_max": max(errs) if errs else None,
                     "seconds_median": statistics.median(r["seconds"] for r in runs), "runs": runs})
    print("\n| cloud | group | decided | right group | points to decide, median [range] "
          "| centre error / spacing: median, max | seconds, median |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        pts = _cell(r["points_median"], r["points_range"])
        cen = "-" if r["centre_median"] is None else f"{r['centre_median']:.3f}, {r['centre_max']:.3f}"
        print(f"| {r['cloud']} | {r['truth']} | {r['decided']}/{r['seeds']} | {r['right']}/{r['seeds']} | {pts} | {cen} | "
              f"{r['seconds_median']:.1f} |")
    return rows


def _cost() -> None:
    from torchsym import OnlineDiscovery
    from torchsym.datasets import demo_points

    stream = demo_points("square", 200_000, seed=620_000).double()
    tracker = OnlineDiscovery(2, seed=0)
    times = []
    for batch in stream.split(1000):
        proposals = tracker._last_proposal
        tested = sum(h.matrices.shape[0] for h in tracker.hypotheses if h.status in ("pending", "confirmed"))
        t0 = time.perf_counter()
        tracker.update(batch)
        if tracker._last_proposal == proposals and tested:  # no proposal in this update
            times.append((tracker.num_points, time.perf_counter() - t0, tested))
    stretches = [(2_000, 10_000), (10_000, 20_000), (40_000, 60_000), (90_000, 110_000), (180_000, 200_000)]
    print(f"watching {[h.group.name for h in tracker.hypotheses if h.status == 'confirmed']}, "
          f"reference {tracker._ref.shape[0]} points")
    print("| stream points | elements tested | median ms per 1000-point update | per element | ratio to 2k-10k, per element |")
    print("|---|---|---|---|---|")
    first = None
    for lo, hi in stretches:
        part = [(t, k) for n, t, k in times if lo < n <= hi]
        per = statistics.median(t / (k + 1) for t, k in part)  # the batch's own points are queried too
        first = first or per
        print(f"| {lo:,}-{hi:,} | {statistics.median(k for _, k in part):.0f} | "
              f"{1e3 * statistics.median(t for t, _ in part):.1f} | {1e3 * per:.2f} | {per / first:.2f} |")
    _run_cost()


def _run_cost(points: int = 30_000, seeds: int = 3) -> None:
    """The tracker's whole share of a ``train(group="online")`` run: CPU seconds of the process
    for a training-length stream, set up as training sets it up, in the batches training feeds."""
    from torchsym.datasets import demo_points
    from torchsym.discovery.streams import stream_tracker
    from torchsym.rl.online import EVERY

    print(f"\n| env (demo cloud) | tracker CPU seconds per {points:,}-point run, median [range] over {seeds} seeds |")
    print("|---|---|")
    for env_id, cloud in (("InvertedPendulum-v5", "band"), ("Reacher-v5", "reacher")):
        cpu = []
        for k in range(seeds):
            stream = demo_points(cloud, points, seed=630_000 + k).double()
            tracker = stream_tracker(env_id, 2, k)
            t0 = time.process_time()
            for batch in stream.split(EVERY):
                tracker.update(batch)
            cpu.append(time.process_time() - t0)
        print(f"| {env_id} ({cloud}) | {statistics.median(cpu):.1f} [{min(cpu):.1f}-{max(cpu):.1f}] |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--envs", default=",".join(PAPER_BUFFER))
    ap.add_argument("--cap", type=int, default=20_000)
    ap.add_argument("--json", default=None)
    ap.add_argument("--clouds", action="store_true", help="the demo clouds as streams instead of the envs")
    ap.add_argument("--names", default=None, help="with --clouds: these clouds only (comma-separated)")
    ap.add_argument("--cost", action="store_true", help="the cost of an update along a long stream")
    args = ap.parse_args()
    if args.cost:
        _cost()
        return
    if args.clouds:
        rows = _clouds(args.seeds, args.names.split(",") if args.names else list(CLOUDS))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=1)
        return
    rows = []
    for env_id in args.envs.split(","):
        runs = []
        for seed in range(SEED0, SEED0 + args.seeds):
            t0 = time.perf_counter()
            rep = explore_online(env_id, seed=seed, max_points=args.cap, progress=False)
            runs.append({"seed": seed, "group": rep.group.name, "right": _right(env_id, rep.group),
                         "decided_at": rep.decided_at, "points": rep.num_points, "steps": rep.steps,
                         "hypotheses": len(rep.hypotheses), "seconds": time.perf_counter() - t0})
            print(f"  {env_id} seed {seed}: {rep.group.name} right={runs[-1]['right']} decided_at={rep.decided_at} "
                  f"steps={rep.steps} ({runs[-1]['seconds']:.1f} s)", flush=True)
        decided = [r for r in runs if r["decided_at"] is not None]
        oversample = EXPLORATION_DEFAULTS.get(env_id, {}).get("oversample", OVERSAMPLE)
        batch = PAPER_BUFFER[env_id]
        row = {"env": env_id, "seeds": len(runs), "decided": len(decided), "right": sum(r["right"] for r in runs),
               "right_and_decided": sum(r["right"] for r in decided),
               "points_median": statistics.median([r["points"] for r in decided]) if decided else None,
               "points_range": [min(r["points"] for r in decided), max(r["points"] for r in decided)] if decided else None,
               "steps_median": statistics.median([r["steps"] for r in decided]) if decided else None,
               "steps_range": [min(r["steps"] for r in decided), max(r["steps"] for r in decided)] if decided else None,
               "batch_buffer": batch, "batch_steps": int(batch * oversample),
               "seconds_median": statistics.median(r["seconds"] for r in runs), "runs": runs}
        rows.append(row)
    print("\n| env | decided | right group | points to decide, median [range] | env steps, median [range] "
          "| paper's batch buffer (env steps) | seconds, median |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        pts, stp = _cell(r["points_median"], r["points_range"]), _cell(r["steps_median"], r["steps_range"])
        print(f"| {r['env']} | {r['decided']}/{r['seeds']} | {r['right']}/{r['seeds']} | {pts} | {stp} | "
              f"{r['batch_buffer']:,} ({r['batch_steps']:,}) | {r['seconds_median']:.1f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
