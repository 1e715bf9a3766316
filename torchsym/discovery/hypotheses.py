"""What online discovery holds and hands out: a hypothesis under test, and the report."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import torch

from .._io import atomic_write_text
from ..groups import Group
from .sequential import ConfidenceSequence

__all__ = ["Hypothesis", "OnlineReport", "group_size"]


@dataclass
class Hypothesis:
    """A group proposed from the points seen so far, tested on the points after it.

    Attributes:
        index: ``k``, its rank among the hypotheses (1 for the first).
        group: the proposed group (linear, about ``centre``).
        centre: ``(d,)`` float64 point its elements fix.
        alpha: its level ``alpha / (k (k + 1))``.
        proposed_at: points seen when it was proposed.
        status: ``"pending"``, ``"confirmed"``, ``"rejected"`` or ``"revoked"`` (confirmed, then
            refuted by the points after its confirmation, or by a proposal).
        refuted: rejected or revoked by a proposal's batch test (not by its sequences).
        decided_at: points seen when it was decided (``None`` while pending).
        revoked_at: points seen when its confirmation was revoked (``None`` if it was not).
        matrices, offsets: ``(K, d, d)`` and ``(K, d)``: its non-identity elements as
            ``x -> g x + t`` (a continuous group: 8 turns per coset).
        state: ``(K,)`` int8 per element: 1 accepted, -1 rejected, 0 open.
        excess: ``(K, 2)`` the latest bounds on each element's excess miss rate.
    """

    index: int
    group: Group
    centre: torch.Tensor
    alpha: float
    proposed_at: int
    matrices: torch.Tensor
    offsets: torch.Tensor
    sequence: ConfidenceSequence = field(repr=False)
    state: torch.Tensor = field(repr=False)
    excess: torch.Tensor = field(repr=False)
    status: str = "pending"
    decided_at: int | None = None
    revoked_at: int | None = None
    refuted: bool = False

    @property
    def worst_excess(self) -> float:
        """The largest estimated excess miss rate among its elements (the middle of the latest
        bounds; since the confirmation for a confirmed one)."""
        return float(self.excess.mean(1).max()) if self.excess.numel() else 0.0

    @property
    def points(self) -> int | None:
        """Points between proposal and decision (``None`` while pending)."""
        return None if self.decided_at is None else self.decided_at - self.proposed_at

    def to_dict(self) -> dict:
        order = float(self.group.order)
        return {"index": self.index, "group": self.group.name, "order": int(order) if math.isfinite(order) else None,
                "centre": self.centre.tolist(), "alpha": self.alpha, "proposed_at": self.proposed_at,
                "status": self.status, "decided_at": self.decided_at, "points": self.points,
                "revoked_at": self.revoked_at, "refuted": self.refuted,
                "elements": int(self.state.numel()), "accepted": int((self.state == 1).sum()),
                "rejected": int((self.state == -1).sum()),
                "worst_excess": self.worst_excess,
                "generators": self.group.generators.tolist() if self.group.is_finite else None}


def group_size(group: Group) -> tuple[float, int]:
    """Orders that compare continuous groups too: O(2) (two cosets of the turns) is larger than
    SO(2), though both are infinite."""
    return float(group.order), 1 if group.is_finite else int(group.coset_representatives.shape[0])


@dataclass
class OnlineReport:
    """What :class:`OnlineDiscovery` has decided so far (a snapshot; JSON with :meth:`save`).

    Attributes:
        dim: 2 or 3.
        num_points: points seen.
        group: the confirmed group (trivial until one is confirmed).
        centre: ``(d,)`` the point its elements fix (``None`` for the trivial group).
        decided: nothing pending and the latest proposal held the confirmed group, raised
            nothing and refuted nothing (see the module).
        decided_at: points seen when the stream was first decided (``None`` if never).
        steps: env steps behind the points, when a collector counted them (else ``None``).
        hypotheses: every hypothesis as a dict (group, centre, proposed_at, status,
            decided_at, points).
        events: ``{"points", "event", "group", "hypothesis", "by"}`` in order: every proposal and
            decision; ``by`` is ``"sequence"`` for the sequential test's decisions, ``"proposal"``
            for proposals and their refutations.
        params: ``alpha``, ``delta``, ``scale``, ``lag``, ``max_reference``, ...
    """

    dim: int
    num_points: int
    group: Group
    centre: torch.Tensor | None
    decided: bool
    decided_at: int | None
    hypotheses: list[dict]
    events: list[dict]
    params: dict
    steps: int | None = None

    @property
    def conclusive(self) -> bool:
        """As :attr:`SymmetryReport.conclusive`: the same as :attr:`decided`."""
        return self.decided

    @property
    def undecided(self) -> list[dict]:
        """The hypotheses still pending."""
        return [h for h in self.hypotheses if h["status"] == "pending"]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self) | {"group": self.group.name}
        d["group_generators"] = self.group.generators.tolist() if self.group.is_finite else None
        d["centre"] = None if self.centre is None else self.centre.tolist()
        return d

    def save(self, path) -> Path:
        """Write the report as JSON (atomically)."""
        return atomic_write_text(path, json.dumps(self.to_dict()))

    def plot(self, path, *, dpi: int = 110) -> Path:
        """The hypotheses over the stream and the confirmed group's order (see :mod:`torchsym.plotting`)."""
        from ..plotting import plot_online

        return plot_online(self, path, dpi=dpi)

    def __str__(self) -> str:
        state = (f"decided at {self.decided_at:,} points" if self.decided
                 else "not decided" + (f" (was at {self.decided_at:,})" if self.decided_at else ""))
        steps = "" if self.steps is None else f", {self.steps:,} env steps"
        lines = [f"OnlineReport: {self.dim}-D stream of {self.num_points:,} points{steps}; {state}",
                 f"  confirmed group: {self.group.name}"
                 + ("" if self.centre is None else " about (" + ", ".join(f"{c:+.4f}" for c in self.centre) + ")"),
                 f"  alpha {self.params['alpha']:g} over every hypothesis, margin {self.params['delta']:.3f}"]
        for h in self.hypotheses:
            lines.append(f"    #{h['index']} {h['group']:<6} proposed at {h['proposed_at']:>7,}: "
                         f"{_history(h)} ({h['accepted']}/{h['elements']} elements accepted)")
        return "\n".join(lines)


def _history(h: dict) -> str:
    """A hypothesis's decisions in words: a revoked one was confirmed first."""
    by = " by a proposal" if h.get("refuted") else ""
    if h["status"] == "pending":
        return "pending"
    if h["status"] == "revoked":
        confirmed = "" if h["points"] is None else f"confirmed after {h['points']:,} points, "
        return f"{confirmed}revoked at {h['revoked_at']:,}{by}"
    return f"{h['status']} after {h['points']:,} points{by}"
