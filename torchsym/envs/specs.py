"""How an environment's observations and actions transform under a workspace symmetry.

Discovery finds a group :math:`G \\subset O(d)` acting on the end-effector workspace. An agent
sees observations and emits actions, so each :math:`g \\in G` has to be *lifted*: every
observation and action component gets a :class:`Kind` saying how it transforms,

========================  ==========================================================  ========
kind                      block for a workspace element :math:`g` (``d x d``)          size
========================  ==========================================================  ========
:func:`scalar`            :math:`I` (distances, cosines of relative angles)              n
:func:`pseudo_scalar`     :math:`\\det g \\cdot I` (angles, angular velocities, torques)   n
:func:`vector`            :math:`g` (positions, velocities, directions)                  d
:func:`planar_vector`     the ``xy`` block of :math:`g` (needs ``g`` to keep the plane)   2
:func:`pseudo_vector`     :math:`\\det g \\cdot g` (angular velocity in 3-D, small rotations)  d
:func:`component`         :math:`g_{ii}` (the cart's x under :math:`x \\to -x`)           1
:func:`custom`            any callable ``g -> (n, n)``                                  n
:func:`angle`             (state only, nonlinear) a direction angle ``q`` goes to the
                          angle of :math:`g (\\cos q, \\sin q)`                          1
========================  ==========================================================  ========

and an :class:`EnvSymmetrySpec` assigns kinds to the components of one environment's
observation, action and (for :func:`torchsym.verify`) simulator state. Positions are measured
from a *symmetry origin* (the point the workspace was centred on), so the observation transforms
affinely,

.. math:: g \\cdot s = o + \\rho_{obs}(g)\\,(s - o),

with :attr:`EnvSymmetrySpec.obs_offset` the vector :math:`o` (the origin placed in the positional
components, zero elsewhere); :meth:`EnvSymmetrySpec.representations` gives :math:`\\rho_{obs}` and
:math:`\\rho_{act}` as :class:`~torchsym.groups.representations.Representation` of the group,
each field checked to be a homomorphism.

A spec says how components *would* transform; whether the dynamics agree is a separate question,
answered by :func:`torchsym.verify` against the simulator.

Example:
    >>> from torchsym.envs.specs import get_spec
    >>> spec = get_spec("Reacher-v5")
    >>> group = spec.default_group()          # D8, a discretised O(2)
    >>> obs_rep, act_rep = spec.representations(group)
    >>> obs_rep.size, act_rep.size, group.order
    (10, 2, 16)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from torchsym.groups import representations as reps
from torchsym.groups.group import Group
from torchsym.groups.representations import Representation, require_finite_group
from torchsym.transforms import rotation_2d

__all__ = [
    "Kind",
    "Field",
    "EnvSymmetrySpec",
    "scalar",
    "pseudo_scalar",
    "vector",
    "planar_vector",
    "pseudo_vector",
    "component",
    "custom",
    "angle",
    "get_spec",
    "register_spec",
    "registered_specs",
]

_DTYPE = torch.float64
_ATOL = 1e-8


# ----------------------------------------------------------------------------- kinds


@dataclass(frozen=True)
class Kind:
    """How a block of components transforms under a workspace element.

    Attributes:
        name: a label for tables and errors.
        size: the number of components, or ``None`` for "the workspace dimension ``d``".
        block: ``fn(g) -> (size, size)`` float64 tensor for a ``(d, d)`` element ``g``
            (linear kinds), or ``None`` for a nonlinear kind.
        apply: ``fn(g, values) -> values`` for a nonlinear kind (state only).
    """

    name: str
    size: int | None
    block: Callable | None = None
    apply: Callable | None = None

    @property
    def linear(self) -> bool:
        return self.block is not None

    def size_for(self, dim: int) -> int:
        return dim if self.size is None else self.size


def _check_n(n, name: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"{name} must be an int >= 1, got {n!r}")
    return n


def _det(g: torch.Tensor) -> float:
    return float(torch.sign(torch.linalg.det(g)))


def scalar(n: int = 1) -> Kind:
    """``n`` invariant components: :math:`I_n`."""
    n = _check_n(n)
    return Kind("scalar", n, lambda g: torch.eye(n, dtype=_DTYPE))


def pseudo_scalar(n: int = 1) -> Kind:
    """``n`` components that flip sign under reflections: :math:`\\det(g)\\, I_n`."""
    n = _check_n(n)
    return Kind("pseudo_scalar", n, lambda g: _det(g) * torch.eye(n, dtype=_DTYPE))


def vector() -> Kind:
    """A workspace vector (``d`` components): :math:`g`."""
    return Kind("vector", None, lambda g: g.to(_DTYPE))


def pseudo_vector() -> Kind:
    """An axial vector (``d`` components): :math:`\\det(g)\\, g`."""
    return Kind("pseudo_vector", None, lambda g: _det(g) * g.to(_DTYPE))


def _planar_block(g: torch.Tensor) -> torch.Tensor:
    if g.shape[0] > 2 and (g[:2, 2:].abs().max() > 1e-6 or g[2:, :2].abs().max() > 1e-6):
        raise ValueError("planar_vector needs elements that map the xy plane to itself, got "
                         f"{np.round(g.numpy(), 4).tolist()}")
    return g[:2, :2].to(_DTYPE)


def planar_vector() -> Kind:
    """A vector in the workspace's ``xy`` plane (2 components): the ``xy`` block of :math:`g`."""
    return Kind("planar_vector", 2, _planar_block)


def component(i: int) -> Kind:
    """One coordinate of a workspace vector: :math:`g_{ii}`.

    Valid for elements that map axis ``i`` to itself (``g e_i = \\pm e_i``), such as the cart's
    x under the mirror :math:`x \\to -x`; other elements raise ``ValueError``.
    """
    if isinstance(i, bool) or not isinstance(i, int) or i < 0:
        raise ValueError(f"i must be an int >= 0, got {i!r}")

    def block(g):
        if i >= g.shape[0]:
            raise ValueError(f"component({i}) needs a workspace of dimension > {i}, got {g.shape[0]}")
        row, col = g[i].clone(), g[:, i].clone()
        row[i] = col[i] = 0
        if row.abs().max() > 1e-6 or col.abs().max() > 1e-6:
            raise ValueError(f"component({i}) needs elements that map axis {i} to itself, got "
                             f"{np.round(g.numpy(), 4).tolist()}")
        return g[i : i + 1, i : i + 1].to(_DTYPE)

    return Kind(f"component({i})", 1, block)


def custom(fn: Callable, size: int, name: str | None = None) -> Kind:
    """A user-defined block ``fn(g) -> (size, size)``; checked to be a homomorphism when used."""
    if not callable(fn):
        raise TypeError(f"fn must be callable, got {type(fn).__name__}")
    size = _check_n(size, "size")
    label = name or getattr(fn, "__name__", "custom")

    def block(g):
        out = torch.as_tensor(np.asarray(fn(g.clone())), dtype=_DTYPE)
        if out.shape != (size, size):
            raise ValueError(f"custom kind {label!r} must return shape ({size}, {size}), "
                             f"got {tuple(out.shape)}")
        return out

    return Kind(label, size, block)


def _apply_angle(g: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    g2 = _planar_block(g)
    u = torch.stack([torch.cos(q), torch.sin(q)], -1) @ g2.T
    return torch.atan2(u[..., 1], u[..., 0])


def angle() -> Kind:
    """A direction angle in the ``xy`` plane (state only): :math:`q \\mapsto \\arg(g\\,(\\cos q,
    \\sin q))`. Nonlinear, so it cannot be part of an observation or action representation."""
    return Kind("angle", 1, None, _apply_angle)


# ----------------------------------------------------------------------------- fields


@dataclass(frozen=True)
class Field:
    """Components ``indices`` of a flat vector that transform together as ``kind``.

    ``positional=True`` marks a position measured from the world origin (it is centred on the
    spec's symmetry origin before the group acts); only vector kinds can be positional.
    """

    name: str
    indices: tuple[int, ...]
    kind: Kind
    positional: bool = False


def _f(name: str, start: int, kind: Kind, dim: int, *, at=None, positional=False) -> Field:
    n = kind.size_for(dim)
    idx = tuple(at) if at is not None else tuple(range(start, start + n))
    if len(idx) != n:
        raise ValueError(f"field {name!r}: kind {kind.name} has {n} components, got indices {idx}")
    return Field(name, idx, kind, positional)


def _layout(fields: Sequence[Field], size: int, what: str, env_id: str) -> None:
    seen = sorted(i for f in fields for i in f.indices)
    if seen != list(range(size)):
        raise ValueError(f"{env_id} spec: the {what} fields must cover components 0..{size - 1} "
                         f"exactly once, got {seen}")


def _field_matrices(f: Field, elements: torch.Tensor, what: str, env_id: str) -> torch.Tensor:
    if not f.kind.linear:
        raise ValueError(f"{env_id} spec: {what} field {f.name!r} has the nonlinear kind "
                         f"{f.kind.name}, which has no matrix representation")
    try:
        return torch.stack([f.kind.block(g) for g in elements])
    except ValueError as exc:
        raise ValueError(f"{env_id} spec: {what} field {f.name!r} ({f.kind.name}): {exc}") from None


def _assemble(group: Group, fields: Sequence[Field], size: int, what: str, env_id: str) -> Representation:
    """The block matrices of all fields, each checked to be a homomorphism."""
    mats = torch.zeros(group.order, size, size, dtype=_DTYPE)
    for f in fields:
        block = _field_matrices(f, group.elements, what, env_id)
        try:
            Representation(group, block, name=f.name)
        except ValueError as exc:
            raise ValueError(f"{env_id} spec: {what} field {f.name!r} ({f.kind.name}) is not a "
                             f"representation of {group.name}: {exc}") from None
        idx = torch.tensor(f.indices)
        mats[:, idx[:, None], idx[None, :]] = block
    return Representation(group, mats, name=f"{env_id} {what}", check=False)


# ----------------------------------------------------------------------------- specs


@dataclass
class EnvSymmetrySpec:
    """The symmetry spec of one environment.

    Args:
        env_id: the gymnasium id.
        dim: the workspace dimension (2 or 3) the group acts on.
        obs_fields: fields covering the (flattened) observation.
        obs_size: observation length.
        act_fields: fields covering a Box action (continuous actions).
        act_size: action length (continuous) or number of actions (discrete).
        action_permutation: for a Discrete action space, ``fn(g) -> list`` giving the action
            that action ``i`` becomes under ``g``.
        state_fields: fields over the simulator state (``qpos`` then ``qvel`` for MuJoCo, the
            ``state`` array for CartPole), used by :func:`torchsym.verify`; ``None`` when the
            state has no mirror image (FetchPush's arm).
        origin: ``fn(env) -> (dim,)`` symmetry origin in world coordinates, or ``None`` for 0.
        default_group_fn: ``fn() -> Group``: the group discovery finds and the dynamics confirm.
        flatten: whether the observation is a Dict flattened by ``FlattenObservation``.
        notes: caveats (approximate kinds, modelling choices).
        no_state_reason: why ``state_fields`` is ``None`` (shown by :func:`torchsym.verify`).
        frame: observation field names for a canonicalising frame (:meth:`frame_for`): for a
            planar rotation group, the planar vector turned onto the ``+x`` axis, then (O(2)) the
            field whose component across that axis decides the mirror; for a finite group, the
            field along a seeded direction within which a frame element makes the observation reach farthest. ``None``:
            a seeded generic direction (finite groups only).
        frame_group_fn: ``fn() -> Group``: the group a frame should use when it can use more than
            :meth:`default_group` (Reacher: O(2) itself, not its discretisation D8).
    """

    env_id: str
    dim: int
    obs_fields: tuple[Field, ...]
    obs_size: int
    act_size: int
    act_fields: tuple[Field, ...] | None = None
    action_permutation: Callable | None = None
    state_fields: tuple[Field, ...] | None = None
    state_size: int | None = None
    origin: Callable | None = None
    default_group_fn: Callable | None = None
    flatten: bool = False
    notes: str = ""
    no_state_reason: str = "its state cannot be mirrored"
    frame: tuple[str, ...] | None = None
    frame_group_fn: Callable | None = None
    _offset: np.ndarray | None = field(default=None, repr=False)
    _reps: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim!r}")
        _layout(self.obs_fields, self.obs_size, "observation", self.env_id)
        if (self.act_fields is None) == (self.action_permutation is None):
            raise ValueError(f"{self.env_id} spec: give exactly one of act_fields (Box actions) "
                             "or action_permutation (Discrete actions)")
        if self.act_fields is not None:
            _layout(self.act_fields, self.act_size, "action", self.env_id)
        if self.state_fields is not None:
            _layout(self.state_fields, self.state_size, "state", self.env_id)
        for f in self.obs_fields:
            if f.positional and f.kind.name != "vector":
                raise ValueError(f"{self.env_id} spec: positional field {f.name!r} must be a "
                                 f"vector, got {f.kind.name}")
        names = {f.name for f in self.obs_fields}
        for name in self.frame or ():
            if name not in names:
                raise ValueError(f"{self.env_id} spec: frame field {name!r} is not an observation "
                                 f"field; fields: {sorted(names)}")

    @property
    def discrete(self) -> bool:
        """Whether the action space is Discrete (actions permuted by the group)."""
        return self.action_permutation is not None

    def default_group(self) -> Group:
        """The group discovery finds for this env and the dynamics check confirms."""
        if self.default_group_fn is None:
            raise ValueError(f"{self.env_id} spec has no default group; pass one")
        return self.default_group_fn()

    def frame_group(self) -> Group:
        """The group for a canonicalising frame: :attr:`frame_group_fn`'s, else :meth:`default_group`."""
        return self.frame_group_fn() if self.frame_group_fn is not None else self.default_group()

    def _check_group(self, group) -> Group:
        group = require_finite_group(group, hint="discretize it first: group.discretize(8)")
        if group.dim != self.dim:
            raise ValueError(f"group {group.name} acts in {group.dim}-D, but the {self.env_id} "
                             f"workspace is {self.dim}-D")
        return group

    def obs_rep(self, group: Group) -> Representation:
        """:math:`\\rho_{obs}`, a representation of ``group`` on the (centred) observation."""
        group = self._check_group(group)
        return _assemble(group, self.obs_fields, self.obs_size, "observation", self.env_id)

    def act_rep(self, group: Group) -> Representation:
        """:math:`\\rho_{act}`: block matrices for Box actions, a permutation for Discrete."""
        group = self._check_group(group)
        if self.act_fields is not None:
            return _assemble(group, self.act_fields, self.act_size, "action", self.env_id)
        perms = [list(self.action_permutation(g.clone())) for g in group.elements]
        try:
            return reps.permutation(group, perms, name=f"{self.env_id} actions")
        except ValueError as exc:
            raise ValueError(f"{self.env_id} spec: the action permutation is not a "
                             f"representation of {group.name}: {exc}") from None

    def element_matrix(self, g, what: str = "observation") -> torch.Tensor:
        """``rho(g)`` on the observation (``what="observation"``) or the Box action
        (``"action"``) for any orthogonal ``(dim, dim)`` element ``g``, not only one of a finite
        group (a frame of a continuous group needs them). ``ValueError`` naming a field that
        cannot transform under ``g``."""
        fields, size = {"observation": (self.obs_fields, self.obs_size),
                        "action": (self.act_fields, self.act_size)}.get(what, (None, None))
        if size is None:
            raise ValueError(f"what must be 'observation' or 'action', got {what!r}")
        if fields is None:
            raise ValueError(f"{self.env_id} has Discrete actions: they have no action matrix")
        g = torch.as_tensor(g, dtype=_DTYPE)
        if g.shape != (self.dim, self.dim):
            raise ValueError(f"g must be a ({self.dim}, {self.dim}) matrix, got shape {tuple(g.shape)}")
        out = torch.zeros(size, size, dtype=_DTYPE)
        for f in fields:
            idx = torch.tensor(f.indices)
            out[idx[:, None], idx[None, :]] = _field_matrices(f, g[None], what, self.env_id)[0]
        return out

    def _field(self, name: str) -> Field:
        return next(f for f in self.obs_fields if f.name == name)

    def frame_for(self, group: Group, generic: bool = False):
        """A canonicalising frame of ``group`` (:mod:`torchsym.nn.canonical`) on the centred
        observation: :class:`~torchsym.nn.canonical.PlanarFrame` for SO(2) / O(2) (it needs
        :attr:`frame`), :class:`~torchsym.nn.canonical.FiniteFrame` for a finite group.
        ``generic=True``: ignore :attr:`frame`, a choice made without knowledge of the task: for
        a finite group a seeded random direction over the whole observation; for SO(2) / O(2) a
        seeded random equivariant map onto a planar vector as the reference (a random ``(2, n)``
        matrix averaged over eight rotations and, for O(2), their mirrors: ``mean_g g^T A rho(g)``,
        exact, as no component turns faster than the angle) and, with the mirror, a seeded random
        vector that the mirror across the reference axis negates as the handedness."""
        from torchsym.nn.canonical import FiniteFrame, PlanarFrame

        if not isinstance(group, Group):
            raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
        if group.dim != self.dim:
            raise ValueError(f"group {group.name} acts in {group.dim}-D, but the {self.env_id} "
                             f"workspace is {self.dim}-D")
        if not group.is_finite:
            if group.dim != 2:
                raise ValueError(f"a frame of the continuous 3-D group {group.name} is not supported; "
                                 "discretize it first (group.discretize(n)) for a finite frame")
            if self.discrete:
                raise ValueError(f"{self.env_id} has Discrete actions: a continuous group cannot "
                                 "permute them; discretize the group first")
            mirror = group.name == "O(2)"
            if generic:
                reference, hand = self._generic_planar_frame(mirror)
            else:
                if not self.frame:
                    raise ValueError(f"{self.env_id} spec names no frame field: a planar frame needs "
                                     "the vector it turns onto the x-axis (EnvSymmetrySpec.frame)")
                ref = self._field(self.frame[0])
                if ref.kind.name not in ("vector", "planar_vector"):
                    raise ValueError(f"{self.env_id} spec: frame field {ref.name!r} must be a vector, "
                                     f"got {ref.kind.name}")
                reference, hand = ref.indices[:2], None
                if mirror:
                    if len(self.frame) < 2:
                        raise ValueError(f"{self.env_id} spec: O(2) needs a second frame field, whose "
                                         "component across the reference axis picks the mirror")
                    hand = self._field(self.frame[1]).indices[1]
            return PlanarFrame(lambda g: self.element_matrix(g), self.obs_size, reference,
                               lambda g: self.element_matrix(g, "action"), self.act_size,
                               mirror=mirror, handedness=hand)
        obs_rep, act_rep = self.representations(group)
        direction = None
        if self.frame and not generic:  # a generic direction within the frame field (seeded): no two elements tie
            idx = list(self._field(self.frame[0]).indices)
            w = torch.randn(len(idx), generator=torch.Generator().manual_seed(0), dtype=_DTYPE)
            direction = torch.zeros(self.obs_size, dtype=_DTYPE)
            direction[idx] = w.abs() if len(idx) == 1 else w
        if self.discrete:
            perms = act_rep.matrices.argmax(1)  # column i holds action i's image
            return FiniteFrame(obs_rep.matrices, act_permutations=perms, direction=direction)
        return FiniteFrame(obs_rep.matrices, act_matrices=act_rep.matrices, direction=direction)

    def _generic_planar_frame(self, mirror: bool):
        """:meth:`frame_for`'s task-agnostic planar reference map and handedness vector (seeded)."""
        gen = torch.Generator().manual_seed(0)
        a = torch.randn(2, self.obs_size, generator=gen, dtype=_DTYPE)
        mirror_x = torch.diag(torch.tensor([1.0, -1.0], dtype=_DTYPE))
        elements = []
        for r in rotation_2d(torch.arange(8, dtype=_DTYPE) * (2 * math.pi / 8), dtype=_DTYPE):
            elements += [r, r @ mirror_x] if mirror else [r]  # with the mirror, equivariant under it too
        ref = sum(g.T @ a @ self.element_matrix(g) for g in elements) / len(elements)
        if not mirror:
            return ref, None
        flip = self.element_matrix(mirror_x)
        w = torch.randn(self.obs_size, generator=gen, dtype=_DTYPE)
        return ref, (w - flip.T @ w) / 2

    def representations(self, group: Group) -> tuple[Representation, Representation]:
        """``(obs_rep, act_rep)`` of ``group``; ``ValueError`` naming the field that fails.

        Cached per group: keyed by the exact elements in their order (``Group.__eq__`` compares
        sets, but a representation's rows follow the element order)."""
        group = self._check_group(group)
        key = group.elements.numpy().tobytes()
        hit = self._reps.get(key)
        if hit is None:
            hit = self._reps[key] = (self.obs_rep(group), self.act_rep(group))
        return hit

    def origin_point(self, env=None) -> np.ndarray:
        """The symmetry origin, ``(dim,)`` world coordinates (makes the env once if needed)."""
        if self.origin is None:
            return np.zeros(self.dim)
        if env is None:
            from .explore import make_env

            env = make_env(self.env_id)
            try:
                env.reset(seed=0)
                return np.asarray(self.origin(env), dtype=np.float64).reshape(self.dim)
            finally:
                env.close()
        return np.asarray(self.origin(env), dtype=np.float64).reshape(self.dim)

    @property
    def obs_offset(self) -> np.ndarray:
        """``(obs_size,)``: the origin in each positional field, zero elsewhere (cached)."""
        if self._offset is None:
            off = np.zeros(self.obs_size)
            if any(f.positional for f in self.obs_fields):
                o = self.origin_point()
                for f in self.obs_fields:
                    if f.positional:
                        off[list(f.indices)] = o
            self._offset = off
        return self._offset.copy()

    def transform_obs(self, group: Group, index: int, obs) -> np.ndarray:
        """``g . obs = o + rho(g) (obs - o)`` for ``g = group.elements[index]``; obs ``(..., n)``."""
        rho = self.representations(group)[0].matrices[index].numpy()
        off = self.obs_offset
        return off + (np.asarray(obs, dtype=np.float64) - off) @ rho.T

    def transform_action(self, group: Group, index: int, action):
        """The image of a Box action (array) or a Discrete action (int) under element ``index``."""
        rho = self.representations(group)[1].matrices[index]
        if self.discrete:
            return int(torch.argmax(rho[:, int(action)]))
        return np.asarray(action, dtype=np.float64) @ rho.numpy().T

    def transform_state(self, g, state: np.ndarray) -> np.ndarray:
        """The simulator state ``g . state`` (fields over ``qpos ++ qvel`` / CartPole's state)."""
        if self.state_fields is None:
            raise ValueError(f"{self.env_id} spec has no state map: {self.no_state_reason}")
        g = torch.as_tensor(g, dtype=_DTYPE)
        x = torch.as_tensor(np.asarray(state, dtype=np.float64))
        out = x.clone()
        for f in self.state_fields:
            idx = list(f.indices)
            if f.kind.linear:
                out[..., idx] = x[..., idx] @ f.kind.block(g).T
            else:
                out[..., idx] = f.kind.apply(g, x[..., idx])
        return out.numpy()


# ----------------------------------------------------------------------------- registry

_REGISTRY: dict[str, Callable[[], EnvSymmetrySpec] | EnvSymmetrySpec] = {}


def register_spec(env_id: str, spec) -> None:
    """Register ``spec`` (an :class:`EnvSymmetrySpec`, or a zero-argument factory) for ``env_id``."""
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a non-empty str, got {env_id!r}")
    if not (isinstance(spec, EnvSymmetrySpec) or callable(spec)):
        raise TypeError(f"spec must be an EnvSymmetrySpec or a factory, got {type(spec).__name__}")
    _REGISTRY[env_id] = spec


def registered_specs() -> list[str]:
    """The env ids with a registered spec."""
    return sorted(_REGISTRY)


def get_spec(env_id: str) -> EnvSymmetrySpec:
    """The symmetry spec registered for ``env_id`` (``ValueError`` listing the known ids)."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a str, got {type(env_id).__name__}")
    if env_id not in _REGISTRY:
        raise ValueError(f"no symmetry spec for env_id {env_id!r}; known: {registered_specs()}; "
                         "register one with torchsym.envs.specs.register_spec")
    spec = _REGISTRY[env_id]
    if not isinstance(spec, EnvSymmetrySpec):
        spec = spec()
        if not isinstance(spec, EnvSymmetrySpec):
            raise TypeError(f"the spec factory for {env_id!r} returned {type(spec).__name__}")
        _REGISTRY[env_id] = spec
    return spec


def _mirror_x() -> Group:
    return Group.from_matrices(torch.tensor([[[-1.0, 0.0], [0.0, 1.0]]], dtype=_DTYPE))


def _cart_pole_fields() -> tuple[Field, ...]:
    """(cart x, pole angle, cart velocity, pole angular velocity) as in InvertedPendulum's obs."""
    return (
        _f("cart x", 0, component(0), 2),
        _f("pole angle", 1, pseudo_scalar(), 2),
        _f("cart velocity", 2, component(0), 2),
        _f("pole angular velocity", 3, pseudo_scalar(), 2),
    )


def _cartpole() -> EnvSymmetrySpec:
    # CartPole's state is (x, x_dot, theta, theta_dot): the same kinds in another order.
    fields = (
        _f("cart x", 0, component(0), 2),
        _f("cart velocity", 1, component(0), 2),
        _f("pole angle", 2, pseudo_scalar(), 2),
        _f("pole angular velocity", 3, pseudo_scalar(), 2),
    )
    return EnvSymmetrySpec(
        "CartPole-v1", 2, fields, 4, act_size=2,
        action_permutation=lambda g: [0, 1] if g[0, 0] > 0 else [1, 0],
        state_fields=fields, state_size=4, default_group_fn=_mirror_x, frame=("pole angle",),
        notes="workspace (cart x, cos pole angle) as for InvertedPendulum; push left <-> right",
    )


def _inverted_pendulum() -> EnvSymmetrySpec:
    fields = _cart_pole_fields()
    return EnvSymmetrySpec(
        "InvertedPendulum-v5", 2, fields, 4, act_size=1,
        act_fields=(_f("slider force", 0, component(0), 2),),
        state_fields=fields, state_size=4, default_group_fn=_mirror_x, frame=("pole angle",),
        notes="the pole is modelled tilted by ~1.7 mrad (fromto 0 0 0 0.001 0 0.6): the mirror "
              "is approximate",
    )


def _reacher() -> EnvSymmetrySpec:
    obs = (
        _f("link 0 direction (cos q0, sin q0)", 0, vector(), 2, at=(0, 2)),
        _f("cos q1", 1, scalar(), 2),
        _f("sin q1", 3, pseudo_scalar(), 2),
        _f("target xy", 4, vector(), 2, positional=True),
        _f("joint velocities", 6, pseudo_scalar(2), 2),
        _f("fingertip - target", 8, vector(), 2),
    )
    state = (  # qpos (q0, q1, target x, target y), qvel (w0, w1, target vx, vy)
        _f("q0", 0, angle(), 2),
        _f("q1", 1, pseudo_scalar(), 2),
        _f("target xy", 2, vector(), 2),
        _f("joint velocities", 4, pseudo_scalar(2), 2),
        _f("target velocity", 6, vector(), 2),
    )
    return EnvSymmetrySpec(
        "Reacher-v5", 2, obs, 10, act_size=2,
        act_fields=(_f("joint torques", 0, pseudo_scalar(2), 2),),
        state_fields=state, state_size=8,
        default_group_fn=lambda: Group.o2().discretize(8),
        frame=("link 0 direction (cos q0, sin q0)", "target xy"), frame_group_fn=Group.o2,
        notes="the arm's base is the workspace origin; O(2) is exact, D8 is its discretisation",
    )


def _fetch_push() -> EnvSymmetrySpec:
    # FlattenObservation orders a Dict's keys alphabetically: achieved_goal, desired_goal, observation
    o = 6
    obs = (
        _f("achieved goal", 0, vector(), 3, positional=True),
        _f("desired goal", 3, vector(), 3, positional=True),
        _f("gripper position", o + 0, vector(), 3, positional=True),
        _f("object position", o + 3, vector(), 3, positional=True),
        _f("object - gripper", o + 6, vector(), 3),
        _f("finger positions", o + 9, scalar(2), 3),
        _f("object rotation (euler)", o + 11, pseudo_vector(), 3),
        _f("object linear velocity", o + 14, vector(), 3),
        _f("object angular velocity", o + 17, pseudo_vector(), 3),
        _f("gripper linear velocity", o + 20, vector(), 3),
        _f("finger velocities", o + 23, scalar(2), 3),
    )
    act = (_f("gripper displacement", 0, vector(), 3), _f("finger command", 3, scalar(), 3))

    def origin(env):
        return env.unwrapped.initial_gripper_xpos

    mirror_y = torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=_DTYPE))[None]
    return EnvSymmetrySpec(
        "FetchPush-v4", 3, obs, 31, act_size=4, act_fields=act, origin=origin,
        default_group_fn=lambda: Group.from_matrices(mirror_y), flatten=True,
        notes="positions relative to the gripper's reset position; euler angles as a "
              "pseudo-vector are exact for coordinate mirrors only; the two fingers are treated "
              "as equal (scalars)",
        no_state_reason="the arm's joint posture has no mirror image about the gripper's reset "
                        "plane (the robot's base is off that plane), so g.s cannot be set",
    )


for _id, _factory in {
    "CartPole-v1": _cartpole,
    "InvertedPendulum-v5": _inverted_pendulum,
    "Reacher-v5": _reacher,
    "FetchPush-v4": _fetch_push,
}.items():
    register_spec(_id, _factory)

