"""The ``torchsym`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main"]


def _load_points(path: str):
    import numpy as np
    import torch

    p = Path(path)
    if not p.exists():
        raise SystemExit(f"torchsym: error: no such file: {path}")
    if p.suffix == ".npy":
        return np.load(p, allow_pickle=False)
    if p.suffix == ".pt":
        obj = torch.load(p, map_location="cpu", weights_only=True)
        if not isinstance(obj, torch.Tensor):
            raise SystemExit(f"torchsym: error: {path} does not hold a tensor")
        return obj
    raise SystemExit(f"torchsym: error: points file must end in .npy or .pt, got {path}")


def _discover(args) -> int:
    from . import discover
    from .datasets import demo_points

    if args.points is None:
        pts = demo_points(args.demo, args.buffer_size, seed=args.seed)
        source = f"built-in demo {args.demo!r} ({args.buffer_size} points)"
    else:
        if args.demo != "reacher":
            raise SystemExit("torchsym: error: give either POINTS or --demo, not both")
        pts = _load_points(args.points)
        source = args.points
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and any(out.iterdir()) and not args.force:
        raise SystemExit(f"torchsym: error: --out {out} exists and is not empty (use --force to overwrite)")
    try:
        report = discover(pts, method=args.method, epsilon=args.epsilon, threshold=args.threshold,
                          num_tests=args.num_tests, seed=args.seed, device=args.device)
    except (ValueError, TypeError) as exc:
        raise SystemExit(f"torchsym: error: {exc}")
    print(f"source: {source}")
    print(report)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        report.save(out / "report.json")
        report.group.save(out / "group.json")
        report.plot(out / "report.png")
        print(f"wrote {out / 'report.json'}, {out / 'group.json'} and {out / 'report.png'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .datasets import DEMOS

    ap = argparse.ArgumentParser(prog="torchsym", description="Discover symmetries; build equivariant networks.")
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("discover", help="find the rotations and reflections that map a point buffer into itself")
    d.add_argument("points", nargs="?", default=None,
                   help="an (N, 2) or (N, 3) array saved as .npy or .pt; default: the built-in demo")
    d.add_argument("--demo", default="reacher", choices=sorted(DEMOS),
                   help="built-in point cloud to use when POINTS is not given (default: reacher, the "
                        "fingertip annulus of a two-link arm)")
    d.add_argument("--buffer-size", type=int, default=2000, help="points in the demo buffer (default 2000)")
    d.add_argument("--method", choices=("calibrated", "paper"), default="calibrated",
                   help="calibrated: no parameter to tune (default); paper: the paper's fixed epsilon and Delta")
    d.add_argument("--epsilon", type=float, default=None, help="tolerance (paper default 0.1)")
    d.add_argument("--threshold", type=float, default=None, help="acceptance threshold Delta (paper default 0.5)")
    d.add_argument("--num-tests", type=int, default=None, help="test points per candidate")
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.add_argument("--device", default=None, help="torch device, e.g. cpu or cuda")
    d.add_argument("--out", default=None, help="folder to write report.json, group.json and report.png into")
    d.add_argument("--force", action="store_true", help="allow writing into a non-empty --out folder")
    d.set_defaults(func=_discover)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
