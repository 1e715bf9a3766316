"""``method="paper"``: the paper's candidate set and test, exactly (its Sec. III-B, Algorithm)."""

from __future__ import annotations

import functools
import time

import torch

from ..transforms import describe_matrix, rotation_3d
from .assemble import assemble_group, remembering
from .candidates import Family, grid_count
from .grid import BallGrid
from .membership import scaled_nn_distance
from .report import SymmetryReport
from .scoring import (
    describe_elements,
    fixed_family,
    grid_families,
    point_sample,
    representatives,
    sweep_family,
)

__all__ = ["PAPER_DEFAULTS", "paper_discover"]

PAPER_DEFAULTS = {"epsilon": 0.1, "threshold": 0.5, "num_tests": 100}
_MAX_CELLS = 2.0**52  # grid cells along the buffer's extent: exact as floats, far from int64's limit


@functools.lru_cache(maxsize=2)
def _coordinate_flips(d: int):
    """The paper's reflections (negate one coordinate) and their descriptions, built once."""
    flips = torch.stack([torch.diag(torch.where(torch.arange(d) == i, -1.0, 1.0)) for i in range(d)]).double()
    return flips, tuple(describe_matrix(f) for f in flips)


@functools.lru_cache(maxsize=8)
def _axis_rotations(increment: float, count: int, device: str) -> torch.Tensor:
    """The rotations about each coordinate axis at the grid angles, ``(3, count, 3, 3)``, built
    once (read-only: callers derive new tensors from it)."""
    eye = torch.eye(3, dtype=torch.float64, device=device)
    angles = torch.arange(count, dtype=torch.float64, device=device) * increment
    return torch.stack([rotation_3d(eye[axis].expand(count, 3), angles) for axis in range(3)])


def _own(description: dict) -> dict:
    """A copy of a cached description that a report may hold (and a user change): its axis
    list copied too (what copy.deepcopy would do, without its generic traversal)."""
    axis = description["axis"]
    return {**description, "axis": None if axis is None else list(axis)}


def paper_discover(pts, epsilon, threshold, num_tests, inc, gen, seed) -> SymmetryReport:
    eps = PAPER_DEFAULTS["epsilon"] if epsilon is None else epsilon
    thr = PAPER_DEFAULTS["threshold"] if threshold is None else threshold
    t = PAPER_DEFAULTS["num_tests"] if num_tests is None else num_tests
    n, d = pts.shape
    extent = float((pts.amax(dim=0) - pts.amin(dim=0)).max())
    if extent / eps > _MAX_CELLS:
        # the grid's integer cell indices would overflow and every query would "hit"
        raise ValueError(f"epsilon={eps:g} is too small for a buffer {extent:.3g} across: the paper's test "
                         f"needs extent / epsilon below {_MAX_CELLS:.1e}; pass a larger epsilon")
    dtype = torch.float64 if pts.dtype == torch.float64 else torch.float32
    count = grid_count(inc)
    timings = {}
    t0 = time.perf_counter()

    eye = torch.eye(d, dtype=torch.float64, device=pts.device)
    axes = [None] if d == 2 else [eye[i] for i in range(3)]
    # every draw at once, in the order they are used (one per rotation family, one per
    # reflection, one for the group's test): the same numbers as a draw per use, in 3 calls, not 21
    draws = iter(pts.index_select(0, torch.randint(n, ((len(axes) + d + 1) * t,), generator=gen)
                                  .to(pts.device)).split(t))

    def draw():
        return next(draws)

    buf = pts.to(dtype)
    # the grid and every membership query run without autograd's bookkeeping (see
    # scoring.grid_families); only plain tensors computed from their answers leave
    try:
        with torch.inference_mode():
            grid = BallGrid(buf, eps)
        member = grid.hits
    except ValueError:  # epsilon tiny next to the buffer's extent: scan directly
        grid = None

        def member(q):
            return scaled_nn_distance(q, buf, eps) <= 1

    def within(q):
        with torch.inference_mode():
            return member(q)
    results, fams, tests = [], [], []
    for axis in axes:
        label = "" if axis is None else " about " + "xyz"[int(axis.argmax())]
        fam = Family("rotation" + label, "rotation", axis, eye)
        if grid is None:
            results.append((fam, sweep_family(fam, [(draw(), pts, eps)], inc, count)))
        else:
            fams.append(fam)
            tests.append(draw().to(dtype))
    if fams:  # every axis's rotations at once: one lookup, one sweep
        rotations = None if d == 2 else _axis_rotations(inc, count, str(pts.device))
        results.extend(zip(fams, grid_families(fams, torch.stack(tests), buf, grid, inc, count, rotations)))
    # reflections over each coordinate axis (2-D) / plane (3-D): negate one coordinate
    flips, described = _coordinate_flips(d)
    tests = torch.stack([draw() for _ in range(d)])  # fresh draws per candidate, (d, T, d)
    moved = torch.matmul(tests.to(dtype), flips.to(dtype).to(pts.device).transpose(1, 2))  # (matmul: einsum adds a dispatch)
    conf = within(moved).double().mean(dim=1)  # outside inference mode: the report keeps it
    names = (["reflection over the y-axis (x -> -x)", "reflection over the x-axis (y -> -y)"] if d == 2 else
             ["reflection over plane yoz (x -> -x)", "reflection over plane xoz (y -> -y)",
              "reflection over plane xoy (z -> -z)"])
    for i in range(d):
        results.append((None, fixed_family(names[i], "reflection", flips[i : i + 1].clone(), conf[i : i + 1],
                                            [_own(described[i])])))
    for _, res in results:
        res.accepted = res.confidence > thr
    timings["test"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    test_pts = draw()

    @remembering
    def test(mats):
        moved = torch.matmul(test_pts.to(dtype), mats.to(dtype).to(pts.device).transpose(1, 2))  # (K, T, d)
        return within(moved).double().mean(dim=1).cpu()

    reps, conts = representatives(results)
    mats = torch.stack([m for m, _, _ in reps]) if reps else torch.zeros(0, d, d, dtype=torch.float64)
    confs = torch.tensor([c for _, c, _ in reps], dtype=torch.float64)
    # a call of `test` on 500 points costs mostly its fixed overhead: verify a trial
    # group's elements in one call where they are few
    group = assemble_group(d, mats, confs, conts[0][1] if conts else None, test, thr, atol=max(inc, 1e-3),
                           strict=True, batch=64)
    timings["group"] = time.perf_counter() - t0
    params = {"method": "paper", "epsilon": eps, "threshold": thr, "num_tests": t, "angle_increment": inc,
              "seed": seed, "device": str(pts.device), "continuous_axes": len(conts)}
    return SymmetryReport("paper", d, n, params, [r for _, r in results], describe_elements(group, test),
                          group, timings, point_sample(pts, gen))
