"""How precisely the default discover() orients the group it finds, and whether it snaps right.

    .venv/bin/python benchmarks/discovery_precision.py [--seeds 20] [--names square,box] [--json OUT]

For each cloud with a finite known group (2-D at 2000 points, 3-D at 4000), axis-aligned and
turned by a random rotation (drawn from the seed), over ``--seeds`` seeds: whether the group's
type is right, the worst element's error in degrees (the angle between its axis, mirror normal
or mirror line and the true element's; 0 for an element that is exact), the stated frame
error (``report.params["frame"]["stderr"]``) against the observed spread of the frame error,
and how often the group came out exact (every entry within 1e-6 of the truth). Axis-aligned
clouds should be exact; turned ones should not be snapped (a random turn can land within the
error of an exact frame: the fraction snapped then is the chance of that, not an error).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.groups import Group
from torchsym.transforms import describe_matrix

CLOUDS = {  # name: (points, the exact group axis-aligned)
    "square": (2000, lambda: Group.dihedral(4)),
    "rectangle": (2000, lambda: Group.dihedral(2)),
    "band": (2000, lambda: _diag([-1.0, 1.0])),
    "box": (4000, lambda: _diag([-1.0, 1, 1], [1, -1.0, 1], [1, 1, -1.0])),
    "cube": (4000, lambda: Group.octahedral()),
}


def _diag(*signs) -> Group:
    return Group.from_matrices(torch.stack([torch.diag(torch.tensor(s, dtype=torch.float64)) for s in signs]))


def _rotation(d: int, g: torch.Generator) -> torch.Tensor:
    if d == 2:
        a = float(torch.rand(1, generator=g)) * 2 * math.pi
        return torch.tensor([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]], dtype=torch.float64)
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))
    if torch.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _element_error(m: torch.Tensor, truth: torch.Tensor) -> float:
    """Degrees between the axis / normal / mirror line of ``m`` and of the nearest true element."""
    j = int((truth - m).abs().amax(dim=(1, 2)).argmin())
    a, b = describe_matrix(m), describe_matrix(truth[j])
    if a["kind"] != b["kind"]:
        return float("inf")
    if a["axis"] is None:  # the identity, -I, 2-D rotations: fixed by any frame
        return 0.0
    if m.shape[-1] == 2:  # 2-D: rotations are exact; mirrors by their line
        if a["kind"] != "reflection":
            return 0.0
        diff = (a["angle"] - b["angle"] + math.pi / 2) % math.pi - math.pi / 2
        return abs(math.degrees(diff))
    cos = abs(sum(x * y for x, y in zip(a["axis"], b["axis"])))
    return math.degrees(math.acos(min(1.0, cos)))


def run(names, seeds: int) -> list[dict]:
    rows = []
    for name in names:
        n, make = CLOUDS[name]
        truth0 = make()
        for turned in (False, True):
            worst, stated, snapped, exact, right, times = [], [], 0, 0, 0, []
            for seed in range(seeds):
                g = torch.Generator().manual_seed(10_000 + seed)
                x = demo_points(name, n, seed=20_000 + seed).double()
                d = x.shape[1]
                q = _rotation(d, g) if turned else torch.eye(d, dtype=torch.float64)
                truth = q @ truth0.elements @ q.T
                t = time.perf_counter()
                # the band about the origin: the pendulum's mirror (about its centre it is a thin rectangle)
                report = torchsym.discover(x @ q.T, seed=seed, centre=None if name == "band" else "auto")
                times.append(time.perf_counter() - t)
                group = report.group
                if not (group.is_finite and group.name == truth0.name):
                    continue
                right += 1
                worst.append(max(_element_error(m, truth) for m in group.elements))
                frame = report.params.get("frame") or {}
                stated.append(math.degrees(frame.get("stderr", float("nan"))))
                snapped += bool(frame.get("snapped"))
                exact += float((group.elements.unsqueeze(1) - truth.unsqueeze(0)).abs().amax(dim=(2, 3))
                               .min(dim=1).values.max()) < 1e-6
            rows.append({
                "cloud": name, "points": n, "turned": turned, "seeds": seeds, "right": right,
                "worst_max_deg": max(worst) if worst else None,
                "worst_median_deg": statistics.median(worst) if worst else None,
                "worst_rms_deg": math.sqrt(statistics.fmean(w * w for w in worst)) if worst else None,
                "stated_rms_deg": math.sqrt(statistics.fmean(s * s for s in stated)) if stated else None,
                "snapped": snapped, "exact": exact, "median_s": statistics.median(times),
            })
            r = rows[-1]
            print(f"{name:9s} {'turned' if turned else 'aligned':7s} right {right}/{seeds}  worst element "
                  f"{r['worst_median_deg']:.3f} median / {r['worst_rms_deg']:.3f} rms / {r['worst_max_deg']:.3f} max deg"
                  f"  stated ± "
                  f"{r['stated_rms_deg']:.3f} deg rms  snapped {snapped}  exact {exact}  "
                  f"{r['median_s']:.2f} s a call", flush=True)
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--names", default=",".join(CLOUDS))
    p.add_argument("--json", default=None, help="write the table here")
    args = p.parse_args(argv)
    names = args.names.split(",")
    unknown = [n for n in names if n not in CLOUDS]
    if unknown:
        p.error(f"unknown cloud(s) {unknown}; known: {sorted(CLOUDS)}")
    rows = run(names, args.seeds)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
