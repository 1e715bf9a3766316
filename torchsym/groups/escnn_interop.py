"""Translate a torchsym :class:`~torchsym.groups.Group` into the matching escnn group.

escnn (optional extra: ``pip install 'torchsym[escnn]'``) is imported only inside
:func:`to_escnn`. Supported groups:

=====================  ==============================================
torchsym (``name``)    escnn
=====================  ==============================================
2-D ``Cn``             ``cyclic_group(n)``
2-D ``Dn``             ``dihedral_group(n)``
2-D ``SO(2)``          ``so2_group(maximum_frequency)``
2-D ``O(2)``           ``o2_group(maximum_frequency)``
3-D ``O`` / ``Oh``     ``octa_group()`` / ``full_octa_group()``
3-D ``I`` / ``Ih``     ``ico_group()`` / ``full_ico_group()``
=====================  ==============================================

The element map is *geometric*: there is one orthogonal matrix :math:`Q` (a change of frame,
found from the group's own axes) with

.. math:: \\rho^{escnn}_{std}(\\phi(g)) = Q\\, g\\, Q^{T} \\quad \\text{for every element } g,

where :math:`\\rho^{escnn}_{std}` is escnn's 2-D (``irrep(1, 1)`` / ``irrep(1)`` convention
:math:`(f, \\theta) \\mapsto R(\\theta)\\,\\mathrm{diag}(1, -1)^f`) or 3-D standard action. So
:math:`\\phi` is an isomorphism, and escnn's regular representation of :math:`\\phi(g)` is a
permutation conjugate of torchsym's regular representation of :math:`g`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

__all__ = ["EscnnElementMap", "to_escnn"]

_TOL = 1e-6
_IMPORT_ERROR = "escnn is needed for Group.to_escnn(): pip install 'torchsym[escnn]'"


def _import_escnn():
    try:
        import escnn.group as escnn_group
    except ImportError as exc:
        raise ImportError(_IMPORT_ERROR) from exc
    return escnn_group


class EscnnElementMap:
    """The map :math:`\\phi` from torchsym elements to escnn elements.

    * ``emap[i]``: the escnn element of ``group.elements[i]`` (finite groups; ``len(emap)`` is
      ``|G|``, iteration follows torchsym's element order).
    * ``emap(matrix)``: the escnn element of a ``(d, d)`` group element given as a matrix
      (finite and continuous groups).

    Attributes:
        frame: ``(d, d)`` float64 :math:`Q` with :math:`\\rho^{escnn}_{std}(\\phi(g)) = Q g Q^T`.
    """

    def __init__(self, group, escnn_group, frame: np.ndarray, convert, elements: list | None):
        self.group = group
        self.escnn_group = escnn_group
        self.frame = frame
        self._convert = convert  # (d, d) matrix already in escnn's frame -> escnn element
        self._elements = elements

    def __call__(self, matrix):
        m = np.asarray(matrix.detach().cpu() if isinstance(matrix, torch.Tensor) else matrix, float)
        if m.shape != (self.group.dim, self.group.dim):
            raise ValueError(
                f"matrix must have shape ({self.group.dim}, {self.group.dim}), got {m.shape}"
            )
        if not self.group.contains(torch.from_numpy(m), atol=1e-4):
            raise ValueError(f"matrix is not an element of {self.group.name}")
        return self._convert(self.frame @ m @ self.frame.T)

    def __getitem__(self, index: int):
        if self._elements is None:
            raise TypeError(
                f"{self.group.name} is continuous: its elements have no index; call the map on a "
                f"matrix instead, emap(matrix)"
            )
        return self._elements[index]

    def __len__(self) -> int:
        if self._elements is None:
            raise TypeError(f"{self.group.name} is continuous and has no len()")
        return len(self._elements)

    def __iter__(self):
        return iter(self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return f"EscnnElementMap({self.group.name} -> {self.escnn_group.name})"


# ----------------------------------------------------------------------------- 2-D


_FLIP = np.diag([1.0, -1.0])


def _rot2(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _planar_parts(m: np.ndarray) -> tuple[int, float]:
    """``(f, theta)`` with ``m = R(theta) diag(1, -1)^f`` (escnn's dihedral / O(2) convention)."""
    f = 0 if np.linalg.det(m) > 0 else 1
    r = m @ _FLIP if f else m
    return f, math.atan2(r[1, 0], r[0, 0]) % (2 * math.pi)


def _planar_frame(elements: np.ndarray) -> np.ndarray:
    """Rotation taking the first reflection of ``elements`` (if any) to ``diag(1, -1)``."""
    for m in elements:
        f, two_psi = _planar_parts(m)
        if f:
            return _rot2(-two_psi / 2)  # R(-psi) R(2 psi) F R(psi) = F
    return np.eye(2)


def _planar(group, eg, maximum_frequency: int):
    name = group.name
    if not group.is_finite:
        reps = group.coset_representatives.numpy()
        frame = _planar_frame(reps)
        if name == "SO(2)":
            G = eg.so2_group(maximum_frequency)
            return G, frame, lambda m: G.element(_planar_parts(m)[1], "radians")
        G = eg.o2_group(maximum_frequency)
        return G, frame, lambda m: G.element(_planar_parts(m), "radians")
    elements = group.elements.numpy()
    n = int(sum(np.linalg.det(m) > 0 for m in elements))
    frame = _planar_frame(elements)
    step = 2 * math.pi / n

    def index(theta: float) -> int:
        return round(theta / step) % n

    if name.startswith("C"):
        G = eg.cyclic_group(n)
        return G, frame, lambda m: G.element(index(_planar_parts(m)[1]), "int")
    G = eg.dihedral_group(n)

    def convert(m):
        f, theta = _planar_parts(m)
        return G.element((f, index(theta)), "int")

    return G, frame, convert


# ----------------------------------------------------------------------------- 3-D


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of escnn's unit quaternion ``[x, y, z, w]``."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _escnn_matrix(e, full: bool) -> np.ndarray:
    if full:
        f, q = e.to("[int | Q]")
        return (-1.0) ** f * _quat_matrix(np.asarray(q, float))
    return _quat_matrix(np.asarray(e.to("Q"), float))


def _max_order_axes(rotations: np.ndarray, order: int) -> np.ndarray:
    """Unit axes (one sign each) of the rotations by ``2 pi / order``."""
    target = 1 + 2 * math.cos(2 * math.pi / order)
    axes = []
    for r in rotations:
        if abs(np.trace(r) - target) < 1e-6:
            a = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
            axes.append(a / np.linalg.norm(a))
    return np.array(axes)


def _frame_of(a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """Orthonormal rows ``(a1, a2 orthogonalised, a1 x a2)``."""
    u = a2 - (a2 @ a1) * a1
    u /= np.linalg.norm(u)
    return np.stack([a1, u, np.cross(a1, u)])


def _spatial_frame(ours: np.ndarray, theirs: np.ndarray, order: int) -> np.ndarray | None:
    """A rotation ``Q`` with ``Q ours Q^T = theirs`` as sets, aligning two ``order``-fold axes."""
    rot_o = ours[np.linalg.det(ours) > 0]
    rot_t = theirs[np.linalg.det(theirs) > 0]
    ax_o, ax_t = _max_order_axes(rot_o, order), _max_order_axes(rot_t, order)
    b1 = ax_t[0]
    b2 = next(b for b in ax_t[1:] if abs(abs(b @ b1) - 1) > 1e-6)
    cos_t = b1 @ b2
    target = _frame_of(b1, b2)
    a1 = ax_o[0]
    flat_t = theirs.reshape(len(theirs), -1)
    for a2 in ax_o[1:]:
        for s in (1.0, -1.0):
            if abs(s * (a2 @ a1) - cos_t) > 1e-6:
                continue
            q = target.T @ _frame_of(a1, s * a2)
            moved = (q @ ours @ q.T).reshape(len(ours), -1)
            dist = np.abs(moved[:, None] - flat_t[None]).max(-1).min(1)
            if dist.max() < _TOL:
                return q
    return None


def _spatial(group, eg):
    factories = {
        "O": (eg.octa_group, False, 4),
        "Oh": (eg.full_octa_group, True, 4),
        "I": (eg.ico_group, False, 5),
        "Ih": (eg.full_ico_group, True, 5),
    }
    G_factory, full, order = factories[group.name]
    G = G_factory()
    escnn_elements = list(G.elements)
    theirs = np.stack([_escnn_matrix(e, full) for e in escnn_elements])
    ours = group.elements.numpy()
    frame = _spatial_frame(ours, theirs, order)
    if frame is None:  # pragma: no cover - every O/Oh/I/Ih is conjugate to escnn's
        raise RuntimeError(f"could not align {group.name} with escnn's {G.name} (internal error)")
    flat_t = theirs.reshape(len(theirs), -1)

    def convert(m):
        dist = np.abs(flat_t - m.reshape(1, -1)).max(-1)
        k = int(dist.argmin())
        if dist[k] > 1e-4:
            raise ValueError(f"matrix is not an element of {group.name}")
        return escnn_elements[k]

    return G, frame, convert


# ----------------------------------------------------------------------------- entry point

_SPATIAL = ("O", "Oh", "I", "Ih")


def to_escnn(group, maximum_frequency: int = 3):
    """The escnn group matching ``group`` and the map from its elements to escnn's.

    Args:
        group: a torchsym group: 2-D ``Cn``, ``Dn``, ``SO(2)``, ``O(2)``, or 3-D ``O``, ``Oh``,
            ``I``, ``Ih`` (in any orientation).
        maximum_frequency: passed to escnn's ``so2_group`` / ``o2_group`` (continuous groups).

    Returns:
        ``(escnn_group, element_map)``: an ``escnn.group.Group`` and an :class:`EscnnElementMap`
        (``element_map[i]`` is the escnn element of ``group.elements[i]``).

    Raises:
        ImportError: escnn is not installed.
        NotImplementedError: a group escnn has no counterpart for here (e.g. 3-D ``Cn``, ``Td``).
    """
    from torchsym.groups.group import Group  # noqa: PLC0415 - group.py imports this module lazily

    if not isinstance(group, Group):
        raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
    mf = maximum_frequency
    if isinstance(mf, bool) or not isinstance(mf, int) or mf < 1:
        raise ValueError(f"maximum_frequency must be an int >= 1, got {maximum_frequency!r}")
    if group.dim == 3 and group.name not in _SPATIAL:
        raise NotImplementedError(
            f"to_escnn() supports 2-D Cn, Dn, SO(2), O(2) and 3-D {', '.join(_SPATIAL)}; got the "
            f"3-D group {group.name}"
        )
    eg = _import_escnn()
    if group.dim == 2:
        G, frame, convert = _planar(group, eg, maximum_frequency)
    else:
        G, frame, convert = _spatial(group, eg)
    elements = None
    if group.is_finite:
        mats = group.elements.numpy()
        elements = [convert(frame @ m @ frame.T) for m in mats]
        if len({e for e in elements}) != len(elements):  # pragma: no cover - internal check
            raise RuntimeError(f"element map of {group.name} is not injective (internal error)")
    return G, EscnnElementMap(group, G, frame, convert, elements)
