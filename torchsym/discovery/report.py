"""What discovery found: every candidate, the accepted ones, the group, parameters, timings."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import torch

from .._io import atomic_write_text
from ..groups import Group
from .bands import circular_runs

__all__ = ["Candidate", "FamilyResult", "InconclusiveWarning", "SymmetryReport"]

FORMAT = "torchsym.SymmetryReport/1"


class InconclusiveWarning(UserWarning):
    """:func:`torchsym.discover` left candidates undecided: the group may be a subgroup of the
    symmetry (``report.undecided`` says what a larger buffer would settle)."""


@dataclass
class Candidate:
    """One tested transformation."""

    family: str
    kind: str  # rotation | reflection | rotoreflection
    axis: list | None  # rotation axis or mirror normal (unit); None for 2-D rotations
    angle: float
    matrix: torch.Tensor
    confidence: float
    accepted: bool


@dataclass
class FamilyResult:
    """The scores of one candidate family (a sweep over angles, or a fixed list of matrices)."""

    name: str
    kind: str
    params: torch.Tensor  # (A,) sweep angle of each member
    matrices: torch.Tensor  # (A, d, d)
    confidence: torch.Tensor  # (A,)
    accepted: torch.Tensor  # (A,) bool
    describe: list = field(default_factory=list)  # per member: {"kind", "axis", "angle"}
    undecided: torch.Tensor | None = None  # (A,) bool: neither accepted nor rejected (calibrated mode)

    def __post_init__(self):
        if self.undecided is None:
            self.undecided = torch.zeros_like(self.accepted)

    def candidates(self) -> list[Candidate]:
        return [
            Candidate(self.name, d["kind"], d["axis"], float(d["angle"]), self.matrices[i],
                      float(self.confidence[i]), bool(self.accepted[i]))
            for i, d in enumerate(self.describe)
        ]

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "params": self.params.tolist(),
            "matrices": self.matrices.tolist(),
            "confidence": self.confidence.tolist(),
            "accepted": self.accepted.tolist(),
            "undecided": self.undecided.tolist(),
            "describe": self.describe,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "FamilyResult":
        return cls(
            name=str(d["name"]),
            kind=str(d["kind"]),
            params=torch.tensor(d["params"], dtype=torch.float64),
            matrices=torch.tensor(d["matrices"], dtype=torch.float64),
            confidence=torch.tensor(d["confidence"], dtype=torch.float64),
            accepted=torch.tensor(d["accepted"], dtype=torch.bool),
            describe=list(d["describe"]),
            undecided=torch.tensor(d["undecided"], dtype=torch.bool) if "undecided" in d else None,
        )


def _working_note(params: dict) -> str:
    """Duplicates dropped and the working-set cap, for the report's header (older reports: nothing)."""
    distinct, used = params.get("distinct_points"), params.get("working_points")
    if not (_is_number(distinct) and _is_number(used)):
        return ""
    if used < distinct:
        return f" ({distinct} distinct; tested on a uniform {used} of them)"
    return f" ({distinct} distinct)" if params.get("duplicates") else ""


def _split_note(params: dict) -> str:
    """How the held-out tests were drawn, for the report's header (older reports: nothing)."""
    if params.get("split") != "blocks":
        return ""
    deff = params.get("design_effect")
    return " in blocks" + (f" (design effect {deff:.2g})" if deff is not None else "")


@dataclass
class SymmetryReport:
    """The result of :func:`torchsym.discover`.

    Attributes:
        method: ``"paper"`` or ``"calibrated"``.
        dim: 2 or 3.
        num_points: buffer size.
        params: the parameters used; for the calibrated mode also the tolerance it derived
            (``scale``, ``median_radius``), the identity's ``baseline`` and the ``threshold``,
            the ``split`` of the held-out tests and its ``design_effect`` (1 for a random split).
        families: per family, the confidence of every tested member.
        elements: the refined accepted elements, as dicts (kind, axis, angle, confidence, matrix).
        group: the exact :class:`~torchsym.Group` the accepted elements generate.
        timings: seconds per stage.
        points: up to 2000 of the buffer's points, for the figures (:meth:`plot`).
        undecided: the candidates the buffer could neither accept nor reject (calibrated mode), as
            dicts like ``elements`` with their ``lower``/``upper`` bounds and the ``points_needed``
            to decide them; empty when the decision is :attr:`conclusive`.
    """

    method: str
    dim: int
    num_points: int
    params: dict
    families: list[FamilyResult]
    elements: list[dict]
    group: Group
    timings: dict
    points: torch.Tensor | None = None
    undecided: list[dict] = field(default_factory=list)

    @property
    def conclusive(self) -> bool:
        """Whether every candidate was decided: nothing outside the group is left undecided, and
        the group the test accepted was not refused by the support check
        (:mod:`~torchsym.discovery.support`).

        When ``False``, :attr:`group` is what the buffer shows, and the true group may be
        larger: :attr:`undecided` lists what a larger buffer would settle.
        """
        return not self.undecided and self._refused() is None

    def _refused(self) -> dict | None:
        """The support check's summary when it refused the accepted group, else ``None``."""
        s = self.params.get("support")
        ok = isinstance(s, dict) and s.get("passed") is False and all(_is_number(s.get(k)) for k in ("ratio", "limit"))
        return s if ok else None

    @property
    def warning(self) -> str | None:
        """A one-line warning when the decision is not conclusive, else ``None``."""
        if self.conclusive:
            return None
        refused = self._refused()
        if refused is not None:
            return (f"inconclusive: the points test accepted {refused.get('group')}, but the buffer's convex hull "
                    f"grows {refused['ratio']:.1f}x more under it than sampling explains (limit "
                    f"{refused['limit']:g}): a dense symmetric core, a sparse rim that refutes it; "
                    f"{self.group.name} is what this buffer shows, more points on the rim would decide")
        need = [e.get("points_needed") for e in self.undecided]
        need = [n for n in need if n is not None and math.isfinite(n)]
        more = f"; about {int(max(need)):,} points would decide them" if need else ""
        base = self.params.get("baseline")
        if base is not None and base < 0.5 and self.params.get("epsilon") is not None:
            more += (f" (epsilon={self.params['epsilon']:g} is finer than the buffer's sampling: the identity "
                     f"matches only {base:.0%} of fresh points; leave epsilon unset)")
        return (f"inconclusive: {len(self.undecided)} candidate(s) neither accepted nor rejected; "
                f"{self.group.name} is what this buffer shows, the symmetry may be larger{more}")

    @property
    def centre(self) -> torch.Tensor | None:
        """``(dim,)`` float64: the point the group's elements are about, in the buffer's
        coordinates (element ``g`` maps ``x`` to ``g (x - centre) + centre``); ``None`` when the
        group fixes nothing (the trivial group). The origin unless discovery found the buffer's
        centre elsewhere (``params["centre"]``: its standard error per direction the group moves,
        and whether it was snapped onto the origin)."""
        c = _centre_params(self.params)
        if c is None:
            return None if self.group.is_finite and self.group.order == 1 else torch.zeros(self.dim, dtype=torch.float64)
        return None if c["centre"] is None else torch.tensor(c["centre"], dtype=torch.float64)

    def affine_elements(self) -> torch.Tensor:
        """``(K, dim + 1, dim + 1)`` homogeneous matrices of the group's elements about
        :attr:`centre`: ``[[g, (I - g) c], [0, 1]]`` (a continuous group: its discretisation to
        8 turns per coset, as :meth:`~torchsym.Group.discretize`)."""
        g = self.group.elements if self.group.is_finite else self.group.discretize(8).elements
        g = g.double()
        c = self.centre if self.centre is not None else torch.zeros(self.dim, dtype=torch.float64)
        out = torch.zeros(g.shape[0], self.dim + 1, self.dim + 1, dtype=torch.float64)
        out[:, : self.dim, : self.dim] = g
        out[:, : self.dim, self.dim] = c - g @ c
        out[:, self.dim, self.dim] = 1.0
        return out

    @property
    def candidates(self) -> list[Candidate]:
        """Every tested transformation."""
        return [c for fam in self.families for c in fam.candidates()]

    @property
    def accepted(self) -> list[Candidate]:
        """The tested transformations whose confidence passed the threshold."""
        return [c for fam in self.families for c in fam.candidates() if c.accepted]

    # --- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "method": self.method,
            "dim": self.dim,
            "num_points": self.num_points,
            "params": self.params,
            "families": [f.to_dict() for f in self.families],
            "elements": [{**e, "matrix": torch.as_tensor(e["matrix"]).tolist()} for e in self.elements],
            "group": self.group.to_dict(),
            "timings": self.timings,
            "points": None if self.points is None else self.points.tolist(),
            "undecided": [{**e, "matrix": torch.as_tensor(e["matrix"]).tolist()} for e in self.undecided],
        }

    @classmethod
    def from_dict(cls, d: dict) -> "SymmetryReport":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"not a torchsym symmetry report (expected format {FORMAT!r})")
        try:
            _check_elements(d["elements"], d["dim"])
            _check_elements(d.get("undecided", []), d["dim"], "undecided")
            report = cls(
                method=str(d["method"]),
                dim=int(d["dim"]),
                num_points=int(d["num_points"]),
                params=dict(d["params"]),
                families=[FamilyResult.from_dict(f) for f in d["families"]],
                elements=list(d["elements"]),
                group=Group.from_dict(d["group"]),
                timings=dict(d["timings"]),
                points=None if d.get("points") is None else torch.tensor(d["points"], dtype=torch.float32),
                undecided=list(d.get("undecided", [])),
            )
            str(report)  # a report that loads can be printed: its params and families hold what that reads
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ValueError(f"corrupt symmetry report: {type(exc).__name__}: {exc}") from None
        return report

    def save(self, path) -> Path:
        """Write the report as JSON (atomically: a crash leaves no half-written file)."""
        return atomic_write_text(path, json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path) -> "SymmetryReport":
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise ValueError(f"{path} is not a valid symmetry report (corrupt or truncated JSON: "
                             f"{type(exc).__name__})") from None
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc

    def plot(self, path, *, dpi: int = 110):
        """Draw the report like the paper's Figs. 2-5 into a PNG file (see :mod:`torchsym.plotting`)."""
        from ..plotting import plot_report

        return plot_report(self, path, dpi=dpi)

    # --- display ---------------------------------------------------------------------------
    def __str__(self) -> str:
        p = self.params
        lines = [f"SymmetryReport: {self.dim}-D buffer of {self.num_points} points, method={self.method!r}"
                 + _working_note(p)]
        if self.method == "paper":
            lines.append(f"  epsilon={p['epsilon']:g}  threshold={p['threshold']:g}  num_tests={p['num_tests']}"
                         f"  angle_increment={p['angle_increment']:g}")
        else:
            lines.append(f"  tolerance: {p['scale']:.3g} x {p['knn']}-NN distance (median radius "
                         f"{p['median_radius']:.3g}); identity confidence {p['baseline']:.3f}; "
                         f"{p['num_tests']} held-out tests" + _split_note(p))
            if p.get("alpha") is not None:
                lines.append(f"  decision: accepted if lower bound >= {p['threshold']:.3f} (excess miss rate "
                             f"<= {p['margin']:.3g}), rejected if upper bound < it; error rate "
                             f"{p['alpha']:g} per decision each way")
            else:
                lines.append(f"  decision: accepted if confidence >= {p['threshold']:.3f}")
        lines.append(f"  {'family':<40} {'tested':>6} {'accepted':>8}  max conf  accepted angles (deg)")
        for fam in self.families:
            acc = fam.accepted
            n_acc = int(acc.sum())
            angles = ""
            if n_acc == acc.numel() and n_acc > 1:
                angles = "all"
            elif n_acc:
                degs = [math.degrees(float(d["angle"])) for d in fam.describe]
                parts = []
                for start, length in circular_runs(acc):
                    a, b = degs[start], degs[(start + length - 1) % len(degs)]
                    parts.append(f"{a:.0f}" if length == 1 else f"{a:.0f} to {b:.0f}")
                angles = ", ".join(parts[:6]) + (" ..." if len(parts) > 6 else "")
            lines.append(f"  {fam.name:<40} {acc.numel():>6} {n_acc:>8}  {float(fam.confidence.max()):8.3f}  {angles}")
        s = p.get("support")
        if isinstance(s, dict) and all(_is_number(s.get(k)) for k in ("ratio", "limit")):
            verdict = "passed" if s.get("passed") else f"refused {s.get('group')}"
            lines.append(f"  support: the hull grows {s['ratio']:.2f}x what sampling explains under the group "
                         f"(limit {s['limit']:g}): {verdict}")
        lines.append(f"  group: {self.group.name} (order {self.group.order})" + _frame_note(p.get("frame")))
        note = _centre_note(_centre_params(p))
        if note:
            lines.append(f"  centre: {note}")
        shown = self.elements[:12]
        for e in shown:
            ax = "" if e.get("axis") is None else " axis (" + ", ".join(f"{c:+.3f}" for c in e["axis"]) + ")"
            if e.get("continuous"):
                lines.append(f"    every rotation{ax or ' (about the origin)'}")
                continue
            err = e.get("stderr")
            pm = "" if not err else f" ± {math.degrees(err):.2g} deg"  # the axis', normal's or line's
            lines.append(f"    {e['kind']:<15}{ax} angle {math.degrees(e['angle']):7.2f} deg{pm}"
                         f"  confidence {e['confidence']:.3f}")
        if len(self.elements) > len(shown):
            lines.append(f"    ... and {len(self.elements) - len(shown)} more elements")
        for e in self.undecided[:6]:
            ax = "" if e.get("axis") is None else " axis (" + ", ".join(f"{c:+.3f}" for c in e["axis"]) + ")"
            n = e.get("points_needed")
            need = f", ~{int(n):,} points to decide" if n is not None and math.isfinite(n) else ""
            lines.append(f"    undecided: {e['kind']:<15}{ax} angle {math.degrees(e['angle']):7.2f} deg  "
                         f"confidence {e['confidence']:.3f} [{e['lower']:.3f}, {e['upper']:.3f}]{need}")
        if len(self.undecided) > 6:
            lines.append(f"    ... and {len(self.undecided) - 6} more undecided")
        if self.warning:
            lines.append(f"  warning: {self.warning}")
        t = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in self.timings.items())
        lines.append(f"  timings: {t}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"SymmetryReport(method={self.method!r}, dim={self.dim}, group={self.group.name!r})"


def _frame_note(frame: dict | None) -> str:
    """How the group's orientation was settled (calibrated mode's frame fit)."""
    if not frame:
        return ""
    err = "frame error unknown" if frame["stderr"] is None else f"frame ± {math.degrees(frame['stderr']):.2g} deg"
    if frame["snapped"]:
        return f"; {err}, snapped onto exact axes ({frame['snap_distance']:.2g} standard errors away)"
    if frame["refined"]:
        return f"; {err}, fitted (no exact frame within the error)"
    return f"; {err}, kept as found (the fitted frame failed the test)"


def _centre_params(params: dict) -> dict | None:
    """``params["centre"]`` when it holds what the report reads (older reports: ``None``)."""
    c = params.get("centre")
    if not isinstance(c, dict) or c.get("mode") not in ("auto", "given", "origin"):
        return None
    centre = c.get("centre")
    if centre is not None and (not isinstance(centre, list) or not all(_is_number(x) for x in centre)):
        return None
    return c


def _centre_note(c: dict | None) -> str:
    """The centre line of the report: where the elements are about, and how sure that is."""
    if c is None or c["centre"] is None:
        return ""
    se = c.get("stderr")
    # as many decimals as the error resolves (one digit of it), else four significant figures
    digits = None if not se or min(se) <= 0 else min(12, max(0, 1 - math.floor(math.log10(min(se)))))
    point = "(" + ", ".join(f"{x:.4g}" if digits is None else f"{x:.{digits}f}" for x in c["centre"]) + ")"
    pm = "" if not se else " ± " + ", ".join(f"{x:.2g}" for x in se) + " (per direction the group moves)"
    if c["mode"] == "given":
        return f"{point}, as given"
    if c["mode"] == "origin":
        return "the origin (centre=None)"
    if c.get("snapped"):
        dist = c.get("distance")
        return ("the origin" + ("" if dist is None else f" (the estimate {dist:.2g} standard errors from it)")
                + (f"; estimate{pm}" if pm else ""))
    return f"{point}{pm}, estimated from the buffer's hull"


def _check_elements(elements, dim, name: str = "elements") -> None:
    """``ValueError`` unless ``elements`` is a list of element descriptions that ``__str__`` and
    ``plot`` can read: kind, a ``dim x dim`` matrix, a numeric angle, an axis of ``dim`` numbers or
    null, a numeric or null confidence (and stderr)."""
    if not isinstance(elements, list):
        raise ValueError(f"{name!r} must be a list, got {type(elements).__name__}")
    if dim not in (2, 3):
        raise ValueError(f"'dim' must be 2 or 3, got {dim!r}")
    for i, e in enumerate(elements):
        if not isinstance(e, dict) or not isinstance(e.get("kind"), str):
            raise ValueError(f"{name}[{i}] must be an object with a 'kind'")
        m = e.get("matrix")
        if (not isinstance(m, list) or len(m) != dim
                or any(not isinstance(row, list) or len(row) != dim or not all(_is_number(x) for x in row)
                       for row in m)):
            raise ValueError(f"{name}[{i}]['matrix'] must be a {dim} x {dim} list of numbers")
        if not _is_number(e.get("angle")):
            raise ValueError(f"{name}[{i}]['angle'] must be a number")
        axis = e.get("axis")
        if axis is not None and (not isinstance(axis, list) or not all(_is_number(x) for x in axis)):
            raise ValueError(f"{name}[{i}]['axis'] must be a list of numbers or null")
        for key in ("confidence", "stderr", "lower", "upper", "points_needed"):
            if e.get(key) is not None and not _is_number(e[key]):
                raise ValueError(f"{name}[{i}][{key!r}] must be a number or null")
        if name == "undecided" and not all(_is_number(e.get(k)) for k in ("confidence", "lower", "upper")):
            raise ValueError(f"{name}[{i}] needs numeric 'confidence', 'lower' and 'upper'")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)
