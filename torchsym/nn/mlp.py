"""An equivariant multilayer perceptron with regular-representation hidden channels."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import nn

from torchsym.groups import representations as reps
from torchsym.groups.group import Group
from torchsym.nn.linear import (
    EquivariantLinear,
    RepSpec,
    check_group,
    check_init_gain,
)

__all__ = ["EquivariantMLP"]


class EquivariantMLP(nn.Module):
    """Stack of :class:`~torchsym.nn.EquivariantLinear` layers and pointwise activations.

    Hidden features are ``c = ceil(width / |G|)`` copies of the regular representation, which
    permutes coordinates, so any pointwise activation :math:`\\sigma` commutes with it:
    :math:`\\sigma(\\rho_{reg}(g) h) = \\rho_{reg}(g) \\sigma(h)`. The network therefore satisfies

    .. math:: f(\\rho_{in}(g)\\, x) = \\rho_{out}(g)\\, f(x) \\quad \\forall g \\in G.

    A continuous group (SO(2), O(2), Cinfv, ...) is replaced by ``group.discretize(n)`` (SO(2) ->
    C_n, O(2) -> D_n): the network is exactly equivariant to that finite subgroup only.
    :attr:`group` is the group actually used; build ``in_rep`` / ``out_rep`` from it.

    In eval mode under ``torch.no_grad()`` (acting, evaluation) the network checks its
    parameters' versions once and applies each layer's cached weight with ``F.linear``, so it
    costs what the exported plain network costs; forward hooks on the layers, a layer put in
    training mode on its own, or enabled gradients take the ordinary per-layer path.

    Args:
        group: a finite or continuous group.
        in_rep: input representation (default: the standard one, ``group.dim`` features).
        out_rep: output representation (default: trivial, one invariant feature).
        hidden: widths of the hidden layers (each rounded up to a multiple of ``|G|``).
        activation: a module class (or factory) called once per hidden layer.
        n: rotations kept when discretizing a continuous group.
        init_gain: passed to every :class:`~torchsym.nn.EquivariantLinear` (1: variance
            preserving; :data:`~torchsym.nn.linear.TORCH_INIT_GAIN`: ``nn.Linear``'s scale).

    Example:
        >>> import torch
        >>> from torchsym.groups import Group
        >>> mlp = EquivariantMLP(Group.dihedral(4), hidden=(32, 32))
        >>> mlp(torch.randn(5, 2)).shape
        torch.Size([5, 1])
        >>> len(mlp.export())
        5
    """

    def __init__(
        self,
        group: Group,
        in_rep: RepSpec | None = None,
        out_rep: RepSpec | None = None,
        hidden: Sequence[int] = (128, 128),
        activation: Callable[[], nn.Module] = nn.ReLU,
        n: int = 8,
        init_gain: float = 1.0,
    ):
        super().__init__()
        if not isinstance(group, Group):
            raise TypeError(f"group must be a torchsym Group, got {type(group).__name__}")
        if not group.is_finite:
            group = group.discretize(n)
        self.group = check_group(group)
        hidden = tuple(hidden)
        for i, w in enumerate(hidden):
            if isinstance(w, bool) or not isinstance(w, int) or w < 1:
                raise ValueError(f"hidden[{i}] must be an int >= 1, got {w!r}")
        init_gain = check_init_gain(init_gain)
        if not callable(activation):
            raise TypeError(f"activation must be a module class or factory, got {activation!r}")
        self.in_rep = reps.standard(group) if in_rep is None else in_rep
        self.out_rep = reps.trivial(group) if out_rep is None else out_rep
        regular = reps.regular(group)
        specs = [self.in_rep] + [(regular, math.ceil(w / group.order)) for w in hidden]
        specs.append(self.out_rep)
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(zip(specs[:-1], specs[1:])):
            layers.append(EquivariantLinear(group, a, b, init_gain=init_gain))
            if i < len(hidden):
                layers.append(activation())
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        if not isinstance(x, torch.Tensor):
            raise TypeError(f"x must be a torch.Tensor, got {type(x).__name__} (torch.as_tensor converts an array)")
        # each layer caches its weight in eval mode; hooks on the layers run as on any module
        return self.net(x)

    def export(self) -> nn.Sequential:
        """``nn.Sequential`` of plain ``nn.Linear`` layers and the same activation modules."""
        return nn.Sequential(
            *[m.export() if isinstance(m, EquivariantLinear) else m for m in self.net]
        )
