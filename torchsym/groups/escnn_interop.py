"""Translate a torchsym :class:`~torchsym.groups.Group` into the matching escnn group.

escnn (optional extra: ``pip install 'torchsym[escnn]'``) is imported only inside
:func:`to_escnn` (``to_escnn(group)``; exported by :mod:`torchsym.groups`). Planar groups:

=====================  ==============================================
torchsym (``name``)    escnn
=====================  ==============================================
2-D ``Cn``             ``cyclic_group(n)``
2-D ``Dn``             ``dihedral_group(n)``
2-D ``SO(2)``          ``so2_group(maximum_frequency)``
2-D ``O(2)``           ``o2_group(maximum_frequency)``
=====================  ==============================================

Groups in space are escnn's subgroups ``o3_group(mf).subgroup(id)`` of O(3) (``n >= 2``;
``mf`` is ``maximum_frequency``; ``x C2`` is the direct product with :math:`\\{I, -I\\}`):

===================  ======================  ==================================================
torchsym (``name``)  ``id``                  escnn group
===================  ======================  ==================================================
``C1``               ``(False, False, 1)``   ``cyclic_group(1)``
``Ci``               ``(True, False, 1)``    ``cyclic_group(2)``: the inversion
``Cs``               ``('cone', 1)``         ``cyclic_group(2)``: a mirror
``Cn``               ``(False, False, n)``   ``cyclic_group(n)``
``Cnv``              ``('cone', n)``         ``dihedral_group(n)`` (a pyramid)
``Cnh``, even ``n``  ``(True, False, n)``    ``cylinder_discrete_group(n)`` = ``Cn x C2``
``S2n``, odd ``n``   ``(True, False, n)``    ``cylinder_discrete_group(n)`` (``S6 = C3 x C2``)
``Dn``               ``(False, True, n)``    ``dihedral_group(n)``
``Dnh``, even ``n``  ``(True, True, n)``     ``full_cylinder_discrete_group(n)`` = ``Dn x C2``
``Dnd``, odd ``n``   ``(True, True, n)``     ``full_cylinder_discrete_group(n)`` (``D3d``, ...)
``O`` / ``Oh``       ``(b, 'octa')``         ``octa_group()`` / ``full_octa_group()``
``I`` / ``Ih``       ``(b, 'ico')``          ``ico_group()`` / ``full_ico_group()``
``Cinf``             ``(False, False, -1)``  ``so2_group(mf)``
``Cinfv``            ``('cone', -1)``        ``o2_group(mf)`` (a cone)
``Cinfh``            ``(True, False, -1)``   ``cylinder_group(mf)`` = ``SO(2) x C2``
``Dinf``             ``(False, True, -1)``   ``o2_group(mf)``
``Dinfh``            ``(True, True, -1)``    ``full_cylinder_group(mf)`` = ``O(2) x C2``
===================  ======================  ==================================================

(``b`` is ``False`` for the rotation group, ``True`` for the full one.) escnn has no counterpart
for ``Cnh`` with odd ``n`` (``C3h``, ...), ``S2n`` with even ``n`` (``S4``, ``S8``, ...),
``Dnh`` with odd ``n`` (``D3h``, ...) and ``Dnd`` with even ``n`` (``D2d``, ...): its subgroups
with improper elements either contain :math:`-I` (the products with :math:`\\{I, -I\\}`) or are
``Cs`` and the cones ``Cnv``, ``Cinfv``, and these groups are neither. escnn 1.0.11 does not
implement the tetrahedral subgroups (``'tetra'``, ``'fulltetra'``), so ``T``, ``Td`` and ``Th``
are not supported either. These raise ``NotImplementedError``.

The element map is *geometric*: there is one orthogonal matrix :math:`Q` (a change of frame,
found from the group's own axes) with

.. math:: \\rho^{escnn}_{std}(\\phi(g)) = Q\\, g\\, Q^{T} \\quad \\text{for every element } g,

where :math:`\\rho^{escnn}_{std}` is escnn's 2-D (``irrep(1, 1)`` / ``irrep(1)`` convention
:math:`(f, \\theta) \\mapsto R(\\theta)\\,\\mathrm{diag}(1, -1)^f`) or 3-D standard action (in 3-D:
``o3_group().standard_representation()`` of the element's inclusion into O(3),
:math:`(f, q) \\mapsto (-1)^f R(q)`). So :math:`\\phi` is an isomorphism, and escnn's regular
representation of :math:`\\phi(g)` is a permutation conjugate of torchsym's regular
representation of :math:`g`.
"""

from __future__ import annotations

import math
import re

import numpy as np
import torch

from torchsym.groups.group import Group
from torchsym.transforms import vec_perpendicular

__all__ = ["EscnnElementMap", "to_escnn"]

_TOL = 1e-6
_IMPORT_ERROR = "escnn is needed for torchsym.groups.to_escnn(): pip install 'torchsym[escnn]'"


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
        subgroup_id: 3-D groups: the ``id`` of ``escnn_group`` as a subgroup of escnn's O(3)
            (see the module docstring); ``None`` in 2-D.
        inclusion: 3-D groups: escnn's map from ``escnn_group``'s elements to O(3)'s (the second
            value of ``o3_group().subgroup(id)``); ``None`` in 2-D.
    """

    def __init__(
        self,
        group,
        escnn_group,
        frame: np.ndarray,
        convert,
        elements: list | None,
        *,
        subgroup_id: tuple | None = None,
        inclusion=None,
    ):
        self.group = group
        self.escnn_group = escnn_group
        self.frame = frame
        self.subgroup_id = subgroup_id
        self.inclusion = inclusion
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

_SUPPORTED = (
    "2-D Cn, Dn, SO(2), O(2); 3-D C1, Ci, Cs, Cn, Cnv, Cnh (n even), S2n (n odd), Dn, "
    "Dnh (n even), Dnd (n odd), O, Oh, I, Ih, Cinf, Cinfv, Cinfh, Dinf, Dinfh, SO(3), O(3)"
)
_NAMED_IDS = {
    "C1": (False, False, 1),
    "Ci": (True, False, 1),
    "Cs": ("cone", 1),
    "O": (False, "octa"),
    "Oh": (True, "octa"),
    "I": (False, "ico"),
    "Ih": (True, "ico"),
    "Cinf": (False, False, -1),
    "Cinfv": ("cone", -1),
    "Cinfh": (True, False, -1),
    "Dinf": (False, True, -1),
    "Dinfh": (True, True, -1),
    "SO(3)": (False, "so3"),
    "O(3)": (True, "so3"),  # O(3) itself
}
_AXIAL = re.compile(r"([CDS])(\d+)([vhd]?)")
_NO_TETRA = "escnn 1.0.11 does not implement the tetrahedral subgroups of O(3)"


def _unsupported(name: str, reason: str) -> NotImplementedError:
    return NotImplementedError(
        f"to_escnn() has no escnn counterpart for the 3-D group {name} ({reason}); it supports "
        f"{_SUPPORTED}"
    )


def _subgroup_id(name: str) -> tuple:
    """The id of the subgroup of escnn's O(3) conjugate to the 3-D group called ``name``."""
    if name in _NAMED_IDS:
        return _NAMED_IDS[name]
    if name in ("T", "Td", "Th"):
        raise _unsupported(name, _NO_TETRA)
    match = _AXIAL.fullmatch(name)
    if match is None:  # pragma: no cover - schoenflies_name / continuous_name give no other names
        raise _unsupported(name, "unknown name")
    kind, n, suffix = match.group(1), int(match.group(2)), match.group(3)
    no_inversion = (
        "escnn's subgroups with improper elements are the cones Cnv, Cs and the products with "
        "{I, -I}; this group is neither"
    )
    if kind == "C" and suffix == "":
        return (False, False, n)
    if kind == "C" and suffix == "v":
        return ("cone", n)
    if kind == "C" and suffix == "h":
        if n % 2:
            raise _unsupported(name, f"C{n} x {{I, -I}} is S{2 * n}, not C{n}h; " + no_inversion)
        return (True, False, n)
    if kind == "S":
        if n % 4:  # S2k with k odd is Ck x {I, -I}
            return (True, False, n // 2)
        raise _unsupported(
            name, f"C{n // 2} x {{I, -I}} is C{n // 2}h, not {name}; " + no_inversion
        )
    if kind == "D" and suffix == "":
        return (False, True, n)
    if kind == "D" and suffix == "h":
        if n % 2:
            raise _unsupported(name, f"D{n} x {{I, -I}} is D{n}d, not D{n}h; " + no_inversion)
        return (True, True, n)
    if kind == "D" and suffix == "d":
        if n % 2 == 0:
            raise _unsupported(name, f"D{n} x {{I, -I}} is D{n}h, not D{n}d; " + no_inversion)
        return (True, True, n)
    raise _unsupported(name, "unknown name")  # pragma: no cover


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


def _o3_matrix(e) -> np.ndarray:
    """escnn's standard action of an element ``e`` of O(3): :math:`(f, q) \\mapsto (-1)^f R(q)`."""
    f, q = e.to("Q")
    return (-1.0) ** f * _quat_matrix(np.asarray(q, float))


def _directions(mats: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The axes of a finite subgroup of O(3), each with a signature that conjugation keeps.

    The axis of ``g`` is that of the rotation ``det(g) g`` (skipped when that is the identity,
    i.e. for ``I`` and ``-I``). Returns one ``(unit axis, signature)`` per axis up to sign; the
    signature is the sorted ``(det, trace)`` of the elements with that axis.
    """
    dirs: list[tuple[np.ndarray, list]] = []
    for g in mats:
        det = 1.0 if np.linalg.det(g) > 0 else -1.0
        h = det * g
        cos = (np.trace(h) - 1) / 2
        if cos > 1 - _TOL:
            continue
        s = (h + h.T) / 2 - cos * np.eye(3)  # (1 - cos) a a^T: robust for every angle
        a = s[int(np.argmax(np.linalg.norm(s, axis=0)))]
        a = a / np.linalg.norm(a)
        for b, sig in dirs:
            if abs(a @ b) > 1 - _TOL:
                sig.append((det, np.trace(g)))
                break
        else:
            dirs.append((a, [(det, np.trace(g))]))
    return [(a, np.array(sorted(sig))) for a, sig in dirs]


def _same_signature(s: np.ndarray, t: np.ndarray) -> bool:
    return s.shape == t.shape and bool(np.abs(s - t).max() < 1e-6)


def _perpendicular(a: np.ndarray) -> np.ndarray:
    return np.array(vec_perpendicular(a.tolist()))


def _frame_of(a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """Orthonormal rows ``(a1, a2 orthogonalised, a1 x a2)``."""
    u = a2 - (a2 @ a1) * a1
    u /= np.linalg.norm(u)
    return np.stack([a1, u, np.cross(a1, u)])


def _same_set(a: np.ndarray, b: np.ndarray) -> bool:
    fa, fb = a.reshape(len(a), -1), b.reshape(len(b), -1)
    return bool(np.abs(fa[:, None] - fb[None]).max(-1).min(1).max() < _TOL)


def _align(ours: np.ndarray, theirs: np.ndarray) -> np.ndarray | None:
    """A rotation ``Q`` with ``Q ours Q^T = theirs`` as sets (``None`` if there is none).

    Two non-parallel axes of ``theirs`` (the first with the rarest signature) are matched with
    each pair of axes of ``ours`` with the same signatures and angle, both signs; a group with a
    single axis is invariant under the rotations about it, so any perpendicular completes it.
    """
    d_o, d_t = _directions(ours), _directions(theirs)
    if not d_t:  # C1 or Ci
        return np.eye(3) if not d_o else None

    def rarity(entry):
        return sum(_same_signature(entry[1], s) for _, s in d_t)

    d_t = sorted(d_t, key=rarity)
    b1, sig1 = d_t[0]
    b2, sig2 = d_t[1] if len(d_t) > 1 else (_perpendicular(b1), None)
    target, cos_t = _frame_of(b1, b2), b1 @ b2
    for i, (a1, s1) in enumerate(d_o):
        if not _same_signature(s1, sig1):
            continue
        if sig2 is None:
            seconds = [_perpendicular(a1)]
        else:
            seconds = [a for j, (a, s) in enumerate(d_o) if j != i and _same_signature(s, sig2)]
        for a2 in seconds:
            for e1 in (1.0, -1.0):
                for e2 in (1.0, -1.0):
                    if abs(e1 * e2 * (a1 @ a2) - cos_t) > _TOL:
                        continue
                    q = target.T @ _frame_of(e1 * a1, e2 * a2)
                    if _same_set(q @ ours @ q.T, theirs):
                        return q
    return None


def _axis_frame(group) -> np.ndarray:
    """Rotation taking the axis of a continuous group to z and its reference direction to x.

    The reference direction (the axis of its half-turns, or the line its mirrors containing the
    axis share with the half-turns) is escnn's x axis; without one any perpendicular will do,
    the group being invariant under the rotations about its axis.
    """
    u = group.axis.numpy()
    p = None
    for h in group.coset_representatives.numpy():
        det = np.linalg.det(h)
        if det > 0 and (h @ u) @ u < 0:  # half-turn about p perpendicular to u
            p = np.linalg.eigh(h)[1][:, -1]  # eigenvalue +1
        elif det < 0 and (h @ u) @ u > 0:  # mirror containing u with normal n: p = n x u
            normal = np.linalg.eigh(h)[1][:, 0]  # eigenvalue -1
            p = np.cross(normal, u)
        if p is not None:
            break
    if p is None:
        p = _perpendicular(u)
    p = p - (p @ u) * u
    p = p / np.linalg.norm(p)
    return np.stack([p, np.cross(u, p), u])


def _axial_o3_element(o3, m: np.ndarray):
    """The O(3) element of a matrix (in escnn's frame) that maps the z axis to +-z."""
    det = 1.0 if np.linalg.det(m) > 0 else -1.0
    h = det * m
    half = math.atan2(h[1, 0], h[0, 0]) / 2
    c, s = math.cos(half), math.sin(half)
    if h[2, 2] > 0:  # rotation about z by 2 * half
        q = np.array([0.0, 0.0, s, c])
    else:  # half-turn about the axis at angle half in the xy-plane
        q = np.array([c, s, 0.0, 0.0])
    return o3.element((int(det < 0), q), "Q")


def _rotation_quaternion(r: np.ndarray) -> np.ndarray:
    """escnn's unit quaternion ``[x, y, z, w]`` of the rotation matrix ``r`` (the inverse of
    :func:`_quat_matrix`; from the largest diagonal combination, stable for every angle)."""
    t = np.trace(r)
    cands = [t, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = 0.5 * math.sqrt(max(1 + t, 0.0))
        q = np.array([(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w])
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = 0.5 * math.sqrt(max(1 + r[i, i] - r[j, j] - r[m, m], 0.0))
        v[j] = (r[j, i] + r[i, j]) / (4 * v[i])
        v[m] = (r[m, i] + r[i, m]) / (4 * v[i])
        w = (r[m, j] - r[j, m]) / (4 * v[i])
        q = np.array([v[0], v[1], v[2], w])
    return q / np.linalg.norm(q)


def _spatial(group, eg, maximum_frequency: int):
    sg_id = _subgroup_id(group.name)
    o3 = eg.o3_group(maximum_frequency)
    G, inclusion, restriction = o3.subgroup(sg_id)
    if group.name in ("SO(3)", "O(3)"):  # no axis: escnn's frame is ours

        def convert_spherical(m):
            det = 1.0 if np.linalg.det(m) > 0 else -1.0
            e = restriction(o3.element((int(det < 0), _rotation_quaternion(det * m)), "Q"))
            if e is None:  # pragma: no cover - __call__ checks membership first
                raise ValueError(f"matrix is not an element of {group.name}")
            return e

        return G, np.eye(3), convert_spherical, sg_id, inclusion
    if not group.is_finite:
        frame = _axis_frame(group)

        def convert_continuous(m):
            e = restriction(_axial_o3_element(o3, m))
            if e is None:  # pragma: no cover - __call__ checks membership first
                raise ValueError(f"matrix is not an element of {group.name}")
            return e

        return G, frame, convert_continuous, sg_id, inclusion
    escnn_elements = list(G.elements)
    theirs = np.stack([_o3_matrix(inclusion(e)) for e in escnn_elements])
    frame = _align(group.elements.numpy(), theirs)
    if frame is None:  # pragma: no cover - groups with the same name are conjugate
        raise RuntimeError(f"could not align {group.name} with escnn's {G.name} (internal error)")
    flat_t = theirs.reshape(len(theirs), -1)

    def convert(m):
        dist = np.abs(flat_t - m.reshape(1, -1)).max(-1)
        k = int(dist.argmin())
        if dist[k] > 1e-4:
            raise ValueError(f"matrix is not an element of {group.name}")
        return escnn_elements[k]

    return G, frame, convert, sg_id, inclusion


# ----------------------------------------------------------------------------- entry point


def to_escnn(group, maximum_frequency: int = 3):
    """The escnn group matching ``group`` and the map from its elements to escnn's.

    Args:
        group: a torchsym group (in any orientation): 2-D ``Cn``, ``Dn``, ``SO(2)``, ``O(2)``,
            or 3-D ``C1``, ``Ci``, ``Cs``, ``Cn``, ``Cnv``, ``Cnh`` (even ``n``), ``S2n`` (odd
            ``n``), ``Dn``, ``Dnh`` (even ``n``), ``Dnd`` (odd ``n``), ``O``, ``Oh``, ``I``,
            ``Ih``, ``Cinf``, ``Cinfv``, ``Cinfh``, ``Dinf``, ``Dinfh`` (see the module
            docstring for the escnn groups).
        maximum_frequency: passed to escnn's ``so2_group`` / ``o2_group`` (2-D) or
            ``o3_group`` (3-D); it matters for the continuous groups.

    Returns:
        ``(escnn_group, element_map)``: an ``escnn.group.Group`` and an :class:`EscnnElementMap`
        (``element_map[i]`` is the escnn element of ``group.elements[i]``).

    Raises:
        ImportError: escnn is not installed.
        NotImplementedError: a group escnn has no counterpart for (``T``, ``Td``, ``Th``,
            ``C3h``, ``S4``, ``D3h``, ``D2d``, ...); the message says why and lists the
            supported groups.
    """
    if not isinstance(group, Group):
        raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
    mf = maximum_frequency
    if isinstance(mf, bool) or not isinstance(mf, int) or mf < 1:
        raise ValueError(f"maximum_frequency must be an int >= 1, got {maximum_frequency!r}")
    if group.dim == 3:
        _subgroup_id(group.name)  # unsupported groups fail before escnn is imported
    eg = _import_escnn()
    sg_id = inclusion = None
    if group.dim == 2:
        G, frame, convert = _planar(group, eg, maximum_frequency)
    else:
        G, frame, convert, sg_id, inclusion = _spatial(group, eg, maximum_frequency)
    elements = None
    if group.is_finite:
        mats = group.elements.numpy()
        elements = [convert(frame @ m @ frame.T) for m in mats]
        if len({e for e in elements}) != len(elements):  # pragma: no cover - internal check
            raise RuntimeError(f"element map of {group.name} is not injective (internal error)")
    return G, EscnnElementMap(
        group, G, frame, convert, elements, subgroup_id=sg_id, inclusion=inclusion
    )
