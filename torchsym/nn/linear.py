"""The equivariant linear layer.

A layer maps a direct sum of *fields* (copies of block representations) to another:

.. math:: \\rho_{in} = \\bigoplus_i \\beta_i^{\\oplus m_i}, \\qquad
          \\rho_{out} = \\bigoplus_j \\gamma_j^{\\oplus n_j}, \\qquad
          f(x) = W x + b,

with :math:`\\rho_{out}(g) W = W \\rho_{in}(g)` and :math:`\\rho_{out}(g) b = b`. The weight block
from the copies of :math:`\\beta_i` to those of :math:`\\gamma_j` is
:math:`W_{ji}[o, :, i', :] = \\sum_k c_{ji}[o, i', k]\\, B^{ji}_k` with the block basis
:math:`B^{ji}` (:func:`~torchsym.nn.basis.equivariant_basis`), so ``N`` copies of a block cost one
small solve.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from torchsym.groups.group import Group
from torchsym.groups.representations import Representation, require_finite_group
from torchsym.nn import internals
from torchsym.nn.basis import (
    equivariant_basis,
    generator_indices,
    invariant_basis,
    rep_key,
    same_group,
)
from torchsym.nn.spectral import (
    isotypic_basis,
    spectral_apply,
    spectral_plan,
    spectral_weights,
)

__all__ = ["ALGORITHMS", "SPECTRAL_MIN_MACS", "TORCH_INIT_GAIN", "EquivariantLinear", "RepSpec", "check_init_gain"]

RepSpec = Representation | tuple | list
"""A representation, ``(block, multiplicity)``, or a list of those (a direct sum in order)."""

TORCH_INIT_GAIN = 3 ** -0.5
"""``init_gain`` that gives each weight entry ``nn.Linear``'s default variance ``1 / (3 fan_in)``."""


ALGORITHMS = ("auto", "dense", "spectral")
"""How the forward applies the weight. ``"dense"``: expand it (cached in eval mode) and call
``F.linear``. ``"spectral"``: multiply per isotypic component (:mod:`torchsym.nn.spectral`; the
per-component weights cached in eval mode); only between copies of one orthogonal
representation. ``"auto"``: the spectral form where it saves at least half the multiply-adds on
a layer of at least :data:`SPECTRAL_MIN_MACS`, else dense (below that size its extra small
kernels cost more than they save: measured in ``benchmarks/layers_speed.py``)."""

SPECTRAL_MIN_MACS = 2 ** 19
"""Dense multiply-adds per sample (``out_features * in_features``) from which ``"auto"`` considers
the spectral form: about 724 x 724 features (15 regular channels of a 48-element group)."""

KRON_MAX_MACS = 2 ** 20
"""Largest weight block expanded in one matmul against a Kronecker-expanded basis (see
``EquivariantLinear._basis_buffers``), in multiply-adds per expansion, for blocks of at most
:data:`KRON_MAX_BASIS` basis entries: up to 100-wide regular layers of a 2-element group. (At
128 wide, 2.1 M, a training step on a batch of 256 is still faster, but an agent's one-sample
forward pays the whole expansion: CartPole's DQN went from 1.23x to 1.40x plain per step.)"""

KRON_MAX_BASIS = 16
"""Largest ``k * b_out * b_in`` (basis elements times block size) of a block expanded the Kronecker
way: tiny blocks (scalars, signs, the regular representation of a 2-element group), whose dense
expansion is a matmul with an inner dimension of 1 or 2 followed by a transpose-copy."""


class Copies(NamedTuple):
    """``mult`` consecutive copies of the block representation ``rep``."""

    rep: Representation
    mult: int
    key: tuple

    @property
    def size(self) -> int:
        return self.rep.size * self.mult


def check_init_gain(init_gain) -> float:
    """``init_gain`` as a float, or a ``ValueError`` unless it is a finite number > 0."""
    if isinstance(init_gain, bool) or not isinstance(init_gain, (int, float)) or not (
        math.isfinite(init_gain) and init_gain > 0
    ):
        raise ValueError(f"init_gain must be a finite number > 0, got {init_gain!r}")
    return float(init_gain)


def check_group(group, name: str = "group") -> Group:
    return require_finite_group(group, name, needs="equivariant layers need a finite group",
                                hint="pass {name}.discretize(n) (EquivariantMLP does this for you)")


def _split_copies(rep: Representation) -> tuple[Representation, int]:
    """``(block, m)`` with ``rep = block + ... + block`` (m copies), the smallest block found."""
    n = rep.size
    idx = generator_indices(rep.group)
    gens = rep.matrices[idx]
    for b in range(1, n):
        if n % b:
            continue
        m = n // b
        first = gens[:, :b, :b]
        tiled = torch.einsum("pq,kab->kpaqb", torch.eye(m, dtype=gens.dtype), first)
        if torch.allclose(gens, tiled.reshape(gens.shape), atol=1e-9, rtol=0):
            block = Representation(rep.group, rep.matrices[:, :b, :b], name=rep.name, check=False)
            return block, m
    return rep, 1


def parse_fields(spec, group: Group, name: str) -> list[Copies]:
    """Normalise a :data:`RepSpec` to a list of fields, merging consecutive equal blocks."""
    items = [spec] if _is_item(spec) else spec
    if not isinstance(items, (list, tuple)) or len(items) == 0:
        raise TypeError(
            f"{name} must be a Representation, a (Representation, multiplicity) pair or a "
            f"non-empty list of those, got {type(spec).__name__}"
        )
    fields: list[Copies] = []
    for pos, item in enumerate(items):
        where = name if items is not spec else f"{name}[{pos}]"
        if not _is_item(item):
            raise TypeError(
                f"{where} must be a Representation or a (Representation, multiplicity) pair, "
                f"got {type(item).__name__}"
            )
        rep, mult = (item, 1) if isinstance(item, Representation) else item
        if isinstance(mult, bool) or not isinstance(mult, int) or mult < 1:
            raise ValueError(f"{where}: multiplicity must be an int >= 1, got {mult!r}")
        if not same_group(rep.group, group):
            raise ValueError(
                f"{where} ({rep.name}) is a representation of {rep.group!r}, but group is "
                f"{group!r}; build the representation from the same group"
            )
        block, copies = _split_copies(rep)
        key = rep_key(block)
        if fields and fields[-1].key == key:
            last = fields.pop()
            fields.append(Copies(last.rep, last.mult + mult * copies, key))
        else:
            fields.append(Copies(block, mult * copies, key))
    return fields


def _is_item(x) -> bool:
    return isinstance(x, Representation) or (
        isinstance(x, tuple) and len(x) == 2 and isinstance(x[0], Representation)
    )


def describe_fields(fields: list[Copies]) -> str:
    return " + ".join(f"{f.rep.name}" + (f"x{f.mult}" if f.mult > 1 else "") for f in fields)


def _explain_empty(in_fields, out_fields) -> None:
    """A layer with no equivariant map at all: ``ValueError`` when a representation is not a
    homomorphism (one built with ``check=False`` that should not have been: its "equivariant"
    maps are those of no group action), else a warning, since the layer can only output zeros."""
    import warnings

    for f in [*in_fields, *out_fields]:
        try:
            f.rep.check_homomorphism()
        except ValueError as exc:
            raise ValueError(f"no equivariant linear map exists because {f.rep.name!r} is not a "
                             f"representation of the group: {exc}") from None
    warnings.warn("no equivariant linear map between these representations: the layer has no "
                  "parameters and outputs zeros", stacklevel=3)


def _unit_entries(basis: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(basis / rms, rms)``: each ``(b_o, b_i)`` element scaled so that its nonzero entries
    have root-mean-square 1.

    Weight sharing as a CNN does it: a coefficient *is* the value of the entries it ties (for a
    permutation basis, exactly), so an optimiser step of size ``lr`` on a coefficient moves
    those entries by about ``lr``, as in ``nn.Linear``. With orthonormal elements, which spread
    unit norm over ``|G|`` entries, Adam would move each entry ``sqrt(|G|)`` times less and the
    layer would learn that much slower at the same learning rate.
    """
    flat = basis.reshape(basis.shape[0], -1)
    nnz = (flat.abs() > 1e-9 * flat.abs().amax(1, keepdim=True)).sum(1).clamp_min(1)
    rms = (flat.pow(2).sum(1) / nnz).sqrt()
    return basis / rms[:, None, None], rms


def cache_unusable(t: torch.Tensor) -> bool:
    """A tensor cached under ``torch.inference_mode()`` cannot enter autograd outside it."""
    return t.is_inference() and not torch.is_inference_mode_enabled()


class _Cached(torch.autograd.Function):
    """Returns the cached eval-mode weight and bias; gradients still reach the coefficients."""

    @staticmethod
    def forward(ctx, module, weight, bias, *params):
        ctx.module = module
        ctx.save_for_backward(*params)
        return weight.view_as(weight), bias.view_as(bias)

    @staticmethod
    def backward(ctx, grad_w, grad_b):
        params = ctx.saved_tensors
        with torch.enable_grad():
            leaves = [p.detach().requires_grad_() for p in params]
            w, b = ctx.module._expand(leaves)
            outs, grads = [w], [grad_w]
            if b.numel():
                outs.append(b)
                grads.append(grad_b)
            got = torch.autograd.grad(outs, leaves, grads, allow_unused=True)
        return (None, None, None, *got)


class EquivariantLinear(nn.Module):
    """Linear map commuting with the group action: :math:`f(\\rho_{in}(g) x) = \\rho_{out}(g) f(x)`.

    .. math:: f(x) = W x + b, \\qquad \\rho_{out}(g)\\, W = W \\rho_{in}(g), \\quad
              \\rho_{out}(g)\\, b = b \\quad \\forall g \\in G.

    The weight is :math:`W = \\sum_k c_k B_k` over an orthogonal basis of the equivariant maps,
    per pair of input/output blocks (copies of a block share one basis), each element scaled so
    its nonzero entries have RMS 1 (a coefficient is the value of the entries it ties, as in a
    CNN, so the layer learns at ``nn.Linear``'s pace under the same learning rate); the bias lies
    in the invariant subspace of ``out_rep``, scaled alike. Initialisation: in the orthonormal
    basis, :math:`c \\sim \\mathcal N(0, \\sigma^2)` with :math:`\\sigma^2 = b_{out} / \\sum_i
    m_i k_i` per output block, which makes the mean output variance equal the input variance
    (unit-variance, uncorrelated inputs), times ``init_gain``; bias zero.

    In training :attr:`weight` is rebuilt from the coefficients each call; in eval mode it is
    cached in a non-persistent buffer (so the state_dict is the same in both modes), rebuilt when
    a coefficient is changed in place (optimizer step, ``load_state_dict``) or on ``train()`` /
    ``eval()``. Changes through ``param.data`` are not seen: call ``train()`` after them.

    Args:
        group: a finite group (a continuous one raises ``ValueError``: discretize it).
        in_rep: a :class:`~torchsym.groups.Representation`, a ``(block, multiplicity)`` pair, or
            a list of those (their direct sum, in order). Direct sums of equal blocks are
            detected and solved once.
        out_rep: the same, for the output.
        bias: add an invariant bias.
        init_gain: scale of the initial coefficients: 1 (default) preserves the variance (a
            weight-entry variance of ``1 / fan_in``); :data:`TORCH_INIT_GAIN` gives
            ``nn.Linear``'s default ``1 / (3 fan_in)``, for a network that replaces a plain one
            and should start at its scales (the reference RL networks of :mod:`torchsym.models`).
        algorithm: one of :data:`ALGORITHMS` (default ``"auto"``): how the forward computes
            ``W x``. Every choice gives the same outputs, parameters and state_dict;
            ``"spectral"`` raises ``ValueError`` where it does not apply.

    Shapes: ``(..., in_rep.size) -> (..., out_rep.size)``.

    Example:
        >>> import torch
        >>> from torchsym.groups import Group, representations as reps
        >>> g = Group.dihedral(4)
        >>> layer = EquivariantLinear(g, reps.standard(g), (reps.regular(g), 4))
        >>> layer(torch.randn(10, 2)).shape
        torch.Size([10, 32])
        >>> type(layer.export()).__name__
        'Linear'
    """

    def __init__(
        self,
        group: Group,
        in_rep: RepSpec,
        out_rep: RepSpec,
        bias: bool = True,
        init_gain: float = 1.0,
        algorithm: str = "auto",
    ):
        super().__init__()
        self.group = check_group(group)
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
        if not isinstance(bias, bool):
            raise TypeError(f"bias must be a bool, got {type(bias).__name__}")
        self.init_gain = check_init_gain(init_gain)
        self.in_fields = parse_fields(in_rep, self.group, "in_rep")
        self.out_fields = parse_fields(out_rep, self.group, "out_rep")
        self.in_features = sum(f.size for f in self.in_fields)
        self.out_features = sum(f.size for f in self.out_fields)
        self.use_bias = bias
        self.coeffs = nn.ParameterList()
        self.bias_coeffs = nn.ParameterList()
        # one entry per (out field, in field): None or (param index, form, basis buffer, the
        # expansion's buffer: the basis itself for form "dense", its Kronecker form for "kron")
        self._plan: list[list[tuple | None]] = []
        self._bias_plan: list[tuple | None] = []
        names: dict[tuple, str] = {}
        for j, fo in enumerate(self.out_fields):
            row = []
            for fi in self.in_fields:
                basis = equivariant_basis(fi.rep, fo.rep)
                if basis.shape[0] == 0:
                    row.append(None)
                    continue
                prefix, form, expansion = self._basis_buffers(names, (fi.key, fo.key), basis, fo.mult, fi.mult)
                self.coeffs.append(nn.Parameter(torch.empty(fo.mult, fi.mult, basis.shape[0])))
                row.append((len(self.coeffs) - 1, form, prefix, expansion))
            self._plan.append(row)
            inv = invariant_basis(fo.rep) if bias else torch.zeros(0, fo.rep.size)
            if inv.shape[0]:
                inv = _unit_entries(inv[:, None, :])[0][:, 0, :]
                self.register_buffer(f"bias_basis{j}", inv.float(), persistent=False)
                self.bias_coeffs.append(nn.Parameter(torch.zeros(fo.mult, inv.shape[0])))
                self._bias_plan.append((len(self.bias_coeffs) - 1, f"bias_basis{j}"))
            else:
                self._bias_plan.append(None)
        if not self.coeffs and not self.bias_coeffs:
            _explain_empty(self.in_fields, self.out_fields)
        self.register_buffer("_anchor", torch.zeros(()), persistent=False)
        self.register_buffer("_weight_cache", None, persistent=False)
        self.register_buffer("_bias_cache", None, persistent=False)
        self._cache_version: tuple | None = None
        # the common layer (one in field, one out field, a bias only where one is wanted) skips
        # the general loops of _expand: (form, expansion buffer, in_size, bias buffer or None)
        self._single = None
        if len(self.in_fields) == len(self.out_fields) == 1 and self._plan[0][0] is not None and (
                (self._bias_plan[0] is not None) == bias):
            e = self._plan[0][0]
            self._single = (e[1], e[3], self.in_fields[0].size, self._bias_plan[0][1] if bias else None)
        self._spectral = self._plan_spectral(algorithm)
        self._spectral_cache: tuple | None = None  # (version, weights, bias) in eval mode
        self.algorithm = "spectral" if self._spectral else "dense"
        self.reset_parameters()

    def _plan_spectral(self, algorithm: str) -> tuple | None:
        """``(runs, block buffer names)`` of the spectral form, or ``None`` for the dense one."""
        dense = self.out_features * self.in_features
        if algorithm == "dense" or (algorithm == "auto" and dense < SPECTRAL_MIN_MACS):
            return None
        why = None
        if len(self.in_fields) != 1 or len(self.out_fields) != 1:
            why = "in_rep and out_rep must each be copies of a single representation"
        elif self.in_fields[0].key != self.out_fields[0].key:
            why = "in_rep and out_rep must be copies of the same representation"
        elif self._plan[0][0] is None:
            why = "the layer has no equivariant weight"
        plan = None
        if why is None:
            rep = self.in_fields[0].rep
            found = isotypic_basis(rep)
            if found is None:
                why = f"{rep.name} is not orthogonal"
            elif len(found[1]) < 2:
                why = f"{rep.name} has a single isotypic component (nothing to split)"
            else:
                plan = spectral_plan(rep, self.get_buffer(self._plan[0][0][2]))
                if plan is None:
                    why = f"the basis is not block diagonal in the isotypic basis of {rep.name}"
        if why is not None:
            if algorithm == "spectral":
                raise ValueError(f"algorithm='spectral' does not apply: {why}")
            return None
        mo, mi = self.out_fields[0].mult, self.in_fields[0].mult
        if algorithm == "auto" and 2 * plan.macs_per_sample(mo, mi) > dense:
            return None
        self.register_buffer("spectral_q", plan.q.float(), persistent=False)
        names = []
        for j, block in enumerate(plan.blocks):
            names.append(f"spectral_block{j}")
            self.register_buffer(names[-1], block.float(), persistent=False)
        return plan.runs, tuple(names)

    def _basis_buffers(self, names: dict, key: tuple, basis: torch.Tensor, mo: int, mi: int) -> tuple[str, str, str]:
        """Register the ``(k, b_out, b_in)`` block basis once per block pair; ``(its name, the
        form of the expansion, the name of the expansion's buffer)``.

        ``"dense"``: a ``(m_o m_i, k) @ (k, b_o b_i)`` matmul, then a transpose-copy into the
        ``(o a, i b)`` layout (a gather of the nonzeros of permutation-like bases was tried and is
        slower in a training step: its backward is a scatter-add). ``"kron"``, for tiny blocks
        (:data:`KRON_MAX_BASIS`) up to :data:`KRON_MAX_MACS`: one ``(m_o, m_i k) @ (m_i k, b_o m_i
        b_i)`` matmul against ``E[(i, k), (a, i', b)] = delta_{i i'} B[k, a, b]``, which lands in
        the layout directly. It does ``m_i`` times the arithmetic, in one well-shaped kernel
        instead of a degenerate one and a copy (forward and backward). Measured
        (``benchmarks/layers_speed.py``, a training step of a hidden block, one thread): D1 at 64
        and 128 wide 1.27x / 1.16x plain against the dense form's 1.45x / 1.38x; for D4 and D8
        blocks (``k b_o b_i`` = 512, 4096) it ties at 64 wide and loses at 128. Its arithmetic
        does not shrink with the batch, hence the cap :data:`KRON_MAX_MACS`.
        """
        if key not in names:
            prefix = f"basis{len(names)}"
            names[key] = prefix
            scaled, rms = _unit_entries(basis)
            self.register_buffer(prefix, scaled.float(), persistent=False)
            self.register_buffer(f"{prefix}_rms", rms.float(), persistent=False)
        prefix = names[key]
        k, bo, bi = basis.shape
        if k * bo * bi > KRON_MAX_BASIS or mo * mi * mi * k * bo * bi > KRON_MAX_MACS:
            return prefix, "dense", prefix
        name = f"{prefix}_kron{mi}"
        if name not in dict(self.named_buffers(recurse=False)):
            scaled = self.get_buffer(prefix)
            kron = scaled.new_zeros(mi, k, bo, mi, bi)
            idx = torch.arange(mi)
            kron[idx, :, :, idx, :] = scaled
            self.register_buffer(name, kron.reshape(mi * k, bo * mi * bi), persistent=False)
        return prefix, "kron", name

    def reset_parameters(self) -> None:
        """Closed-form variance-preserving init of the coefficients, times ``init_gain``; zero bias."""
        with torch.no_grad():
            for j, (fo, row) in enumerate(zip(self.out_fields, self._plan)):
                total = sum(
                    fi.mult * self.coeffs[entry[0]].shape[-1]
                    for fi, entry in zip(self.in_fields, row)
                    if entry is not None
                )
                for entry in row:
                    if entry is not None:  # sigma for the orthonormal basis, times its rms
                        rms = self.get_buffer(f"{entry[2]}_rms")
                        std = self.init_gain * math.sqrt(fo.rep.size / total)
                        self.coeffs[entry[0]].normal_(0.0, std).mul_(rms)
            for p in self.bias_coeffs:
                p.zero_()
        self._weight_cache = None

    # --------------------------------------------------------------- weight expansion

    def _params(self) -> list[torch.Tensor]:
        children = internals.child_dict(self)  # the eval path's lookups: see internals.py
        return [*internals.own_parameters(children["coeffs"]), *internals.own_parameters(children["bias_coeffs"])]

    def _block(self, coeff: torch.Tensor, form: str, name: str, in_size: int) -> torch.Tensor:
        """``(m_o b_o, m_i b_i)`` weight block: ``W[o a, i b] = sum_k c[o, i, k] B[k, a, b]``;
        ``in_size = m_i b_i``."""
        mo, mi, k = coeff.shape
        basis = internals.buffer_dict(self)[name]
        if form == "kron":  # basis: (m_i k, b_o m_i b_i)
            return torch.mm(coeff.reshape(mo, mi * k), basis).view(-1, in_size)
        _, bo, bi = basis.shape
        w = coeff.reshape(mo * mi, k) @ basis.reshape(k, bo * bi)
        return w.view(mo, mi, bo, bi).transpose(1, 2).reshape(mo * bo, mi * bi)

    def _expand(self, params: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """``(weight (out, in), bias (out,) or empty)`` from the coefficient tensors."""
        single = self._single
        if single is not None:  # one block and its bias: the loops below are most of a small layer's call
            form, name, in_size, bias_name = single
            w = self._block(params[0], form, name, in_size)
            return w, (params[1] @ internals.buffer_dict(self)[bias_name]).view(-1) if bias_name else self._anchor.new_zeros(0)
        coeffs, bias_coeffs = params[: len(self.coeffs)], params[len(self.coeffs) :]
        like = coeffs[0] if coeffs else self._anchor
        rows = []
        for fo, row in zip(self.out_fields, self._plan):
            blocks = [
                self._block(coeffs[e[0]], e[1], e[3], fi.size)
                if e is not None
                else like.new_zeros(fo.size, fi.size)
                for fi, e in zip(self.in_fields, row)
            ]
            rows.append(blocks[0] if len(blocks) == 1 else torch.cat(blocks, 1))
        weight = rows[0] if len(rows) == 1 else torch.cat(rows, 0)
        return weight, self._bias_vector(bias_coeffs, like)

    def _bias_vector(self, bias_coeffs: list[torch.Tensor], like: torch.Tensor) -> torch.Tensor:
        """``(out_features,)`` bias, or an empty tensor with ``bias=False``."""
        if not self.use_bias:
            return like.new_zeros(0)
        parts = []
        for fo, e in zip(self.out_fields, self._bias_plan):
            if e is None:
                parts.append(like.new_zeros(fo.size))
            else:
                parts.append((bias_coeffs[e[0]] @ internals.buffer_dict(self)[e[1]]).reshape(-1))
        return parts[0] if len(parts) == 1 else torch.cat(parts)

    def _weights(self) -> tuple[torch.Tensor, torch.Tensor | None]:
        params = self._params()
        if self.training:
            w, b = self._expand(params)
        else:
            version = internals.version_key(params)
            buffers = internals.buffer_dict(self)
            w, b = buffers["_weight_cache"], buffers["_bias_cache"]
            if w is None or version != self._cache_version or cache_unusable(w):
                with torch.no_grad():
                    w, b = self._expand(params)
                buffers["_weight_cache"], buffers["_bias_cache"] = w, b
                self._cache_version = version
            if torch.is_grad_enabled() and any(p.requires_grad for p in params):
                w, b = _Cached.apply(self, w, b, *params)
        return w, (b if self.use_bias else None)

    @property
    def weight(self) -> torch.Tensor:
        """``(out_features, in_features)`` equivariant weight."""
        return self._weights()[0]

    @property
    def bias(self) -> torch.Tensor | None:
        """``(out_features,)`` invariant bias, or ``None`` with ``bias=False``."""
        return self._weights()[1]

    def train(self, mode: bool = True) -> EquivariantLinear:
        self._weight_cache, self._bias_cache, self._cache_version = None, None, None
        self._spectral_cache = None
        return super().train(mode)

    # --------------------------------------------------------------- forward, export

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not isinstance(x, torch.Tensor):
            raise TypeError(f"x must be a torch.Tensor, got {type(x).__name__} (torch.as_tensor converts an array)")
        if x.dim() == 0 or x.shape[-1] != self.in_features:
            raise ValueError(
                f"x must have last dimension in_rep.size={self.in_features}, "
                f"got shape {tuple(x.shape)}"
            )
        if self._spectral is not None:
            return self._forward_spectral(x)
        w, b = self._weights()
        return F.linear(x, w, b)

    def _forward_spectral(self, x: torch.Tensor) -> torch.Tensor:
        """The spectral form; in eval mode its per-component weights are cached like the dense
        weight (rebuilt when a coefficient changes), unless gradients are wanted."""
        runs, names = self._spectral
        buffers = internals.buffer_dict(self)
        params = self._params()
        coeff = params[0]
        if self.training or (torch.is_grad_enabled() and any(p.requires_grad for p in params)):
            weights = spectral_weights(coeff, [buffers[n] for n in names])
            bias = self._bias_vector(params[1:], coeff)
        else:
            version = internals.version_key(params)
            hit = self._spectral_cache
            if hit is None or hit[0] != version or cache_unusable(hit[1][0]):
                with torch.no_grad():
                    hit = (version, spectral_weights(coeff, [buffers[n] for n in names]),
                           self._bias_vector(params[1:], coeff))
                self._spectral_cache = hit
            weights, bias = hit[1], hit[2]
        y = spectral_apply(x.reshape(-1, self.in_features), weights, buffers["spectral_q"], runs)
        if self.use_bias:
            y = y + bias
        return y.reshape(*x.shape[:-1], self.out_features)

    def export(self) -> nn.Linear:
        """A plain ``nn.Linear`` with the same outputs (same device and dtype)."""
        with torch.no_grad():
            w, b = self._expand(self._params())
            out = nn.Linear(
                self.in_features, self.out_features, bias=self.use_bias, device=w.device,
                dtype=w.dtype,
            )
            out.weight.copy_(w)
            if self.use_bias:
                out.bias.copy_(b)
        return out

    def extra_repr(self) -> str:
        return (
            f"group={self.group.name}, in_rep={describe_fields(self.in_fields)} "
            f"({self.in_features}), out_rep={describe_fields(self.out_fields)} "
            f"({self.out_features}), bias={self.use_bias}, algorithm={self.algorithm}"
        )
