"""The state map of a world isometry, read off a MuJoCo model's kinematic tree.

An isometry :math:`G` of the world (about a point :math:`c`) is a symmetry of a MuJoCo model
when the mirrored (or turned) robot is the robot again: every body has an image body with the
same mass, inertia and collision geometry, placed where :math:`G` puts it, and every joint an
image joint on the image body. The state map follows from the correspondence: a hinge or slide
joint goes to its image joint with a sign, and the joints that attach the tree to the world
(a free joint, or slides with at most one hinge) *absorb* :math:`G`: their coordinates move by
the isometry itself (the Reacher's shoulder turns by the rotation's angle; a swimmer's root
slides are mirrored).

The tree is matched from the world down (:func:`state_map`). Each body pair carries the local
map :math:`h` that takes the body's own frame to its image's; a child's map is the parent's
expressed in the children's frames, so no search is needed below the root. At a root joint that
absorbs part of :math:`G` the rest, a symmetry of the subtree in its own frame, is looked for
among the signed permutation matrices of that frame (models are built along their local axes),
nearest to :math:`G` first.

Geometry is compared with a relative tolerance (``rtol``, of the model's extent for lengths):
loose on purpose, since it only prunes; the simulator decides exact or approximate
(:func:`torchsym.verify`). InvertedPendulum's pole, tilted by 1.7 mrad, passes here and comes
out approximate there.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["StateMap", "NoStateMap", "state_map", "signed_permutations"]

_FREE, _BALL, _SLIDE, _HINGE = 0, 1, 2, 3
_PLANE, _SPHERE = 0, 2


class NoStateMap(Exception):
    """The model has no image under the isometry; ``str()`` says which part and why."""


@dataclass
class StateMap:
    """An affine map of a MuJoCo state ``(qpos, qvel)`` and the matching map of the controls.

    ``qpos' = qpos_matrix @ qpos + qpos_offset``, ``qvel' = qvel_matrix @ qvel``,
    ``ctrl' = ctrl_matrix @ ctrl``; ``pairs`` names each joint's image (``"hip_1 -> hip_4 (-)"``),
    ``mismatch`` is the largest geometric deviation met (relative), a hint of how far from exact
    the symmetry of the model is.
    """

    qpos_matrix: np.ndarray
    qpos_offset: np.ndarray
    qvel_matrix: np.ndarray
    ctrl_matrix: np.ndarray
    pairs: list[str] = field(default_factory=list)
    mismatch: float = 0.0

    @property
    def state_matrix(self) -> np.ndarray:
        nq, nv = len(self.qpos_offset), self.qvel_matrix.shape[0]
        out = np.zeros((nq + nv, nq + nv))
        out[:nq, :nq], out[nq:, nq:] = self.qpos_matrix, self.qvel_matrix
        return out

    @property
    def state_offset(self) -> np.ndarray:
        return np.concatenate([self.qpos_offset, np.zeros(self.qvel_matrix.shape[0])])

    @property
    def is_identity(self) -> bool:
        n = self.state_matrix.shape[0]
        return bool(np.allclose(self.state_matrix, np.eye(n), atol=1e-9)
                    and np.allclose(self.state_offset, 0, atol=1e-9))


def signed_permutations(dim: int) -> np.ndarray:
    """All ``2^d d!`` signed permutation matrices of size ``dim``, ``(K, d, d)``."""
    out = []
    for perm in itertools.permutations(range(dim)):
        for signs in itertools.product((1.0, -1.0), repeat=dim):
            m = np.zeros((dim, dim))
            m[np.arange(dim), perm] = signs
            out.append(m)
    return np.stack(out)


_LOCAL = signed_permutations(3)


def _quat_to_mat(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _mat_to_quat(r: np.ndarray) -> np.ndarray:
    """A unit quaternion (w, x, y, z) of the rotation ``r`` (Shepperd's branch choice)."""
    t = np.trace(r)
    cands = [t, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = np.sqrt(1 + t) / 2
        q = [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)]
    else:
        i, j, l = (k - 1), k % 3, (k + 1) % 3
        s = np.sqrt(1 + r[i, i] - r[j, j] - r[l, l]) * 2
        v = [0.0, 0.0, 0.0]
        v[i] = s / 4
        v[j] = (r[j, i] + r[i, j]) / s
        v[l] = (r[l, i] + r[i, l]) / s
        q = [(r[l, j] - r[j, l]) / s, *v]
    return np.asarray(q) / np.linalg.norm(q)


def _left(q) -> np.ndarray:
    """``L(q)`` with ``q * p = L(q) p`` (Hamilton product)."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _right(q) -> np.ndarray:
    """``R(q)`` with ``p * q = R(q) p``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def _proper(m: np.ndarray) -> np.ndarray:
    """``m`` or ``-m``, whichever is a rotation (in 3-D, ``-m`` flips the determinant)."""
    return m if np.linalg.det(m) > 0 else -m


def _rotation_angle(m: np.ndarray, axis: np.ndarray) -> float:
    """The angle of the rotation ``m`` about ``axis`` (``m axis = axis`` assumed)."""
    u = np.cross(axis, [1.0, 0, 0])
    if np.linalg.norm(u) < 0.5:
        u = np.cross(axis, [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = m @ u
    return float(np.arctan2(np.dot(np.cross(u, v), axis), np.dot(u, v)))


class _Tree:
    """The parts of a compiled ``mujoco.MjModel`` the matching reads, per body."""

    def __init__(self, model, rtol: float):
        m = self.m = model
        self.rtol = rtol
        self.tol = rtol * max(float(m.stat.extent), 1e-9)
        self.children = {b: [] for b in range(m.nbody)}
        for b in range(1, m.nbody):
            self.children[int(m.body_parentid[b])].append(b)
        self.joints = {b: [] for b in range(m.nbody)}
        for j in range(m.njnt):
            self.joints[int(m.jnt_bodyid[j])].append(j)
        self.geoms = {b: [] for b in range(m.nbody)}
        for g in range(m.ngeom):
            if m.geom_contype[g] or m.geom_conaffinity[g]:  # visual-only geoms do not act
                self.geoms[int(m.geom_bodyid[g])].append(g)
        # bodies welded to the world (no joint on the way up) never move: their mass is moot
        self.static = [True] * m.nbody
        for b in range(1, m.nbody):
            self.static[b] = self.static[int(m.body_parentid[b])] and not self.joints[b]
        self.mismatch = 0.0
        self.mocap = ""

    def name(self, kind: str, i: int) -> str:
        return getattr(self.m, kind)(i).name or f"{kind} {i}"

    def close(self, a, b, tol: float) -> bool:
        d = float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)), initial=0.0))
        if d <= tol:
            self.mismatch = max(self.mismatch, d / max(tol, 1e-300) * self.rtol)
            return True
        return False

    def inertia(self, b: int) -> np.ndarray:
        r = _quat_to_mat(self.m.body_iquat[b])
        return r @ np.diag(self.m.body_inertia[b]) @ r.T

    # ----------------------------------------------------------------- one body and its subtree

    def body_matches(self, b: int, b2: int, h: np.ndarray) -> str | None:
        """Why body ``b`` under the local map ``h`` is not body ``b2`` (``None``: it is)."""
        m = self.m
        if self.static[b] != self.static[b2]:
            return "one of the two is welded to the world"
        if self.static[b]:
            return self._geoms_match(b, b2, h)
        scale = max(m.body_mass[b], m.body_mass[b2], 1e-12)
        if not self.close(m.body_mass[b] / scale, m.body_mass[b2] / scale, self.rtol):
            return f"mass {m.body_mass[b]:.4g} vs {m.body_mass[b2]:.4g}"
        if not self.close(h @ m.body_ipos[b], m.body_ipos[b2], self.tol):
            return "centre of mass"
        i1, i2 = h @ self.inertia(b) @ h.T, self.inertia(b2)
        if not self.close(i1, i2, self.rtol * max(np.abs(i2).max(), 1e-12)):
            return "inertia"
        return self._geoms_match(b, b2, h)

    def _geoms_match(self, b: int, b2: int, h: np.ndarray) -> str | None:
        left = list(self.geoms[b2])
        for g in self.geoms[b]:
            hit = next((g2 for g2 in left if self._geom_matches(g, g2, h)), None)
            if hit is None:
                return f"geom {self.name('geom', g)!r} has no image"
            left.remove(hit)
        if left:
            return f"geom {self.name('geom', left[0])!r} is no image"
        return None

    def _geom_matches(self, g: int, g2: int, h: np.ndarray, place=None) -> bool:
        """Whether geom ``g`` under ``h`` is geom ``g2``; ``place`` maps its position (default
        ``h @ p``; the world's frame is the one shifted by the origin)."""
        m = self.m
        if m.geom_type[g] != m.geom_type[g2]:
            return False
        pos = (h @ m.geom_pos[g]) if place is None else place(m.geom_pos[g])
        r1, r2 = h @ _quat_to_mat(m.geom_quat[g]), _quat_to_mat(m.geom_quat[g2])
        if m.geom_type[g] == _PLANE:  # a plane is its normal and its offset along it (its size is visual)
            n2 = r2[:, 2]
            return (self.close(np.abs(r1[:, 2] @ n2), 1.0, self.rtol)
                    and self.close((pos - m.geom_pos[g2]) @ n2, 0.0, self.tol))
        if not (self.close(m.geom_size[g], m.geom_size[g2], self.tol) and self.close(pos, m.geom_pos[g2], self.tol)):
            return False
        return m.geom_type[g] == _SPHERE or self.close(np.abs(r1), np.abs(r2), self.rtol)

    def joint_sign(self, j: int, j2: int, h: np.ndarray) -> float | str:
        """The sign ``s`` with ``q_j2 = s q_j`` when joint ``j`` under ``h`` is joint ``j2``, or
        why it is not: ``"place"`` (type, anchor or axis differ), else the property that differs."""
        m = self.m
        t = int(m.jnt_type[j])
        if t != m.jnt_type[j2] or t not in (_SLIDE, _HINGE):
            return "place"
        if not self.close(h @ m.jnt_pos[j], m.jnt_pos[j2], self.tol):
            return "place"
        a, a2 = h @ m.jnt_axis[j], m.jnt_axis[j2]
        sigma = 1.0 if a @ a2 > 0 else -1.0
        if not self.close(a, sigma * a2, self.rtol):
            return "place"
        s = sigma * (np.sign(np.linalg.det(h)) if t == _HINGE else 1.0)
        if bool(m.jnt_limited[j]) != bool(m.jnt_limited[j2]):
            return "one is limited, the other not"
        if m.jnt_limited[j] and not self.close(np.sort(s * m.jnt_range[j]), m.jnt_range[j2], self.rtol * max(1.0, np.abs(m.jnt_range[j2]).max())):
            return f"range {np.round(m.jnt_range[j], 4).tolist()} vs {np.round(m.jnt_range[j2], 4).tolist()}"
        d, d2 = int(m.jnt_dofadr[j]), int(m.jnt_dofadr[j2])
        for what, arr in (("damping", m.dof_damping), ("armature", m.dof_armature), ("friction loss", m.dof_frictionloss)):
            if not self.close(arr[d], arr[d2], self.rtol * max(abs(arr[d]), abs(arr[d2]), 1e-12)):
                return f"{what} {arr[d]:.4g} vs {arr[d2]:.4g}"
        if not self.close(m.jnt_stiffness[j], m.jnt_stiffness[j2], self.rtol * max(abs(m.jnt_stiffness[j]), 1e-12)):
            return f"stiffness {m.jnt_stiffness[j]:.4g} vs {m.jnt_stiffness[j2]:.4g}"
        return s

    def subtree(self, b: int, b2: int, h: np.ndarray, out: dict) -> str | None:
        """Match body ``b`` (local map ``h``) onto ``b2`` with its joints and children; record
        ``joint -> (image, sign)`` in ``out``. Returns why not, or ``None``."""
        why = self.body_matches(b, b2, h)
        if why:
            return f"body {self.name('body', b)!r} -> {self.name('body', b2)!r}: {why}"
        left = list(self.joints[b2])
        for j in self.joints[b]:
            signs = {j2: self.joint_sign(j, j2, h) for j2 in left}
            hit = next(((j2, s) for j2, s in signs.items() if not isinstance(s, str)), None)
            if hit is None:
                near = next(((j2, s) for j2, s in signs.items() if s != "place"), None)
                detail = f" ({self.name('joint', near[0])!r} sits in its place but differs: {near[1]})" if near else ""
                return f"joint {self.name('joint', j)!r} has no image on {self.name('body', b2)!r}{detail}"
            out[j] = hit
            left.remove(hit[0])
        if left:
            return f"joint {self.name('joint', left[0])!r} is no image"
        return self.children_match(b, b2, h, out, lambda p: h @ p)

    def children_match(self, b: int, b2: int, h: np.ndarray, out: dict, place) -> str | None:
        """Pair the children of ``b`` with those of ``b2`` (``place`` maps a child's position)."""
        m = self.m
        free = list(self.children[b2])
        for c in self.children[b]:
            if b == 0 and self.joints[c]:
                continue  # world children with joints are roots, matched by state_map
            if m.body_mocapid[c] >= 0:  # said last: the rest of the tree may say more
                self.mocap = self.mocap or (f"mocap body {self.name('body', c)!r} is moved outside the "
                                            "state (qpos, qvel), where no state map reaches")
                continue
            why = f"body {self.name('body', c)!r} has no image"
            for c2 in [c2 for c2 in free if not (b2 == 0 and self.joints[c2]) and m.body_mocapid[c2] < 0]:
                if not self.close(place(m.body_pos[c]), m.body_pos[c2], self.tol):
                    continue
                hc = _quat_to_mat(m.body_quat[c2]).T @ h @ _quat_to_mat(m.body_quat[c])
                trial = dict(out)
                why = self.subtree(c, c2, hc, trial)
                if why is None:
                    out.update(trial)
                    free.remove(c2)
                    break
            if why is not None:
                return why
        return None


def _root_map(tree: _Tree, b: int, G: np.ndarray, c0: np.ndarray, out: dict, roots: dict) -> str | None:
    """A world child ``b`` with joints maps onto itself, its joints absorbing ``G``."""
    m = tree.m
    joints = tree.joints[b]
    types = [int(m.jnt_type[j]) for j in joints]
    q0 = _quat_to_mat(m.body_quat[b])
    name = tree.name("body", b)
    if types == [_FREE]:
        h = q0.T @ G @ q0
        why = _subtree_below(tree, b, h, out)
        if why is None:
            roots[joints[0]] = ("free", h)
        return why
    slides = [j for j, t in zip(joints, types) if t == _SLIDE]
    hinges = [j for j, t in zip(joints, types) if t == _HINGE]
    if len(slides) + len(hinges) != len(joints) or len(hinges) > 1:
        return f"root body {name!r}: joints {types} (ball joints, or more than one hinge) are not supported"
    p0 = m.body_pos[b]
    r = G @ (p0 - c0) + c0 - p0
    if slides:
        W = np.stack([q0 @ m.jnt_axis[j] for j in slides], 1)
        if not np.allclose(W.T @ W, np.eye(len(slides)), atol=1e-9):
            return f"root body {name!r}: its slide axes are not orthonormal"
        L = W.T @ G @ W
        if not (tree.close(G @ W, W @ L, tree.rtol) and tree.close(r, W @ (W.T @ r), tree.tol)):
            return f"root body {name!r}: its slides cannot follow the isometry"
        t = W.T @ r
        # A root slide's limits are not compared: they break the symmetry only where they are
        # reached (the Reacher's target slides never move), which the simulator check sees.
    else:
        if not tree.close(r, 0.0, tree.tol):
            return f"root body {name!r} is not fixed by the isometry and has no slides to follow it"
        W, L, t = np.zeros((3, 0)), np.zeros((0, 0)), np.zeros(0)
    if not hinges:
        h = q0.T @ G @ q0
        why = _subtree_below(tree, b, h, out)
        if why is None:
            roots[b] = ("slides", slides, L, t, None)
        return why
    j = hinges[0]
    if not tree.close(m.jnt_pos[j], 0.0, tree.tol):
        return f"root hinge {tree.name('joint', j)!r} is off its body's origin"
    n = q0 @ m.jnt_axis[j]
    gn = G @ n
    if not tree.close(np.abs(gn @ n), 1.0, tree.rtol):
        return f"root hinge {tree.name('joint', j)!r}: the isometry moves its axis"
    s = float(np.sign(np.linalg.det(G)) * np.sign(gn @ n))
    why = f"root body {name!r}: no local symmetry completes the isometry"
    order = sorted(_LOCAL, key=lambda h: np.abs(h - q0.T @ G @ q0).sum())
    for h in order:
        if np.sign(np.linalg.det(h)) != np.sign(np.linalg.det(G)):
            continue
        M = G @ q0 @ h.T @ q0.T  # what the hinge must absorb: a rotation about its axis
        if not (np.allclose(M @ n, n, atol=1e-9) and np.linalg.det(M) > 0):
            continue
        beta = _rotation_angle(M, n)
        if m.jnt_limited[j] and not tree.close(np.sort(s * m.jnt_range[j] + beta), m.jnt_range[j], tree.rtol):
            continue
        trial = dict(out)
        why = _subtree_below(tree, b, h, trial)
        if why is None:
            out.update(trial)
            roots[b] = ("slides", slides, L, t, (j, s, beta))
            return None
    return why


def _subtree_below(tree: _Tree, b: int, h: np.ndarray, out: dict) -> str | None:
    """Body ``b`` onto itself under ``h``, without its own (root) joints."""
    why = tree.body_matches(b, b, h)
    if why:
        return f"body {tree.name('body', b)!r}: {why}"
    return tree.children_match(b, b, h, out, lambda p: h @ p)


def state_map(model, G, *, origin=None, rtol: float = 1e-2) -> StateMap:
    """The state and control map of the world isometry ``x -> G (x - origin) + origin``.

    Args:
        model: a compiled ``mujoco.MjModel``.
        G: ``(3, 3)`` orthogonal matrix.
        origin: the fixed point (default the world origin).
        rtol: relative tolerance of the geometric comparisons.

    Raises:
        NoStateMap: naming the body, joint, geom or actuator that has no image.
    """
    m = model
    G = np.asarray(G, dtype=np.float64)
    c0 = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
    tree = _Tree(m, rtol)
    gravity = np.asarray(m.opt.gravity, dtype=np.float64)
    if not tree.close(G @ gravity, gravity, rtol * max(np.linalg.norm(gravity), 1e-12)):
        raise NoStateMap("it turns gravity")
    out: dict = {}
    roots: dict = {}
    why = _world_geoms(tree, G, c0)
    if why is None:
        why = tree.children_match(0, 0, G, out, lambda p: G @ (p - c0) + c0)
    for b in tree.children[0]:
        if why is None and tree.joints[b]:
            why = _root_map(tree, b, G, c0, out, roots)
    if why is None and tree.mocap and not np.allclose(G, np.eye(3)):
        why = tree.mocap
    if why is not None:
        raise NoStateMap(why)
    return _assemble(tree, G, c0, out, roots)


def _world_geoms(tree: _Tree, G: np.ndarray, c0: np.ndarray) -> str | None:
    left = list(tree.geoms[0])
    for g in tree.geoms[0]:
        hit = next((g2 for g2 in left if tree._geom_matches(g, g2, G, lambda p: G @ (p - c0) + c0)), None)
        if hit is None:
            return f"the world's geom {tree.name('geom', g)!r} has no image"
        left.remove(hit)
    return None


def _assemble(tree: _Tree, G, c0, out: dict, roots: dict) -> StateMap:
    m = tree.m
    nq, nv = int(m.nq), int(m.nv)
    Mq, bq, Mv = np.zeros((nq, nq)), np.zeros(nq), np.zeros((nv, nv))
    pairs = []
    for j, (j2, s) in out.items():
        Mq[m.jnt_qposadr[j2], m.jnt_qposadr[j]] = s
        Mv[m.jnt_dofadr[j2], m.jnt_dofadr[j]] = s
        pairs.append(f"{tree.name('joint', j)} -> {tree.name('joint', j2)} ({'+' if s > 0 else '-'})")
    for key, info in roots.items():
        if info[0] == "free":
            j, h = key, info[1]
            a, d = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            Mq[a : a + 3, a : a + 3] = G
            bq[a : a + 3] = c0 - G @ c0
            # R -> G R h^T, with the proper parts of G and h (an improper pair cancels)
            Mq[a + 3 : a + 7, a + 3 : a + 7] = _left(_mat_to_quat(_proper(G))) @ _right(_conj(_mat_to_quat(_proper(h))))
            Mv[d : d + 3, d : d + 3] = G
            Mv[d + 3 : d + 6, d + 3 : d + 6] = np.sign(np.linalg.det(G)) * h
            pairs.append(f"{tree.name('joint', j)} (free) follows the isometry")
            continue
        _, slides, L, t, hinge = info
        for k, j in enumerate(slides):
            for i, j2 in enumerate(slides):
                Mq[m.jnt_qposadr[j2], m.jnt_qposadr[j]] = L[i, k]
                Mv[m.jnt_dofadr[j2], m.jnt_dofadr[j]] = L[i, k]
            bq[m.jnt_qposadr[j]] = t[k]
        if slides:
            pairs.append(f"{', '.join(tree.name('joint', j) for j in slides)} (slides) follow the isometry")
        if hinge is not None:
            j, s, beta = hinge
            Mq[m.jnt_qposadr[j], m.jnt_qposadr[j]] = s
            bq[m.jnt_qposadr[j]] = beta
            Mv[m.jnt_dofadr[j], m.jnt_dofadr[j]] = s
            pairs.append(f"{tree.name('joint', j)} -> {'' if s > 0 else '-'}{tree.name('joint', j)}"
                         + (f" {np.degrees(beta):+.1f} deg" if abs(beta) > 1e-12 else ""))
    for j in range(m.njnt):
        a = int(m.jnt_qposadr[j])
        if not Mq[:, a].any():
            raise NoStateMap(f"joint {tree.name('joint', j)!r} is not matched")
    # Hinge and slide maps above act on displacements from the reference (qpos0, a joint's
    # `ref`: the Reacher's target slides start at (0.1, -0.1)); the free joint's on the pose.
    disp = np.array([int(m.jnt_qposadr[j]) for j in range(m.njnt) if m.jnt_type[j] in (_SLIDE, _HINGE)], dtype=int)
    if disp.size:
        q0 = np.zeros(nq)
        q0[disp] = m.qpos0[disp]
        bq[disp] += q0[disp] - (Mq @ q0)[disp]
    return StateMap(Mq, bq, Mv, _controls(tree, Mv), pairs, tree.mismatch)


def _conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _controls(tree: _Tree, Mv: np.ndarray) -> np.ndarray:
    """Controls follow the generalised forces they make: ``tau' = Mv tau`` on the actuated dofs."""
    m = tree.m
    nu = int(m.nu)
    dof = []
    for k in range(nu):
        if m.actuator_trntype[k] != 0:
            raise NoStateMap(f"actuator {tree.name('actuator', k)!r} does not drive a joint (transmission "
                             f"type {int(m.actuator_trntype[k])}): not supported")
        dof.append(int(m.jnt_dofadr[m.actuator_trnid[k, 0]]))
    A = np.zeros((nu, nu))
    for k in range(nu):
        image = Mv[:, dof[k]]
        for k2 in range(nu):
            w = image[dof[k2]]
            if w:
                A[k2, k] = w * m.actuator_gear[k, 0] / m.actuator_gear[k2, 0]
        lost = image.copy()
        lost[[dof[k2] for k2 in range(nu)]] = 0
        if np.abs(lost).max(initial=0) > 1e-9:
            raise NoStateMap(f"actuator {tree.name('actuator', k)!r}'s joint maps onto an unactuated one")
    for k in range(nu):
        for k2 in np.nonzero(np.abs(A[:, k]) > 1e-12)[0]:
            for arr in (m.actuator_gainprm, m.actuator_biasprm, m.actuator_dynprm):
                if not tree.close(arr[k], arr[k2], tree.rtol * max(np.abs(arr[k]).max(), 1e-12)):
                    raise NoStateMap(f"actuators {tree.name('actuator', k)!r} and {tree.name('actuator', int(k2))!r} differ")
            lo, hi = m.actuator_ctrlrange[k] if m.actuator_ctrllimited[k] else (-np.inf, np.inf)
            img = np.sort(A[k2, k] * np.array([lo, hi]))
            if m.actuator_ctrllimited[k2] and not tree.close(img, m.actuator_ctrlrange[k2], tree.rtol * max(np.abs(m.actuator_ctrlrange[k2]).max(), 1e-12)):
                raise NoStateMap(f"actuator {tree.name('actuator', k)!r}'s control range has no image")
    return A
