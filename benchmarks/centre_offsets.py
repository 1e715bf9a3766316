"""Every demo cloud moved to a random offset: the same group as at the origin, about the right centre.

    .venv/bin/python benchmarks/centre_offsets.py [--seeds 10] [--names square,box] [--json OUT]

For each built-in cloud (2-D at 2000 points, 3-D at 4000) and seed, ``discover`` runs on the
cloud as generated and on the cloud moved by a random offset (uniform in a box of side 10),
both with the default ``centre="auto"``. Reported: how often the two groups agree (same name,
elements within a degree), the centre's error in the directions the group moves in units of
the point spacing ((hull volume / n)^(1/d)), median and max, and the centre's error over its
stated standard error (RMS per direction; 1 for an honest error), plus how often the cloud as
generated is reported about the origin exactly (the band and the propeller have their own
centres, ``CENTRES``). Point seeds 200000+ and offset seeds 300000+
(used neither by the tests nor in development).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
import warnings

import torch

import torchsym
from torchsym.datasets import DEMOS, demo_points
from torchsym.discovery.centre import moved_directions


# the clouds' own centres where they are not the origin (the middle of the band's cos theta range,
# the propeller's mid-height)
CENTRES = {"band": [0.0, (1 + math.cos(0.2)) / 2], "propeller": [0.0, 0.0, 0.25]}


def _spacing(x: torch.Tensor) -> float:
    from scipy.spatial import ConvexHull

    return (ConvexHull(x.numpy()).volume / x.shape[0]) ** (1 / x.shape[1])


def _same(a, b) -> bool:
    if a.name != b.name or a.is_finite != b.is_finite:
        return False
    if not a.is_finite:
        return True
    dist = (a.elements[:, None] - b.elements[None]).abs().amax(dim=(2, 3))
    return bool((dist.min(dim=1).values < math.sin(math.radians(1))).all())


def run(names, seeds: int) -> list[dict]:
    rows = []
    for name in names:
        d = DEMOS[name][0]
        n = 2000 if d == 2 else 4000
        same, at_origin, errs, z, times = 0, 0, [], [], []
        for s in range(seeds):
            x = demo_points(name, n, seed=200_000 + s).double()
            g = torch.Generator().manual_seed(300_000 + s)
            c = (torch.rand(d, generator=g, dtype=torch.float64) * 2 - 1) * 5
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r0 = torchsym.discover(x, seed=s)
                t = time.perf_counter()
                r1 = torchsym.discover(x + c, seed=s)
                times.append(time.perf_counter() - t)
            same += _same(r0.group, r1.group)
            at_origin += r0.centre is None or not bool(r0.centre.any())
            if r1.centre is None:
                continue
            basis = moved_directions(r1.group.elements if r1.group.is_finite
                                     else r1.group.discretize(8).elements)
            truth = c + torch.tensor(CENTRES.get(name, [0.0] * d), dtype=torch.float64)
            err = basis.T @ (r1.centre - truth)
            errs.append(float(err.norm()) / _spacing(x))
            se = r1.params["centre"].get("stderr")
            if se:
                z.extend(float(e) / s_ for e, s_ in zip(err, se) if s_ > 0)
        row = {"cloud": name, "points": n, "seeds": seeds, "same_group": same, "origin_exact": at_origin,
               "error_spacing_median": statistics.median(errs) if errs else None,
               "error_spacing_max": max(errs) if errs else None,
               "error_over_stated_rms": math.sqrt(statistics.fmean(v * v for v in z)) if z else None,
               "median_s": statistics.median(times)}
        rows.append(row)
        fmt = (lambda v: "-" if v is None else f"{v:.3f}")
        print(f"{name:10s} same group {same}/{seeds}  origin exact {at_origin}/{seeds}  centre error / spacing "
              f"median {fmt(row['error_spacing_median'])} max {fmt(row['error_spacing_max'])}  error / stated rms "
              f"{fmt(row['error_over_stated_rms'])}  {row['median_s']:.2f} s a call", flush=True)
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--names", default=",".join(DEMOS))
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    names = [n for n in args.names.split(",") if n]
    unknown = [n for n in names if n not in DEMOS]
    if unknown:
        p.error(f"unknown cloud(s) {unknown}; known: {sorted(DEMOS)}")
    rows = run(names, args.seeds)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
