"""Reproduce the paper's Sec. IV-B and write the comparison table into the README.

    .venv/bin/python examples/reproduce_paper.py [--quick] [--readme PATH] [--seeds 3] [--envs IDS]

For every setting the paper reports, collect the end-effector buffer with the exploration actor,
run torchsym's paper mode with the paper's parameters, and the calibrated mode (no parameter;
on the same buffer, for ``--seeds`` seeds; ``split="blocks"``, as ``discover(env_id)`` does, since
the buffers keep the exploration's stream order). The table replaces the block between the markers
``<!-- reproduction:start -->`` and ``<!-- reproduction:end -->`` of the README. Every number in
it is computed here; ``--quick`` caps the buffers at 1000 points (a smoke test, not the table). A calibrated answer marked ``?``
left candidates undecided: the group shown may be a subgroup of the symmetry.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import torchsym
from torchsym.envs import collect

START, END = "<!-- reproduction:start -->", "<!-- reproduction:end -->"

# (env, buffer, tests, epsilon, the paper's claim)
SETTINGS = [
    ("InvertedPendulum-v5", 1000, 100, 0.1, "y-axis reflection (x -> -x); rotations near 0 / 2 pi only"),
    ("InvertedPendulum-v5", 1000, 100, 2.0, "x- and y-axis reflections and continuous rotation (wrong)"),
    ("Reacher-v5", 1000, 100, 0.1, "continuous rotation and both axis reflections"),
    ("Reacher-v5", 1000, 100, 0.01, "nothing but the identity rotation"),
    ("FetchPush-v4", 5000, 250, 0.1, "x- and y-reflections; most but not all z rotations; no z -> -z"),
    ("FetchPush-v4", 7500, 500, 0.1, "x- and y-reflections; all z rotations; no z -> -z"),
    ("FetchPush-v4", 5000, 250, 0.01, "nothing but the identity rotation"),
    ("FetchPush-v4", 7500, 500, 0.01, "nothing but the identity rotation"),
]


def summarise_paper(report) -> str:
    parts = []
    for fam in report.families:
        n, k = fam.accepted.numel(), int(fam.accepted.sum())
        if n == 1:  # a coordinate reflection: "reflection over ... (x -> -x)"
            flip = fam.name.split("(")[-1].rstrip(")").replace(" -> ", "→")
            parts.append(f"{flip} {'yes' if k else 'no'}")
        else:
            parts.append(f"{fam.name.replace('rotation about ', 'rot ')} {k}/{n}")
    return "; ".join(parts) + f" → **{report.group.name}**"


def run(quick: bool, seeds: int, envs: set[str] | None = None) -> list[str]:
    rows = ["| env | buffer / tests / ε | the paper's claim | torchsym paper mode | torchsym calibrated "
            f"({seeds} seeds) |", "|---|---|---|---|---|"]
    buffers: dict[tuple, object] = {}
    calibrated_groups: dict[tuple, list[str]] = {}
    for env, size, tests, eps, claim in SETTINGS:
        if envs is not None and env not in envs:
            continue
        n = min(size, 1000) if quick else size
        t0 = time.perf_counter()
        for seed in range(seeds):  # rows of one env and size share their buffers (and the calibrated column)
            if (env, n, seed) not in buffers:
                buffers[env, n, seed] = collect(env, n, seed=seed, progress=False)
        pts = buffers[env, n, 0]
        paper = torchsym.discover(pts, method="paper", epsilon=eps, num_tests=tests)
        if (env, n) not in calibrated_groups:
            calibrated_groups[env, n] = [_named(torchsym.discover(buffers[env, n, seed], seed=seed, split="blocks"))
                                         for seed in range(seeds)]
        calibrated = ", ".join(calibrated_groups[env, n])
        rows.append(f"| {env} | {n} / {tests} / {eps:g} | {claim} | {summarise_paper(paper)} | {calibrated} |")
        print(rows[-1], f"({time.perf_counter() - t0:.1f} s)", flush=True)
    return rows


def _named(report) -> str:
    """The group's name, with ``?`` when the decision was not conclusive (a subgroup may be shown)."""
    return report.group.name + ("" if report.conclusive else "?")


def write_table(readme: Path, rows: list[str]) -> None:
    text = readme.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"{readme} has no {START} ... {END} block to replace")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    new = head + START + "\n" + "\n".join(rows) + "\n" + END + tail
    fd, tmp = tempfile.mkstemp(dir=readme.parent, prefix=".tmp-")
    with os.fdopen(fd, "w") as fh:
        fh.write(new)
    os.replace(tmp, readme)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="buffers capped at 1000 points (a smoke test)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds for the calibrated column (default 3)")
    ap.add_argument("--envs", default=None, help="comma-separated env ids to keep (default: all)")
    ap.add_argument("--readme", default=None,
                    help="README to write the table into (default: the repository's README.md, "
                         "for a full run only: with --envs or --quick the table is only printed "
                         "unless --readme is given)")
    args = ap.parse_args(argv)
    rows = run(args.quick, args.seeds, set(args.envs.split(",")) if args.envs else None)
    readme = args.readme
    if readme is None:
        if args.envs or args.quick:  # a partial table must not replace the README's full one
            print("a partial table (--envs or --quick): not written; pass --readme PATH to write it")
            return 0
        readme = str(Path(__file__).resolve().parents[1] / "README.md")
    write_table(Path(readme), rows)
    print(f"table written into {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
