"""Figures of a :class:`~torchsym.discovery.report.SymmetryReport`, like the paper's Figs. 2-5, and
of an :class:`~torchsym.discovery.online.OnlineReport` (:func:`plot_online`).

One PNG with three kinds of panel:

* the buffer (a sample of its points) with the mirror lines (2-D) or planes (3-D) found;
* a circle per rotation family with a mark at every tested angle, green where the candidate was
  accepted and red where it was not (the paper's Figs. 2, 3 and 5);
* the confidence of every family against its angle, with the acceptance threshold.

matplotlib is an optional dependency (``pip install 'torchsym[plot]'``); figures are drawn with
the Agg backend, so no display is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch

from ._io import atomic_write

__all__ = ["plot_report", "plot_online"]

_GREEN, _RED, _BLUE = "#2ca02c", "#d62728", "#1f77b4"


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - matplotlib is installed with the plot extra
        raise ImportError("plotting needs matplotlib: pip install 'torchsym[plot]'") from exc
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _mirrors(report) -> list[list[float]]:
    """Unit normals of the mirrors in the group found (its reflections)."""
    return [e["axis"] for e in report.elements if e.get("kind") == "reflection" and e.get("axis") is not None]


def _threshold(report) -> float:
    return float(report.params.get("threshold", 0.5))


def _circle(ax, fam, title: str) -> None:
    t = torch.linspace(0, 2 * math.pi, 200)
    ax.plot(torch.cos(t), torch.sin(t), color="0.8", lw=1)
    ang = fam.params.double()  # mirror families: the sweep angle, twice the line angle
    acc = fam.accepted
    step = max(1, ang.numel() // 180)  # about the paper's 2-degree spacing of marks
    ang, acc = ang[::step], acc[::step]
    ax.scatter(torch.cos(ang[~acc]), torch.sin(ang[~acc]), s=9, color=_RED, label="rejected")
    ax.scatter(torch.cos(ang[acc]), torch.sin(ang[acc]), s=9, color=_GREEN, label="accepted")
    ax.set_aspect("equal")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def _centre(report) -> torch.Tensor:
    """Where the mirrors pass: the report's centre (the origin for the trivial group)."""
    c = report.centre
    return torch.zeros(report.dim, dtype=torch.float64) if c is None else c


def _centre_caption(report) -> str:
    """``"\\ncentre (0.5, -0.3) ± 0.002"`` when the elements are not about the origin."""
    c = report.centre
    if c is None or not bool(c.any()):
        return ""
    se = (report.params.get("centre") or {}).get("stderr")
    pm = "" if not se else " ± " + "/".join(f"{x:.1g}" for x in se)
    return "\ncentre (" + ", ".join(f"{x:.3g}" for x in c.tolist()) + ")" + pm


def _buffer_2d(ax, report) -> None:
    pts = report.points
    c = _centre(report)
    if pts is not None:
        ax.scatter(pts[:, 0], pts[:, 1], s=2, color=_BLUE, alpha=0.5)
        span = float((pts.double() - c).abs().max()) * 1.15 or 1.0
    else:
        span = 1.0
    full = not report.group.is_finite and any(e.get("kind") == "reflection" for e in report.elements)
    normals = _mirrors(report)
    if full:  # O(2): every line through the centre is a mirror; draw a few
        normals = [[math.cos(a), math.sin(a)] for a in torch.linspace(0, math.pi, 9)[:-1].tolist()]
    cx, cy = float(c[0]), float(c[1])
    for n in normals:
        d = (-n[1], n[0])
        ax.plot([cx - span * d[0], cx + span * d[0]], [cy - span * d[1], cy + span * d[1]], color=_GREEN, lw=1.5)
    ax.plot([cx], [cy], "k+")
    ax.set_aspect("equal")
    ax.set_xlim(cx - span, cx + span)
    ax.set_ylim(cy - span, cy + span)
    ax.set_title(f"buffer and mirror lines: group {report.group.name}{_centre_caption(report)}"
                 f"{_frame_caption(report)}", fontsize=9)


def _frame_caption(report) -> str:
    """``", frame ± 0.02 deg (snapped)"``: the fitted frame's standard error, if there is one."""
    frame = report.params.get("frame")
    if not frame:
        return ""
    how = "snapped" if frame["snapped"] else ("fitted" if frame["refined"] else "as found")
    if frame["stderr"] is None:
        return f"\nframe error unknown ({how})"
    return f"\nframe ± {math.degrees(frame['stderr']):.2g} deg ({how})"


def _buffer_3d(ax, report) -> None:
    pts = report.points
    c = _centre(report)
    span = 1.0
    if pts is not None:
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=1, color=_BLUE, alpha=0.4)
        span = float((pts.double() - c).abs().max()) * 1.1 or 1.0
    grid = torch.linspace(-span, span, 2)
    for n in _mirrors(report)[:9]:
        n = torch.tensor(n, dtype=torch.float64)
        a = torch.linalg.cross(n, torch.eye(3, dtype=torch.float64)[int(torch.argmin(n.abs()))])
        a = a / a.norm()
        b = torch.linalg.cross(n, a)
        u, v = torch.meshgrid(grid, grid, indexing="ij")
        plane = c + u[..., None] * a + v[..., None] * b  # through the centre
        ax.plot_surface(plane[..., 0].numpy(), plane[..., 1].numpy(), plane[..., 2].numpy(), color=_GREEN,
                        alpha=0.25)
    ax.set_title(f"buffer and mirror planes: group {report.group.name}{_centre_caption(report)}"
                 f"{_frame_caption(report)}", fontsize=9)


def plot_report(report, path, *, dpi: int = 110) -> Path:
    """Write the report's figure to ``path`` (PNG), atomically; returns the path."""
    plt = _pyplot()
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"path must end in .png, got {str(path)!r}")
    rotations = [f for f in report.families if f.kind in ("rotation", "reflection") and f.params.numel() > 1]
    circles = rotations[:6]
    ncols = 2 + len(circles)
    fig = plt.figure(figsize=(3.2 * ncols, 3.4))
    if report.dim == 3:
        _buffer_3d(fig.add_subplot(1, ncols, 1, projection="3d"), report)
    else:
        _buffer_2d(fig.add_subplot(1, ncols, 1), report)
    for i, fam in enumerate(circles):
        _circle(fig.add_subplot(1, ncols, 2 + i), fam, fam.name)
    ax = fig.add_subplot(1, ncols, ncols)
    for fam in report.families:
        if fam.params.numel() > 1:
            ax.plot(torch.rad2deg(fam.params), fam.confidence, lw=1, label=fam.name)
        else:
            ax.scatter([0.0], fam.confidence, s=14, label=fam.name)
    ax.axhline(_threshold(report), color="k", ls="--", lw=1, label="threshold")
    ax.set_xlabel("angle (deg)")
    ax.set_ylabel("confidence")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=5, loc="lower right")
    ax.set_title(f"confidence ({report.method})", fontsize=9)
    fig.tight_layout()
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)


_STATUS_COLOURS = {"confirmed": _GREEN, "rejected": _RED, "revoked": "#ff7f0e", "pending": "#7f7f7f"}


def plot_online(report, path, *, dpi: int = 110) -> Path:
    """Write an online report's figure to ``path`` (PNG), atomically: each hypothesis from its
    proposal to its decision, coloured by the outcome, and the confirmed group's order over the
    stream."""
    plt = _pyplot()
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"path must end in .png, got {str(path)!r}")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 4.8), sharex=True,
                                      gridspec_kw={"height_ratios": [max(len(report.hypotheses), 1), 3]})
    end = report.num_points
    for i, h in enumerate(report.hypotheses):
        stop = h["decided_at"] if h["decided_at"] is not None else end
        colour = _STATUS_COLOURS.get(h["status"], "k")
        top.plot([h["proposed_at"], stop], [i, i], color=colour, lw=4, solid_capstyle="butt")
        if h.get("revoked_at") is not None:
            top.plot([stop, h["revoked_at"]], [i, i], color=colour, lw=1.5)
        top.text(h["proposed_at"], i + 0.3, f"#{h['index']} {h['group']} {h['status']}", fontsize=6)
    top.set_ylim(-0.6, max(len(report.hypotheses), 1) - 0.2)
    top.set_yticks([])
    top.set_title(f"online discovery: {report.group.name} confirmed"
                  + (f", decided at {report.decided_at:,} points" if report.decided_at else ", not decided"), fontsize=9)
    # the confirmed group's order after each confirmation (the largest so far)
    times, orders, best = [0], [1.0], 1.0
    for e in report.events:
        if e["event"] == "confirmed":
            h = next(h for h in report.hypotheses if h["index"] == e["hypothesis"])
            best = max(best, math.inf if h["order"] is None else h["order"])  # None: a continuous group
            times.append(e["points"])
            orders.append(best)
    times.append(end)
    orders.append(orders[-1])
    shown = [o if math.isfinite(o) else 64.0 for o in orders]
    bottom.step(times, shown, where="post", color=_BLUE)
    bottom.set_yscale("log", base=2)
    bottom.set_ylabel("confirmed order (inf shown as 64)", fontsize=7)
    bottom.set_xlabel("points seen")
    for ax in (top, bottom):
        if report.decided_at:
            ax.axvline(report.decided_at, color="k", ls="--", lw=1)
    fig.tight_layout()
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)
