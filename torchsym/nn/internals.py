"""The torch internals the equivariant layers read, all in one place, and why.

A layer's eval-mode forward is a cache lookup and one ``F.linear``; at the batch sizes of acting
in RL (one observation) it costs about as much as ``nn.Linear`` only if the lookup itself is a
few dictionary reads. Torch's public accessors put a ``Module.__getattr__`` (a buffer),
a ``Module.__setattr__`` (storing the cached weight in its buffer slot) or a generator (the
parameters of a ``ParameterList``) in that path, so the layers use the dictionaries behind them.
``benchmarks/layers_speed.py`` measures the gain by swapping these functions for the public
accessors (its "torch internals" table in BENCHMARKS.md); nothing else in torchsym touches a
private torch attribute.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["buffer_dict", "child_dict", "own_parameters", "version_key"]


def buffer_dict(module: nn.Module) -> dict[str, torch.Tensor | None]:
    """The module's own buffers by name, readable and writable (``module._buffers``): a write
    replaces the buffer as ``register_buffer`` would, so ``.to()`` and ``state_dict`` still see it."""
    return module._buffers


def child_dict(module: nn.Module) -> dict[str, nn.Module | None]:
    """The module's direct submodules by name (``module._modules``)."""
    return module._modules


def own_parameters(module: nn.Module) -> list[nn.Parameter]:
    """The module's own parameters in registration order (``module._parameters``): a
    ``ParameterList``'s elements without its iterator."""
    return list(module._parameters.values())


def version_key(params: list[torch.Tensor]) -> tuple:
    """What an eval-mode cache is keyed on: each parameter's in-place version counter and its
    storage. Torch has no public version counter; an optimiser step or ``copy_`` bumps it, a
    ``.to()`` or ``load_state_dict`` into new storage changes the pointer."""
    return tuple((p._version, p.data_ptr()) for p in params)
