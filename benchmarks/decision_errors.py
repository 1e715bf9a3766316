"""False symmetries on weak, duplicated and unevenly dense buffers: the three-way decision's record.

    .venv/bin/python benchmarks/decision_errors.py [--seeds 10] [--cases square-100,central-80] [--json OUT]

Each case is run over ``--seeds`` seeds, every cloud turned by a random angle drawn from the seed
(so nothing can line up with the sweep's grid). A run is

- *right*: the group the shape has (every true element found, nothing else);
- *subgroup*: only true elements, not all of them; *warned* when ``report.conclusive`` is False
  (the issue's requirement: a subgroup must come with the warning);
- *false*: an element more than 10 degrees from every true one (a mirror line; 20 in the matrix:
  a small buffer fixes the frame to a few degrees only), or every rotation where the
  shape has finitely many.

Goal: no false run in any case; the cases that were right before stay right.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.groups import Group
from torchsym.transforms import rotation_2d


def _central(core: float):
    """A square with ``core`` of its 2000 points in a central disc of radius 0.3."""
    def make(g):
        n_core = round(2000 * core)
        rim = torch.rand(2000 - n_core, 2, generator=g, dtype=torch.float64) * 2 - 1
        r = 0.3 * torch.rand(n_core, generator=g, dtype=torch.float64).sqrt()
        a = torch.rand(n_core, generator=g, dtype=torch.float64) * 2 * math.pi
        return torch.cat([rim, torch.stack([r * a.cos(), r * a.sin()], 1)])
    return make


def _demo(name: str, n: int, repeat: int = 1):
    return lambda g: demo_points(name, n, seed=int(torch.randint(1 << 30, (1,), generator=g))).double().repeat(repeat, 1)


D4, D2, C4 = Group.dihedral(4), Group.dihedral(2), Group.cyclic(4)
D1 = Group.from_matrices(torch.diag(torch.tensor([-1.0, 1.0], dtype=torch.float64))[None])  # x -> -x
# the demo triangle has a vertex on the y axis: its mirror lines are at 30, 90 and 150 degrees
D3 = Group.from_matrices(torch.stack([rotation_2d([2 * math.pi / 3], dtype=torch.float64)[0], D1.elements[1]]))
C1 = Group.trivial(2)
Oh = Group.octahedral(full=True)

CASES = {  # name: (cloud maker, discover kwargs, the shape's group axis-aligned (None: O(2)), turn it)
    "square-2000 num_tests=100": (_demo("square", 2000), {"num_tests": 100}, D4, True),
    "square-2000 epsilon=0.01": (_demo("square", 2000), {"epsilon": 0.01}, D4, True),
    "square-200": (_demo("square", 200), {}, D4, True),
    "square-100": (_demo("square", 100), {}, D4, True),
    "central-80": (_central(0.8), {}, D4, True),
    "central-90": (_central(0.9), {}, D4, True),
    "central-97": (_central(0.97), {}, D4, True),
    "square-2000 twice": (_demo("square", 2000, 2), {}, D4, True),
    "rectangle-2000 twice": (_demo("rectangle", 2000, 2), {}, D2, True),
    "reacher-2000 twice": (_demo("reacher", 2000, 2), {}, None, False),
    "square-2000": (_demo("square", 2000), {}, D4, True),
    "rectangle-2000": (_demo("rectangle", 2000), {}, D2, True),
    "triangle-2000": (_demo("triangle", 2000), {}, D3, True),
    "pinwheel-2000": (_demo("pinwheel", 2000), {}, C4, True),
    "band-1000": (_demo("band", 1000), {"centre": None}, D1, True),  # about the origin: the pendulum's mirror
    "ell-2000": (_demo("ell", 2000), {}, C1, True),
    "reacher-2000": (_demo("reacher", 2000), {}, None, False),
    "InvertedPendulum-v5 buffer_size=4": ("InvertedPendulum-v5", {"buffer_size": 4}, D1, False),
    # a small cube's circles about its axes are undecided between the quarter turns: nearly full
    "cube-500 aligned": (_demo("cube", 500), {}, Oh, False),
    "cube-1000 aligned": (_demo("cube", 1000), {}, Oh, False),
    "cube-1000": (_demo("cube", 1000), {}, Oh, True),
}


def classify(report, truth: Group | None, turn: torch.Tensor) -> str:
    if truth is None:  # O(2): every element is a symmetry
        return "right" if report.group.name == "O(2)" else "subgroup"
    if not report.group.is_finite:
        return "false"
    true = turn @ truth.elements @ turn.T
    found = report.group.elements
    dist = (found[:, None] - true[None]).abs().amax(dim=(2, 3))  # (F, T)
    if bool((dist.min(dim=1).values > math.sin(math.radians(20))).any()):  # 10 deg of a mirror line
        return "false"
    return "right" if found.shape[0] == true.shape[0] else "subgroup"


def run(name: str, seed: int) -> dict:
    make, kwargs, truth, turned = CASES[name]
    g = torch.Generator().manual_seed(seed)
    if truth is not None and truth.dim == 3:  # a random rotation of space (Haar, by QR)
        q, r = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=torch.float64))
        turn = q * torch.sign(torch.diagonal(r)) if turned else torch.eye(3, dtype=torch.float64)
        turn = turn * torch.linalg.det(turn).sign()
    else:
        angle = float(torch.rand(1, generator=g)) * 2 * math.pi if turned else 0.0
        turn = rotation_2d([angle], dtype=torch.float64)[0]
    t0 = time.perf_counter()
    if isinstance(make, str):
        report = torchsym.discover(make, seed=seed, progress=False, **kwargs)
    else:
        report = torchsym.discover(make(g) @ turn.T, seed=seed, **kwargs)
    conclusive = getattr(report, "conclusive", True)  # (run on older code for a comparison: no such flag)
    return {"case": name, "seed": seed, "group": report.group.name, "conclusive": conclusive,
            "verdict": classify(report, truth, turn), "seconds": time.perf_counter() - t0}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        ap.error(f"unknown case(s) {unknown}; choose from {list(CASES)}")
    rows = []
    print("| case | runs | right | subgroup (warned) | false | groups seen |")
    print("|---|---|---|---|---|---|")
    for name in names:
        runs = [run(name, seed) for seed in range(args.seeds)]
        rows += runs
        verdicts = [r["verdict"] for r in runs]
        warned = sum(r["verdict"] == "subgroup" and not r["conclusive"] for r in runs)
        seen = sorted({r["group"] + ("" if r["conclusive"] else "?") for r in runs})
        print(f"| {name} | {len(runs)} | {verdicts.count('right')} | {verdicts.count('subgroup')} ({warned}) | {verdicts.count('false')} | "
              f"{' '.join(seen)} |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
