"""Exact matrix groups in O(2) and O(3).

A :class:`Group` is either

* **finite**: an explicit ``(|G|, d, d)`` float64 tensor of orthogonal matrices, closed under
  products, with the identity as element 0; or
* **continuous**: every rotation about one axis :math:`u` (in 2-D: every rotation) times a finite
  set :math:`H` of coset representatives, each mapping :math:`u` to :math:`\\pm u`,

  .. math:: G = \\{ R_u(\\theta)\\, h \\;:\\; \\theta \\in [0, 2\\pi),\\ h \\in H \\}.

  Modulo the rotations about :math:`u` a coset is fixed by its determinant and by whether it fixes
  or reverses :math:`u`, so :math:`|H| \\le 4`. :meth:`Group.discretize` turns it into the finite
  subgroup :math:`\\{R_u(2\\pi k/n)\\, h\\}`.

Names (:attr:`Group.name`, computed from the elements, see :mod:`torchsym.groups.naming`):
2-D ``C1``, ``Cn``, ``Dn`` (``D1`` is one reflection), ``SO(2)``, ``O(2)``; 3-D Schoenflies
``C1``, ``Ci``, ``Cs``, ``Cn``, ``Cnv``, ``Cnh``, ``S2n``, ``Dn``, ``Dnh``, ``Dnd``, ``T``,
``Td``, ``Th``, ``O``, ``Oh``, ``I``, ``Ih``, and for continuous groups ``Cinf``, ``Cinfv``,
``Cinfh``, ``Dinf``, ``Dinfh``.

Example:
    >>> import math, torch
    >>> from torchsym.groups import Group
    >>> from torchsym.transforms import rotation_2d
    >>> Group.from_matrices(rotation_2d([math.pi / 2 + 3e-4], dtype=torch.float64))
    Group(name='C4', dim=2, order=4)
    >>> Group.o2().discretize(8).order
    16
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import torch

from torchsym._io import atomic_write_text
from torchsym.groups.closure import cayley_table, close, closure_indices, is_group, match
from torchsym.groups.matrices import (
    DTYPE,
    as_axis,
    as_matrices,
    check_atol,
    check_count,
    check_dim,
    check_orthogonal,
    clean,
    clean_value,
    orthonormalise,
    to_tensor,
)
from torchsym.groups.naming import continuous_name, element_orders, planar_name, schoenflies_name
from torchsym.transforms import describe_matrix, reflection_2d, rotation_2d, rotation_3d, vec_perpendicular
from torchsym.transforms import mat_det as _det
from torchsym.transforms import vec_cross as _cross
from torchsym.transforms import vec_dot as _dot

__all__ = ["ContinuousGroupError", "Group"]

_FORMAT = "torchsym.Group"
_VERSION = 1
_TYPE_ORDER = ((1, 1), (1, -1), (-1, 1), (-1, -1))


_MAX_LOAD_ORDER = 100_000  # a loaded group file may hold at most this many elements
_MAX_FILE_BYTES = 64 * 2**20  # ... in at most this many bytes (~ 100 000 3x3 elements as JSON)


class ContinuousGroupError(ValueError):
    """An operation needs the finite list of elements, but the group is continuous."""


# ----------------------------------------------------------------------------- continuous groups


def _frame(u: torch.Tensor) -> torch.Tensor:
    """A unit vector perpendicular to ``u``: its least-aligned coordinate axis projected onto the
    plane normal to ``u`` (x for z), the reference axis of a 3-D dihedral group."""
    uu = u.tolist()
    return torch.tensor(_cross(vec_perpendicular(uu), uu), dtype=DTYPE)


def _in_continuous(m: list, reps: list, axis: list | None, atol: float) -> bool:
    """:meth:`Group._contains_all` of a continuous group for one matrix, on nested lists: ``m``
    orthogonal and ``m h^T`` a rotation about ``axis`` (any rotation in 2-D) for a coset
    representative ``h``."""
    d = len(m)
    cols = list(zip(*m))
    if any(abs(_dot(cols[i], cols[j]) - (i == j)) > atol for i in range(d) for j in range(d)):
        return False
    for h in reps:
        r = [[_dot(row, hrow) for hrow in h] for row in m]  # m @ h.T
        if _det(r) <= 0:
            continue
        if axis is None:
            return True
        if max(abs(_dot(row, axis) - u) for row, u in zip(r, axis)) <= atol:
            return True
    return False


@functools.lru_cache(maxsize=32)
def _turns(dim: int, axis: tuple | None, n: int) -> torch.Tensor:
    """The rotations by ``2 pi k / n``, ``k < n``, about ``axis`` (3-D; any in 2-D), built once
    per (axis, n) (read-only: callers derive new tensors from it)."""
    angles = torch.arange(n, dtype=DTYPE) * (2 * math.pi / n)
    if dim == 2:
        return rotation_2d(angles, dtype=DTYPE)
    return rotation_3d(torch.tensor(axis, dtype=DTYPE), angles)


def _polyhedral_elements(n: int, full: bool) -> torch.Tensor:
    if n >= 60:
        g = Group.icosahedral(full=full)
    elif n >= 24:
        g = Group.octahedral(full=full)
    else:  # T: the half-turn about z and the third of a turn about (1, 1, 1); Th adds -I
        z = rotation_3d(torch.tensor([0.0, 0.0, 1.0], dtype=DTYPE), [math.pi])
        diag = rotation_3d(torch.tensor([1.0, 1.0, 1.0], dtype=DTYPE), [2 * math.pi / 3])
        g = Group.from_matrices(torch.cat([z, diag] + ([-torch.eye(3, dtype=DTYPE)[None]] if full else [])))
    return g._elements


def _polyhedral(n: int, full: bool) -> Group:
    """SO(3)'s (O(3)'s) finite stand-in with at most ``max(n, 12)`` rotations (built once)."""
    return Group._finite(_polyhedral_elements(n, full).clone())


# ----------------------------------------------------------------------------- Group


class Group:
    """An exact finite or continuous subgroup of O(2) or O(3), stored in float64 on the CPU.

    Build one with :meth:`from_matrices`, :meth:`cyclic`, :meth:`dihedral`, :meth:`trivial`,
    :meth:`octahedral`, :meth:`icosahedral`, :meth:`so2`, :meth:`o2`, :meth:`so3`, :meth:`o3`,
    :meth:`continuous` or :meth:`from_dict` / :meth:`load`.

    Example:
        >>> g = Group.dihedral(4)
        >>> g, g.order, g.name
        (Group(name='D4', dim=2, order=8), 8, 'D4')
        >>> bool((g.cayley_table()[0] == torch.arange(8)).all())
        True
    """

    def __init__(self, *args, **kwargs):
        raise TypeError(
            "build a Group with Group.from_matrices, Group.cyclic, Group.dihedral, Group.trivial, "
            "Group.so2, Group.o2, Group.so3, Group.o3, Group.continuous or Group.load"
        )

    # --------------------------------------------------------------- private constructors

    @classmethod
    def _finite(cls, elements: torch.Tensor) -> Group:
        g = object.__new__(cls)
        g._dim = int(elements.shape[-1])
        g._elements = clean(elements.to(DTYPE))
        g._axis = None
        g._types = None
        g._reps = None
        g._sphere = None
        g._cache = {}
        return g

    @classmethod
    def _spherical(cls, full: bool) -> Group:
        """SO(3) (every rotation) or, with ``full``, O(3) (every orthogonal 3 x 3 matrix)."""
        g = object.__new__(cls)
        g._dim = 3
        g._elements = None
        g._axis = None
        g._types = None
        g._sphere = "O(3)" if full else "SO(3)"
        eye = torch.eye(3, dtype=DTYPE)
        g._reps = torch.stack([eye, -eye]) if full else eye[None]
        g._cache = {}
        return g

    @classmethod
    def _continuous(cls, dim: int, axis: torch.Tensor | None, types: frozenset, ref) -> Group:
        """``ref``: in 2-D the mirror line angle, in 3-D a unit vector perpendicular to ``axis``
        (a tensor or a list of floats)."""
        if isinstance(ref, torch.Tensor):
            ref = ref.tolist()
        g = object.__new__(cls)
        g._dim = dim
        g._elements = None
        g._axis = axis
        g._types = frozenset(types)
        g._sphere = None
        reps = []
        eye = [[float(i == j) for j in range(dim)] for i in range(dim)]
        for t in _TYPE_ORDER:
            if t not in g._types:
                continue
            if t == (1, 1):
                reps.append(eye)
            elif dim == 2:  # the mirror line at angle ref
                c, s = math.cos(2 * ref), math.sin(2 * ref)
                reps.append([[c, s], [s, -c]])
            elif t == (1, -1):  # the half-turn about ref: 2 ref ref^T - I
                reps.append([[2 * a * b - e for b, e in zip(ref, row)] for a, row in zip(ref, eye)])
            else:  # mirrors: across the plane of the axis and ref, or normal to the axis
                n = _cross(axis.tolist(), ref) if t == (-1, 1) else axis.tolist()
                norm2 = _dot(n, n)
                reps.append([[e - 2 * a * b / norm2 for b, e in zip(n, row)] for a, row in zip(n, eye)])
        g._reps = torch.tensor([[[clean_value(x) for x in row] for row in rep] for rep in reps], dtype=DTYPE)
        g._cache = {}
        return g

    # --------------------------------------------------------------- public constructors

    @classmethod
    def from_matrices(
        cls,
        mats,
        *,
        dim: int | None = None,
        atol: float = 1e-3,
        max_order: int = 24,
        max_size: int = 1000,
    ) -> Group:
        """The finite group generated by approximately orthogonal matrices.

        Each matrix is re-orthonormalised (polar factor), decomposed into (kind, axis, angle),
        and rebuilt exactly after snapping the angle to the nearest :math:`2\\pi k/n`
        (smallest ``n <= max_order``) and, in 3-D, the axis to a coordinate, face-diagonal,
        body-diagonal, icosahedral or in-plane multiple-of-:math:`\\pi/12` axis, each when within
        ``atol``. The snapped matrices are then closed under products (elements closer than 1e-6
        are merged). If snapping the axes prevents an exact closure (e.g. only some axes of a
        group in a generic orientation were near a snapping target), the closure is retried with
        the axes as given. Noisy matrices in a generic orientation cannot be snapped and make
        the closure fail.

        Args:
            mats: ``(K, d, d)`` tensor, array or list of matrices (one ``(d, d)`` matrix is
                accepted), ``d`` in {2, 3}. May be empty when ``dim`` is given.
            dim: required when ``mats`` is empty; otherwise checked against ``d``.
            atol: tolerance of the orthogonality check and of the snapping.
            max_order: largest rotation order that angles snap to.
            max_size: the closure fails with ``ValueError`` beyond this many elements.

        Returns:
            A finite group whose elements are the identity, then the distinct snapped inputs in
            their order, then the other products.
        """
        atol = check_atol(atol)
        max_order = check_count(max_order, "max_order")
        max_size = check_count(max_size, "max_size")
        if dim is not None:
            dim = check_dim(dim)
        m = as_matrices(mats, "mats", dim)
        check_orthogonal(m, "mats", atol)
        return cls._finite(close(orthonormalise(m), atol, max_order, max_size))

    @classmethod
    def trivial(cls, dim: int) -> Group:
        """The group ``{I}`` in dimension ``dim``."""
        dim = check_dim(dim)
        return cls._finite(torch.eye(dim, dtype=DTYPE)[None])

    @classmethod
    def cyclic(cls, n: int, dim: int = 2, axis=None) -> Group:
        """``Cn``: the rotations by :math:`2\\pi k/n`, about ``axis`` in 3-D (default z)."""
        n, dim = check_count(n, "n"), check_dim(dim)
        angles = torch.arange(n, dtype=DTYPE) * (2 * math.pi / n)
        if dim == 2:
            if axis is not None:
                raise ValueError(f"axis is only used in 3-D, got axis={axis!r} with dim=2")
            return cls._finite(rotation_2d(angles, dtype=DTYPE))
        return cls._finite(rotation_3d(as_axis(axis), angles))

    @classmethod
    def dihedral(cls, n: int, dim: int = 2, axis=None) -> Group:
        """``Dn`` of order ``2n``.

        2-D: the rotations by :math:`2\\pi k/n`, then the reflections across the lines at angles
        :math:`\\pi k/n` (``D1`` = ``{I, (x, y) -> (x, -y)}``). 3-D: the rotations about ``axis``
        (default z), then the half-turns about the perpendicular axes at angles :math:`\\pi k/n`
        from a reference axis (x for the z axis).
        """
        n, dim = check_count(n, "n"), check_dim(dim)
        k = torch.arange(n, dtype=DTYPE)
        if dim == 2:
            if axis is not None:
                raise ValueError(f"axis is only used in 3-D, got axis={axis!r} with dim=2")
            return cls._finite(
                torch.cat(
                    [
                        rotation_2d(2 * math.pi * k / n, dtype=DTYPE),
                        reflection_2d(math.pi * k / n, dtype=DTYPE),
                    ]
                )
            )
        u = as_axis(axis)
        rots = rotation_3d(u, 2 * math.pi * k / n)
        flips = rotation_3d(u, math.pi * k / n) @ _frame(u)
        return cls._finite(
            torch.cat([rots, rotation_3d(flips, torch.full((n,), math.pi, dtype=DTYPE))])
        )

    @classmethod
    def octahedral(cls, *, full: bool = True) -> Group:
        """The cube's symmetry group: ``Oh`` (48 elements) or, with ``full=False``, its rotations ``O`` (24).

        Generated by the quarter turn about z, the third of a turn about (1, 1, 1) and (for Oh) -I.
        """
        z = rotation_3d(torch.tensor([0.0, 0.0, 1.0], dtype=DTYPE), [math.pi / 2])
        diag = rotation_3d(torch.tensor([1.0, 1.0, 1.0], dtype=DTYPE), [2 * math.pi / 3])
        gens = [z, diag] + ([-torch.eye(3, dtype=DTYPE)[None]] if full else [])
        return cls.from_matrices(torch.cat(gens))

    @classmethod
    def so2(cls) -> Group:
        """All planar rotations."""
        return cls._continuous(2, None, frozenset({(1, 1)}), 0.0)

    @classmethod
    def o2(cls) -> Group:
        """All planar rotations and reflections (the reference mirror is the x-axis)."""
        return cls._continuous(2, None, frozenset({(1, 1), (-1, 1)}), 0.0)

    @classmethod
    def so3(cls) -> Group:
        """Every rotation of space (more than one continuous axis: a ball's rotations)."""
        return cls._spherical(False)

    @classmethod
    def o3(cls) -> Group:
        """Every rotation and reflection of space (a solid ball, a spherical shell)."""
        return cls._spherical(True)

    @classmethod
    def icosahedral(cls, *, full: bool = True) -> Group:
        """The icosahedron's symmetry group: ``Ih`` (120 elements) or, with ``full=False``, its
        rotations ``I`` (60); three 2-fold axes along the coordinate axes.

        Generated by the half-turn about z and the fifth of a turn about (0, 1, phi), phi the
        golden ratio (a vertex of the icosahedron with vertices the cyclic permutations of
        (0, +-1, +-phi)), and (for Ih) -I.
        """
        phi = (1 + 5**0.5) / 2
        half = rotation_3d(torch.tensor([0.0, 0.0, 1.0], dtype=DTYPE), [math.pi])
        fifth = rotation_3d(torch.tensor([0.0, 1.0, phi], dtype=DTYPE), [2 * math.pi / 5])
        gens = [half, fifth] + ([-torch.eye(3, dtype=DTYPE)[None]] if full else [])
        return cls.from_matrices(torch.cat(gens), max_order=5, max_size=200)

    @classmethod
    def continuous(cls, axis=None, extra=None, dim: int = 3, *, atol: float = 1e-3) -> Group:
        """All rotations about ``axis`` times the finite set generated by ``extra``.

        Args:
            axis: 3-vector (default z); ignored in 2-D.
            extra: ``(K, d, d)`` orthogonal matrices, each mapping ``axis`` to ``+-axis``.
                Only their coset matters (whether they fix or reverse the axis and their
                determinant); the first one that fixes an in-plane direction (a half-turn about a
                perpendicular axis, a mirror containing the axis, a 2-D reflection) sets the
                orientation that :meth:`discretize` keeps.
            dim: 2 or 3.
            atol: tolerance of the orthogonality and axis checks.
        """
        dim, atol = check_dim(dim), check_atol(atol)
        u = as_axis(axis) if dim == 3 else None
        ext = as_matrices([] if extra is None else extra, "extra", dim)
        if check_orthogonal(ext, "extra", atol) > 1e-12:  # (orthogonal to rounding: no polar factor)
            ext = orthonormalise(ext)
        # plain floats from here: a few 3 x 3 products per element cost less than tensor calls
        uu = None if u is None else u.tolist()
        types = {(1, 1)}
        ref = None
        for i, h in enumerate(ext.tolist()):
            det = 1 if _det(h) > 0 else -1
            if dim == 2:
                types.add((det, 1))
                if det < 0 and ref is None:
                    ref = describe_matrix(ext[i])["angle"]
                continue
            hu = [_dot(row, uu) for row in h]
            s = 1 if _dot(hu, uu) > 0 else -1
            if max(abs(x - s * y) for x, y in zip(hu, uu)) > atol:
                raise ValueError(
                    f"extra[{i}] does not map the axis {[round(x, 6) for x in uu]} to +-axis: "
                    f"it maps it to {[round(x, 6) for x in hu]}"
                )
            types.add((det, s))
            if ref is None and (det, s) in ((1, -1), (-1, 1)):
                a = describe_matrix(ext[i] if det > 0 else -ext[i])["axis"]
                along = _dot(a, uu)
                a = [x - along * y for x, y in zip(a, uu)]
                norm = math.sqrt(_dot(a, a))
                if norm > 1e-9:
                    a = [x / norm for x in a]
                    ref = a if det > 0 else _cross(a, uu)
        while True:
            closed = types | {(a[0] * b[0], a[1] * b[1]) for a in types for b in types}
            if closed == types:
                break
            types = closed
        if ref is None:
            ref = 0.0 if dim == 2 else _frame(u).tolist()
        return cls._continuous(dim, u, frozenset(types), ref)

    # --------------------------------------------------------------- basic properties

    @property
    def dim(self) -> int:
        """2 or 3."""
        return self._dim

    @property
    def is_finite(self) -> bool:
        return self._elements is not None

    @property
    def order(self) -> int | float:
        """``|G|``, or ``math.inf`` for a continuous group."""
        return int(self._elements.shape[0]) if self.is_finite else math.inf

    @property
    def axis(self) -> torch.Tensor | None:
        """The rotation axis of a 3-D continuous group (unit 3-vector), else ``None``."""
        return None if self._axis is None else self._axis.clone()

    @property
    def name(self) -> str:
        """Schoenflies name in 3-D, ``Cn`` / ``Dn`` / ``SO(2)`` / ``O(2)`` in 2-D."""
        if "name" not in self._cache:
            if self._sphere is not None:
                self._cache["name"] = self._sphere
            elif not self.is_finite:
                self._cache["name"] = continuous_name(self._dim, self._types)
            elif self._dim == 2:
                self._cache["name"] = planar_name(self._elements)
            else:
                self._cache["name"] = schoenflies_name(self._elements)
        return self._cache["name"]

    def _memo(self, key: str, compute):
        """``compute()``, once per group: the group is immutable, so derived tables are kept."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def _require_finite(self, what: str) -> torch.Tensor:
        if not self.is_finite:
            raise ContinuousGroupError(
                f"{self.name} is continuous: {what} needs a finite group; "
                f"use group.discretize(n) for a finite subgroup"
            )
        return self._elements

    @property
    def elements(self) -> torch.Tensor:
        """``(|G|, d, d)`` float64, identity first (a copy). Finite groups only."""
        return self._require_finite("elements").clone()

    @property
    def coset_representatives(self) -> torch.Tensor:
        """Continuous: ``(|H|, d, d)`` coset representatives (identity first). Finite: the elements."""
        return self._reps.clone() if not self.is_finite else self._elements.clone()

    @property
    def identity_index(self) -> int:
        return 0

    def __len__(self) -> int:
        if not self.is_finite:
            raise TypeError(f"{self.name} is continuous and has no len(); use group.discretize(n)")
        return self.order

    # --------------------------------------------------------------- structure

    def cayley_table(self) -> torch.Tensor:
        """``(|G|, |G|)`` long: ``table[i, j]`` is the index of ``elements[i] @ elements[j]``."""
        elements = self._require_finite("cayley_table()")
        return self._memo("table", lambda: cayley_table(elements)).clone()

    @property
    def inverses(self) -> torch.Tensor:
        """``(|G|,)`` long: index of the inverse of each element."""
        elements = self._require_finite("inverses")
        return self._memo("inverses", lambda: match(elements.transpose(1, 2), elements)[0]).clone()

    @property
    def element_orders(self) -> torch.Tensor:
        """``(|G|,)`` long: the order of each element."""
        elements = self._require_finite("element_orders")
        return self._memo("orders", lambda: element_orders(elements)).clone()

    @property
    def generators(self) -> torch.Tensor:
        """A small generating set, ``(k, d, d)``.

        Finite groups: greedy over the elements sorted by decreasing order, keeping an element
        when it enlarges the generated subgroup (the trivial group gives ``(0, d, d)``).
        Continuous groups: the non-identity coset representatives; together with
        :attr:`lie_algebra` (the rotations about the axis) they generate the group.
        """
        if not self.is_finite:
            return self._reps[1:].clone()
        if "generators" not in self._cache:
            table = self.cayley_table()
            candidates = torch.argsort(-self.element_orders, stable=True).tolist()
            member = torch.zeros(self.order, dtype=torch.bool)
            member[0] = True
            gens: list[int] = []
            for c in candidates:
                if bool(member.all()):
                    break
                if not member[c]:
                    gens.append(c)
                    member = closure_indices(table, gens)
            self._cache["generators"] = self._elements[torch.tensor(gens, dtype=torch.long)]
        return self._cache["generators"].clone()

    @property
    def lie_algebra(self) -> torch.Tensor:
        """``(m, d, d)`` skew generators of the continuous part (``m = 0`` for finite groups)."""
        d = self._dim
        if self.is_finite:
            return torch.zeros(0, d, d, dtype=DTYPE)
        if d == 2:
            return torch.tensor([[[0.0, -1.0], [1.0, 0.0]]], dtype=DTYPE)
        if self._sphere is not None:  # rotations about x, y and z
            basis = torch.zeros(3, 3, 3, dtype=DTYPE)
            for i, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
                basis[i, b, a], basis[i, a, b] = 1.0, -1.0
            return basis
        u = self._axis
        k = torch.zeros(3, 3, dtype=DTYPE)
        k[0, 1], k[0, 2], k[1, 2] = -u[2], u[1], -u[0]
        return (k - k.T)[None]

    def _as_query(self, matrix, name: str = "matrix") -> torch.Tensor:
        m = to_tensor(matrix, name)
        if m.shape != (self._dim, self._dim):
            raise ValueError(
                f"{name} must have shape ({self._dim}, {self._dim}), got {tuple(m.shape)}"
            )
        if not bool(torch.isfinite(m).all()):
            raise ValueError(f"{name} has non-finite entries")
        return m

    def contains(self, matrix, atol: float = 1e-4) -> bool:
        """Whether ``matrix`` is an element, up to ``atol`` (max absolute entry difference)."""
        atol = check_atol(atol)
        m = self._as_query(matrix)
        if not self.is_finite:  # one small matrix: plain floats cost a tenth of a dozen tensor ops
            return _in_continuous(m.to(DTYPE).tolist(), self._reps_rows(), self._axis_row(), atol)
        return bool(self._contains_all(m[None], atol)[0])

    def _reps_rows(self) -> list:
        return self._memo("reps_rows", self._reps.tolist)

    def _axis_row(self) -> list | None:
        return None if self._axis is None else self._axis.tolist()

    def _contains_all(self, matrices: torch.Tensor, atol: float) -> torch.Tensor:
        """:meth:`contains` for a ``(K, d, d)`` batch at once, ``(K,)`` bool (internal: no checks)."""
        m = matrices.to(DTYPE)
        if self.is_finite:
            return match(m, self._elements)[1] <= atol
        eye = torch.eye(self._dim, dtype=DTYPE)
        ok = (m.transpose(1, 2) @ m - eye).abs().amax((1, 2)) <= atol
        found = torch.zeros(m.shape[0], dtype=torch.bool)
        for h in self._reps:
            r = m @ h.T
            hit = torch.linalg.det(r) > 0
            if self._axis is not None:
                hit &= (r @ self._axis - self._axis).abs().amax(1) <= atol
            found |= hit
        return ok & found

    def index_of(self, matrix, atol: float = 1e-4) -> int:
        """Index of ``matrix`` in :attr:`elements`; ``ValueError`` if it is not an element."""
        atol = check_atol(atol)
        elements = self._require_finite("index_of()")
        m = self._as_query(matrix)
        idx, dist = match(m[None], elements)
        if float(dist[0]) > atol:
            raise ValueError(
                f"matrix is not an element of {self.name}: nearest element {int(idx[0])} differs by "
                f"{float(dist[0]):.3g} > atol={atol:g}"
            )
        return int(idx[0])

    def describe(self) -> list[dict]:
        """One dict per element: ``describe_matrix`` (kind, axis, angle) plus its ``order``."""
        elements = self._require_finite("describe()")
        orders = self.element_orders.tolist()
        return [dict(describe_matrix(g), order=o) for g, o in zip(elements, orders)]

    def discretize(self, n: int) -> Group:
        """Finite subgroup :math:`\\{R(2\\pi k/n)\\, h\\}`: SO(2) -> Cn, O(2) -> Dn, Cinfv -> Cnv,
        Cinfh -> Cnh, Dinf -> Dn, Dinfh -> Dnh. SO(3) and O(3), which have no single axis, go to the
        largest of the polyhedral groups with at most ``max(n, 12)`` rotations: ``T``/``Th`` (12),
        ``O``/``Oh`` (24), ``I``/``Ih`` (60) in their standard orientations. A finite group returns
        itself."""
        n = check_count(n, "n")
        if self.is_finite:
            return self
        if self._sphere is not None:
            return _polyhedral(n, full=self._sphere == "O(3)")
        return Group._finite(self._coset_elements(n))

    def _lacking(self, known: Group | None, n: int) -> torch.Tensor:
        """The elements of this group (of ``discretize(n)`` if continuous) that ``known``, a
        subgroup built so far, does not hold: of a continuous group over a continuous one about
        the same axis, only the new cosets' elements are built; otherwise tested one by one."""
        if (not self.is_finite and known is not None and not known.is_finite and self._sphere is None
                and known._sphere is None and self._same_axis(known)):
            return self._coset_elements(n, without=known)
        els = self._elements if self.is_finite else self.discretize(n)._elements
        return els if known is None else els[~known._contains_all(els, atol=1e-6)]

    def _coset_elements(self, n: int, without: Group | None = None) -> torch.Tensor:
        """:meth:`discretize`'s elements, less the cosets that ``without`` (a continuous group
        about the same axis) holds already: only those of this group's coset types it lacks."""
        skip = () if without is None else without._types
        reps = [h for t, h in zip((t for t in _TYPE_ORDER if t in self._types), self._reps) if t not in skip]
        rots = _turns(self._dim, None if self._axis is None else tuple(self._axis.tolist()), n)
        if not reps:
            return rots[:0]
        return torch.cat([rots @ h for h in reps])

    def is_subgroup_of(self, other: Group) -> bool:
        """Whether every element of ``self`` lies in ``other``."""
        if not isinstance(other, Group):
            raise TypeError(f"other must be a Group, got {type(other).__name__}")
        if self._dim != other._dim:
            return False
        if other._sphere is not None:  # every orthogonal matrix, or every rotation
            if other._sphere == "O(3)":
                return True
            if self._sphere is not None:
                return self._sphere == "SO(3)"
            dets = self._elements if self.is_finite else self._reps
            return bool((torch.linalg.det(dets) > 0).all())
        if self._sphere is not None:
            return False
        if not self.is_finite:
            if other.is_finite:
                return False
            return self._types <= other._types and self._same_axis(other)
        if other.is_finite:
            if self.order > other.order or other.order % self.order:
                return False
            _, dist = match(self._elements, other._elements)
            return bool((dist <= 1e-6).all())
        return all(other.contains(g, atol=1e-6) for g in self._elements)

    def _same_axis(self, other: Group) -> bool:
        if self._dim == 2:
            return True
        return abs(float(self._axis @ other._axis)) > 1 - 1e-9

    # --------------------------------------------------------------- comparison, repr

    def __eq__(self, other) -> bool:
        if not isinstance(other, Group):
            return NotImplemented
        if self._dim != other._dim or self.is_finite != other.is_finite:
            return False
        if self._sphere is not None or other._sphere is not None:
            return self._sphere == other._sphere
        if not self.is_finite:
            return self._types == other._types and self._same_axis(other)
        if self.order != other.order:
            return False
        _, dist = match(self._elements, other._elements)
        return bool((dist <= 1e-6).all())

    def __hash__(self) -> int:
        return hash((self._dim, self.is_finite, self.name, self.order))

    def __repr__(self) -> str:
        order = self.order if self.is_finite else "inf"
        return f"Group(name={self.name!r}, dim={self._dim}, order={order})"

    # --------------------------------------------------------------- serialisation

    def to_dict(self) -> dict:
        """JSON-friendly description (lists of floats)."""
        out = {
            "format": _FORMAT,
            "version": _VERSION,
            "dim": self._dim,
            "finite": self.is_finite,
            "name": self.name,
        }
        if self.is_finite:
            out["elements"] = self._elements.tolist()
        elif self._sphere is not None:
            out["sphere"] = self._sphere  # no axis: every rotation (and reflection) of space
            out["axis"] = None
            out["representatives"] = self._reps.tolist()
        else:
            out["axis"] = None if self._axis is None else self._axis.tolist()
            out["representatives"] = self._reps.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Group:
        """Inverse of :meth:`to_dict`; ``ValueError`` on missing keys, wrong types, or elements
        that are not orthogonal or not a group."""
        if not isinstance(data, dict):
            raise ValueError(f"group data must be a dict, got {type(data).__name__}")  # noqa: TRY004
        if data.get("format") != _FORMAT:
            raise ValueError(f"group data must have format={_FORMAT!r}, got {data.get('format')!r}")
        if data.get("version") != _VERSION:
            raise ValueError(
                f"unsupported group data version {data.get('version')!r} (expected {_VERSION})"
            )
        dim = check_dim(data.get("dim"), "dim")
        finite = data.get("finite")
        if not isinstance(finite, bool):
            raise ValueError(f"'finite' must be true or false, got {finite!r}")  # noqa: TRY004
        if finite:
            if "elements" not in data:
                raise ValueError("group data has finite=true but no 'elements'")
            try:
                elements = as_matrices(data["elements"], "elements", dim)
            except TypeError as exc:
                raise ValueError(str(exc)) from None
            if elements.shape[0] == 0:
                raise ValueError("elements is empty: a group has at least the identity")
            check_orthogonal(elements, "elements", 1e-6)
            if float((elements[0] - torch.eye(dim, dtype=DTYPE)).abs().max()) > 1e-6:
                raise ValueError("elements[0] must be the identity")
            if elements.shape[0] > _MAX_LOAD_ORDER:
                raise ValueError(f"elements: {elements.shape[0]} matrices, more than {_MAX_LOAD_ORDER}")
            if not is_group(elements):
                raise ValueError(
                    f"elements do not form a group: {elements.shape[0]} matrices, duplicates or "
                    f"products outside the set"
                )
            return cls._finite(elements)
        if "sphere" in data:
            if dim != 3 or data["sphere"] not in ("SO(3)", "O(3)"):
                raise ValueError(f"'sphere' must be 'SO(3)' or 'O(3)' in 3-D, got {data['sphere']!r} (dim {dim})")
            return cls._spherical(data["sphere"] == "O(3)")
        if "representatives" not in data:
            raise ValueError("group data has finite=false but no 'representatives'")
        axis = data.get("axis")
        if dim == 3 and axis is None:
            raise ValueError("group data of a 3-D continuous group has no 'axis'")
        reps = as_matrices(data["representatives"], "representatives", dim)
        return cls.continuous(axis, extra=reps, dim=dim, atol=1e-6)

    def save(self, path) -> None:
        """Write :meth:`to_dict` as JSON, atomically (temporary file + ``os.replace``)."""
        atomic_write_text(path, json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path) -> Group:
        """Read a group written by :meth:`save`; ``ValueError`` naming ``path`` if it is corrupt."""
        path = Path(path)
        if path.stat().st_size > _MAX_FILE_BYTES:
            raise ValueError(f"{path} is not a valid group file: larger than {_MAX_FILE_BYTES} bytes")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise ValueError(
                f"{path} is not a valid group file (corrupt or truncated JSON: {type(exc).__name__})"
            ) from None
        try:
            return cls.from_dict(data)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{path} is not a valid group file: {exc}") from None
