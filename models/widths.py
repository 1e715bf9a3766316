"""The hidden widths of an agent's networks, by variant.

**Widths.** Every variant's hidden widths are rounded up to a multiple of ``|G|``
(:func:`hidden_widths`) so that an equivariant layer's regular channels fill them exactly. By
default (``equivariant_width="same"``) the equivariant networks get plain's widths: equal
activations and equal forward cost once the weights are expanded, and about ``1/|G|`` of the
free parameters of a plain layer (regular to regular), which is the point of weight sharing.
``equivariant_width="matched"`` (:func:`variant_widths`) widens the equivariant layers by
``sqrt(|G|)`` (4x for D8) to about plain's parameter count, at about ``|G|`` times the arithmetic
of a hidden layer; the benchmark reports both counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["WIDTHS", "check_width_rule", "hidden_widths", "variant_widths"]

WIDTHS = ("same", "matched")
"""Width rules of the equivariant networks (``equivariant_width`` of the agent configs)."""


def check_width_rule(rule) -> None:
    """``ValueError`` unless ``rule`` is one of :data:`WIDTHS` (the ``equivariant_width`` setting)."""
    if rule not in WIDTHS:
        raise ValueError(f"equivariant_width must be one of {WIDTHS}, got {rule!r}")


def hidden_widths(hidden: Sequence[int], order: int, rule: str = "same") -> tuple[int, ...]:
    """Each width rounded up to a multiple of the group order ``order``.

    ``rule="matched"`` first multiplies it by ``sqrt(order)``: a layer between ``w / |G|`` regular
    channels holds ``w**2 / |G|`` coefficients, so ``w * sqrt(|G|)`` neurons give about the
    parameter count of a plain ``w``-wide layer (and about ``|G|`` times its arithmetic).
    """
    check_width_rule(rule)
    scale = math.sqrt(order) if rule == "matched" else 1.0
    return tuple(int(math.ceil(w * scale / order - 1e-9) * order) for w in hidden)


def variant_widths(hidden: Sequence[int], order: int, variant: str, rule: str) -> tuple[int, ...]:
    """The hidden widths of an agent variant: ``rule`` applies to the equivariant networks only."""
    check_width_rule(rule)
    return hidden_widths(hidden, order, rule if variant == "equivariant" else "same")
