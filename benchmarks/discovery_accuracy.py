"""How often the default discover() returns exactly the right group, on seeds the tests never use.

    .venv/bin/python benchmarks/discovery_accuracy.py [--seeds 10] [--points 2000] [--names a,b]

Every built-in cloud with a known group (torchsym.datasets), axis-aligned and turned into a
generic orientation (2-D: 0.3 rad; 3-D: 0.7 rad about (1, 2, 0.5)), seeds 10, 11, ...
"""

from __future__ import annotations

import argparse
import collections
import sys
import time

import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.transforms import rotation_2d, rotation_3d

EXPECTED = {  # about each cloud's centre (discover's default); the band about the origin (ORIGIN)
    "square": "D4", "rectangle": "D2", "triangle": "D3", "pinwheel": "C4", "band": "D1",
    "reacher": "O(2)", "ell": "C1", "box": "D2h", "cylinder": "Dinfh", "dome": "Cinfv",
    "propeller": "C4", "cube": "Oh",
}
ORIGIN = ("band",)  # about its centre the thin band's y -> 2c - y is a near-symmetry (D1 or D2 by seed)
TILT = {2: rotation_2d(torch.tensor([0.3]))[0], 3: rotation_3d(torch.tensor([1.0, 2.0, 0.5]), torch.tensor([0.7]))[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="number of seeds (from 10 on)")
    ap.add_argument("--points", type=int, default=2000, help="buffer size")
    ap.add_argument("--names", default=",".join(EXPECTED), help="comma-separated cloud names")
    args = ap.parse_args(argv)
    print(f"{'cloud':<10} {'orientation':<11} {'expected':<8} correct   found            s/run")
    for name in args.names.split(","):
        for tilted in (False, True):
            found = collections.Counter()
            t0 = time.perf_counter()
            for seed in range(10, 10 + args.seeds):
                pts = demo_points(name, args.points, seed=seed)
                if tilted:
                    pts = pts @ TILT[pts.shape[1]].T
                centre = None if name in ORIGIN else "auto"
                found[torchsym.discover(pts, seed=seed, centre=centre).group.name] += 1
            per = (time.perf_counter() - t0) / args.seeds
            exp = EXPECTED[name]
            print(f"{name:<10} {'tilted' if tilted else 'aligned':<11} {exp:<8} {found[exp]:>2}/{args.seeds}    "
                  f"{dict(found)!s:<16} {per:5.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
