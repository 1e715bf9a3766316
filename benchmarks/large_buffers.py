"""Calibrated discovery on large buffers: time and peak memory of the first call in a fresh process.

    .venv/bin/python benchmarks/large_buffers.py [--sizes 1e4,1e5,1e6] [--repeats 3]
        [--check-seeds 3] [--device cpu|cuda] [--json OUT]

For a square (2-D, D4) and a cube (3-D, Oh), each filled uniformly and turned by a random rotation
drawn from the seed, at each size: a fresh Python process makes the points, then times its first
``discover(points)`` (imports done, points made: what a user's one call costs) and a second, steady
one, and reports its peak resident memory (``ru_maxrss``, the whole process: Python, torch and the
points included). Each figure is the median [min, max] over ``--repeats`` processes (seeds 0, 1, ...).

Past ``torchsym.discovery.working.MAX_POINTS`` distinct rows the test runs on a uniform random
subset. The check, at the largest size over ``--check-seeds`` seeds (100, 101, ...): the default
call against ``max_points=None`` (every point) on the same buffer: the group's name, the worst
element's error against the truth (degrees, as in ``discovery_precision.py``) for each, and the
time and memory of the full call. ``--device cuda`` makes the points on the GPU (the call runs
there; memory is then the host process's, not the GPU's).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

SHAPES = {"square": 2, "cube": 3}


def child(shape: str, n: int, seed: int, full: bool, device: str = "cpu") -> dict:
    """One fresh process's figures (run as ``--child``)."""
    import resource
    import time
    import warnings

    import torch

    import torchsym
    from torchsym.datasets import demo_points
    from torchsym.groups import Group

    sys.path.insert(0, str(Path(__file__).parent))
    from discovery_precision import _element_error, _rotation

    g = torch.Generator().manual_seed(seed)
    turn = _rotation(SHAPES[shape], g)
    pts = (demo_points(shape, n, seed=seed).double() @ turn.T).to(device)
    truth = (Group.dihedral(4) if shape == "square" else Group.octahedral()).elements
    truth = turn @ truth @ turn.T
    kwargs = {"max_points": None} if full else {}
    times = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(1 if full else 2):
            t0 = time.perf_counter()
            report = torchsym.discover(pts, progress=False, **kwargs)
            if device != "cpu":
                torch.cuda.synchronize()
            times.append(time.perf_counter() - t0)
    group = report.group
    error = max(_element_error(m, truth) for m in group.elements) if group.is_finite else float("inf")
    return {"shape": shape, "n": n, "seed": seed, "full": full, "device": device, "first_s": times[0],
            "steady_s": times[1] if len(times) > 1 else None, "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "group": group.name, "max_error_deg": error, "working_points": report.params["working_points"]}


def fresh(shape: str, n: int, seed: int, full: bool = False, device: str = "cpu") -> dict:
    cmd = [sys.executable, __file__, "--child", shape, str(n), str(seed), "--device", device] + (["--full"] if full else [])
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def spread(values) -> str:
    values = [v for v in values if v is not None]
    return f"{statistics.median(values):.2f} [{min(values):.2f}, {max(values):.2f}]"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1e4,1e5,1e6")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--check-seeds", type=int, default=3)
    ap.add_argument("--device", default="cpu", help="where the points are made and discovery runs (cpu, cuda)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--child", nargs=3, metavar=("SHAPE", "N", "SEED"), help=argparse.SUPPRESS)
    ap.add_argument("--full", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        shape, n, seed = args.child
        print(json.dumps(child(shape, int(n), int(seed), args.full, args.device)))
        return
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    rows, checks = [], []
    print("| cloud | points | first call (s) | steady call (s) | peak memory (MiB) | group | worst element (deg) |")
    print("|---|---|---|---|---|---|---|")
    for shape in SHAPES:
        for n in sizes:
            runs = [fresh(shape, n, seed, device=args.device) for seed in range(args.repeats)]
            rows += runs
            groups = sorted({r["group"] for r in runs})
            print(f"| {shape} ({SHAPES[shape]}-D) | {n:.0e} | {spread(r['first_s'] for r in runs)} | "
                  f"{spread(r['steady_s'] for r in runs)} | {spread(r['peak_mib'] for r in runs)} | "
                  f"{', '.join(groups)} | {max(r['max_error_deg'] for r in runs):.3f} |", flush=True)
    n = max(sizes)
    print(f"\nThe default call (at most the working-set cap) against every point, {n:.0e} points:\n")
    print("| cloud | seed | group (default / all) | worst element, deg (default / all) | all points: time (s), memory (MiB) |")
    print("|---|---|---|---|---|")
    for shape in SHAPES:
        for seed in range(100, 100 + args.check_seeds):
            capped, full = fresh(shape, n, seed, device=args.device), fresh(shape, n, seed, True, args.device)
            checks.append({"default": capped, "all": full})
            print(f"| {shape} | {seed} | {capped['group']} / {full['group']} | "
                  f"{capped['max_error_deg']:.4f} / {full['max_error_deg']:.4f} | "
                  f"{full['first_s']:.1f}, {full['peak_mib']:.0f} |", flush=True)
    same = all(c["default"]["group"] == c["all"]["group"] for c in checks)
    print(f"\nsame group on every check: {same}")
    if args.json:
        args.json.write_text(json.dumps({"runs": rows, "checks": checks}, indent=1))


if __name__ == "__main__":
    main()
