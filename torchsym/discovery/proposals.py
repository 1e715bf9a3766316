"""Between a batch report and the stream: what a proposal asks the stream to test, and what
its batch test rejected (:mod:`torchsym.discovery.online`)."""

from __future__ import annotations

import math

import torch

from ..groups import Group

__all__ = ["CENTRE_TOL", "MATRIX_TOL", "holds", "batch_decisions", "batch_rejects", "check_elements",
           "proposal_centre", "proposed_groups"]

CENTRE_TOL = 0.02  # of the sample's RMS radius: two proposals' centres closer than this are one
MATRIX_TOL = 0.1  # max-abs entries: 3 degrees of a mirror line (undecided candidates come from a 2-degree grid)
# An undecided candidate is raised when it generates, with the group, at most this many elements
# (Oh's 48): a rotation by no simple angle "closes" only to a long cycle that snapping forced.
_MAX_CLOSURE = 48
# ... and its turns are by 2 pi k / n with n at most this (the angles snapping knows): a rotation by
# a generic angle closes, within the closure's tolerance, to a long cycle such as C37
_MAX_TURN = 24


def holds(group: Group, sub: Group) -> bool:
    """Every generator of ``sub`` (of a continuous one: of its 8-turn discretisation) is in ``group``."""
    gens = sub.generators if sub.is_finite else sub.discretize(8).generators
    return all(group.contains(g, atol=MATRIX_TOL) for g in gens.to(torch.float64))


def batch_decisions(found) -> tuple[torch.Tensor, torch.Tensor]:
    """Every candidate matrix a batch report tested, ``(A, d, d)`` float64, and whether it was kept
    (accepted or undecided), ``(A,)``."""
    fams = [f for f in found.families if f.matrices.numel()]
    if not fams:
        return torch.zeros(0, found.dim, found.dim, dtype=torch.float64), torch.zeros(0, dtype=torch.bool)
    tested = torch.cat([f.matrices.to(torch.float64).cpu() for f in fams])
    kept = torch.cat([(f.accepted | f.undecided).cpu() for f in fams])
    return tested, kept


def batch_rejects(mats: torch.Tensor, group: Group, tested: torch.Tensor, kept: torch.Tensor) -> torch.Tensor:
    """``(K,)``: which of ``mats`` the batch test rejected: outside its group, with a tested
    candidate within ``MATRIX_TOL`` and none of those accepted or undecided. An element no
    candidate came near was not tested and is not rejected."""
    gap = (mats[:, None] - tested[None]).flatten(2).abs().amax(2)  # (K, A)
    near = gap <= MATRIX_TOL
    out = near.any(1) & ~(near & kept[None]).any(1)
    return torch.tensor([bool(o) and not group.contains(m, atol=MATRIX_TOL) for o, m in zip(out, mats)])


def check_elements(group: Group, generator: torch.Generator) -> torch.Tensor:
    """``(K, d, d)`` float64 elements that stand for ``group`` in the test: a finite group's own; for
    a continuous one, turns by random angles (about a random axis for SO(3)/O(3)) times each coset
    representative. Random, because turns by ``2 pi k / 8`` about the coordinate axes are
    symmetries of an aligned cube or octagonal prism: such a check would confirm O(3) on a cube."""
    if group.is_finite:
        return group.elements.to(torch.float64)
    algebra = group.lie_algebra.to(torch.float64)  # (m, d, d)
    count = _CHECK_TURNS if algebra.shape[0] == 1 else 2 * _CHECK_TURNS
    mix = torch.randn(count, algebra.shape[0], generator=generator, dtype=torch.float64)
    mix = mix / mix.norm(dim=1, keepdim=True)  # a random axis (in 2-D and about one axis: +-1)
    angle = 0.2 + torch.rand(count, generator=generator, dtype=torch.float64) * (2 * math.pi - 0.4)
    turns = torch.linalg.matrix_exp(torch.einsum("k,km,mij->kij", angle, mix, algebra))
    reps = group.coset_representatives.to(torch.float64)
    return torch.cat([turns @ h for h in reps])


_CHECK_TURNS = 8  # random turns per coset of a continuous group (twice as many for SO(3))


def proposal_centre(found) -> torch.Tensor:
    """The point a batch report's elements and undecided candidates are about: its centre, or for
    the trivial group the working point its candidates were judged about."""
    if found.centre is not None:
        return found.centre.to(torch.float64).cpu()
    c = found.params.get("centre") or {}
    point = c.get("working") if c.get("mode") == "auto" else None
    return torch.tensor(point if point is not None else [0.0] * found.dim, dtype=torch.float64)


def proposed_groups(found) -> list[tuple[Group, bool]]:
    """What a batch report asks the stream to test, each with whether it comes from an undecided
    candidate: its group (when not trivial), and for each candidate it left undecided the group
    that candidate generates with it (when that closes)."""
    group = found.group
    groups = [] if group.order == 1 else [(group, False)]
    for u in found.undecided:
        m = torch.tensor(u["matrix"], dtype=torch.float64)
        try:
            if group.is_finite:
                gens = group.generators.double() if group.order > 1 else torch.zeros(0, *m.shape, dtype=m.dtype)
                closed = Group.from_matrices(torch.cat([gens, m[None]]), max_size=_MAX_CLOSURE)
                if int(closed.element_orders.max()) <= _MAX_TURN:
                    groups.append((closed, True))
            elif group.axis is not None or group.dim == 2:  # the turns with one more coset
                extra = torch.cat([group.coset_representatives[1:].double(), m[None]])
                groups.append((Group.continuous(axis=group.axis, extra=extra, dim=group.dim), True))
        except ValueError:
            continue  # generates no group torchsym represents (a rotation by no 2 pi k / n): nothing to confirm
    return groups
