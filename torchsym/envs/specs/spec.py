"""The spec of one environment: which components are which kind, and the representations of a
workspace group on its observation and action that follow (:mod:`torchsym.envs.specs`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass, field

import numpy as np
import torch

from torchsym.envs.specs.kinds import Kind
from torchsym.groups import representations as reps
from torchsym.groups.group import Group
from torchsym.groups.representations import Representation, require_finite_group

__all__ = ["EnvSymmetrySpec", "Field", "make_field"]

_DTYPE = torch.float64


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


def make_field(name: str, start: int, kind: Kind, dim: int, *, at=None, positional=False) -> Field:
    """A :class:`Field` of ``kind`` over the components from ``start`` on (or at the indices
    ``at``), its size the kind's in a ``dim``-dimensional workspace."""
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
        frame: observation field names for a canonicalising frame (:func:`torchsym.models.frame_for`): for a
            planar rotation group, the planar vector turned onto the ``+x`` axis, then (O(2)) the
            field whose component across that axis decides the mirror; for a finite group, the
            field along a seeded direction within which a frame element makes the observation reach farthest. ``None``:
            a seeded generic direction (finite groups only).
        frame_group_fn: ``fn() -> Group``: the group a frame should use when it can use more than
            :meth:`default_group` (Reacher: O(2) itself, not its discretisation D8).
        obs_origin: ``(obs_size,)``, the symmetry origin in observation coordinates, given
            directly (an inferred spec, whose one field covers the whole observation); overrides
            the positional fields and :attr:`origin` in :attr:`obs_offset`.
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
    obs_origin: np.ndarray | None = None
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

    def obs_field(self, name: str) -> Field:
        """The observation field called ``name`` (``ValueError`` listing the names)."""
        for f in self.obs_fields:
            if f.name == name:
                return f
        raise ValueError(f"{self.env_id} spec has no observation field {name!r}; fields: "
                         f"{[f.name for f in self.obs_fields]}")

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

    def with_origin(self, point) -> "EnvSymmetrySpec":
        """A copy whose symmetry origin is the fixed world ``point`` (``(dim,)``), e.g. the centre
        discovery found for an effector measured in world coordinates (``report.centre``):
        positional fields are then measured from it before the group acts."""
        p = np.asarray(point.detach().cpu().numpy() if isinstance(point, torch.Tensor) else point, dtype=np.float64)
        if p.shape != (self.dim,) or not np.isfinite(p).all():
            raise ValueError(f"point must be {self.dim} finite numbers for the {self.env_id} spec, got {point!r}")
        return dataclasses.replace(self, origin=lambda env, p=p.copy(): p, _offset=None, _reps={})

    def origin_point(self, env=None) -> np.ndarray:
        """The symmetry origin, ``(dim,)`` world coordinates (makes the env once if needed)."""
        if self.origin is None:
            return np.zeros(self.dim)
        if env is None:
            from torchsym.envs.actor import make_env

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
            if self.obs_origin is not None:
                off = np.asarray(self.obs_origin, dtype=np.float64).reshape(self.obs_size).copy()
            elif any(f.positional for f in self.obs_fields):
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
