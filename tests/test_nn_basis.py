"""Specification of torchsym.nn.basis: exact orthonormal bases of equivariant maps."""

from __future__ import annotations

import pytest
import torch

from torchsym.groups import Group, Representation
from torchsym.groups import representations as reps
from torchsym.nn import (
    clear_basis_cache,
    equivariant_basis,
    equivariant_basis_blocks,
    hom_dimension,
    invariant_basis,
)
from torchsym.nn.basis import _cache_len

F64 = torch.float64


def d2h() -> Group:
    return Group.from_matrices(torch.stack([torch.diag(torch.tensor(s, dtype=F64)) for s in
                                            ([-1, 1, 1], [1, -1, 1], [1, 1, -1])]))


GROUPS = {
    **{f"C{n}": Group.cyclic(n) for n in (1, 2, 3, 4, 6, 8)},
    **{f"D{n}": Group.dihedral(n) for n in (1, 2, 3, 4, 6)},
    "SO2/8": Group.so2().discretize(8),
    "O2/8": Group.o2().discretize(8),
    "D2h": d2h(),
    "Oh": Group.octahedral(),
}

REPS = {
    "standard": reps.standard,
    "regular": reps.regular,
    "det": reps.det,
    "trivial": reps.trivial,
    "std+det": lambda g: reps.standard(g) + reps.det(g),
}


_BUILT: dict = {}


def built(group_id: str, rep_name: str):
    """Each representation of each test group built once (regular(Oh) is not free)."""
    if (group_id, rep_name) not in _BUILT:
        _BUILT[group_id, rep_name] = REPS[rep_name](GROUPS[group_id])
    return _BUILT[group_id, rep_name]


def conjugated_standard(g: Group) -> Representation:
    """A non-orthogonal representation: S g S^-1 with a fixed shear S."""
    d = g.dim
    s = torch.eye(d, dtype=F64) + torch.triu(torch.full((d, d), 0.7, dtype=F64), 1)
    return Representation(g, s @ g.elements @ torch.linalg.inv(s), name="sheared")


def equivariance_error(basis: torch.Tensor, rep_in, rep_out) -> float:
    """max over ALL elements and basis maps of |rho_out(g) B - B rho_in(g)|."""
    lhs = rep_out.matrices[:, None] @ basis[None]
    rhs = basis[None] @ rep_in.matrices[:, None]
    return float((lhs - rhs).abs().max()) if basis.numel() else 0.0


def span_projector(basis: torch.Tensor) -> torch.Tensor:
    flat = basis.flatten(1)
    q, _ = torch.linalg.qr(flat.T)
    return q @ q.T


@pytest.mark.parametrize("gid", GROUPS)
def test_dimension_is_the_character_inner_product(gid):
    group = GROUPS[gid]
    for a_name in REPS:
        for b_name in REPS:
            rep_in, rep_out = built(gid, a_name), built(gid, b_name)
            basis = equivariant_basis(rep_in, rep_out)
            chars = float((rep_in.character * rep_out.character).sum()) / group.order
            assert basis.shape == (round(chars), rep_out.size, rep_in.size), (a_name, b_name)
            assert hom_dimension(rep_in, rep_out) == round(chars)


@pytest.mark.parametrize("gid", GROUPS)
def test_basis_is_orthonormal_and_equivariant_for_every_element(gid):
    for a_name in REPS:
        for b_name in REPS:
            rep_in, rep_out = built(gid, a_name), built(gid, b_name)
            basis = equivariant_basis(rep_in, rep_out)
            flat = basis.flatten(1)
            assert torch.allclose(flat @ flat.T, torch.eye(flat.shape[0], dtype=F64), atol=1e-10)
            assert equivariance_error(basis, rep_in, rep_out) < 1e-10


SMALL = {k: GROUPS[k] for k in ("C3", "C4", "D3", "D4", "D2h")}


@pytest.mark.parametrize("group", SMALL.values(), ids=SMALL.keys())
@pytest.mark.parametrize("pair", [("regular", "regular"), ("standard", "regular"),
                                  ("std+det", "std+det"), ("sheared", "regular")])
def test_all_solvers_span_the_same_space(group, pair):
    build = {**REPS, "sheared": conjugated_standard}
    rep_in, rep_out = build[pair[0]](group), build[pair[1]](group)
    methods = ["nullspace", "reynolds"]
    if pair == ("regular", "regular"):
        methods.append("orbits")
    bases = [equivariant_basis(rep_in, rep_out, method=m) for m in methods]
    for basis in bases:
        assert equivariance_error(basis, rep_in, rep_out) < 1e-9
    for basis in bases[1:]:
        assert basis.shape == bases[0].shape
        assert torch.allclose(span_projector(basis), span_projector(bases[0]), atol=1e-9)


@pytest.mark.parametrize("group", [GROUPS["D4"], GROUPS["Oh"]], ids=["D4", "Oh"])
def test_non_abelian_reynolds_uses_the_inverse(group):
    # non-orthogonal rho: rho(g)^-1 != rho(g)^T, and g h != h g; a basis from the wrong average
    # (rho_out(g) W rho_in(g)) fails the constraint on the non-commuting elements.
    sheared = conjugated_standard(group)
    basis = equivariant_basis(sheared, reps.standard(group), method="reynolds")
    assert basis.shape[0] == hom_dimension(sheared, reps.standard(group)) >= 1
    assert equivariance_error(basis, sheared, reps.standard(group)) < 1e-9


def test_invariant_basis_holds_the_fixed_vectors():
    g = GROUPS["D4"]
    inv = invariant_basis(reps.regular(g))
    assert inv.shape == (1, 8)
    assert torch.allclose(inv.abs(), torch.full((1, 8), 8**-0.5, dtype=F64))
    assert invariant_basis(reps.standard(g)).shape == (0, 2)


def test_blocks_tile_one_solve_into_the_direct_sum_basis():
    g = GROUPS["D3"]
    std, reg = reps.standard(g), reps.regular(g)
    tiled = equivariant_basis_blocks(std, 2, reg, 3)
    full = equivariant_basis(std + std, reg + reg + reg, method="nullspace")
    assert tiled.shape == full.shape == (2 * 3 * 2, 18, 4)
    flat = tiled.flatten(1)
    assert torch.allclose(flat @ flat.T, torch.eye(flat.shape[0], dtype=F64), atol=1e-12)
    assert torch.allclose(span_projector(tiled), span_projector(full), atol=1e-9)


def test_octahedral_regular_block_is_cached():
    # (its speed is measured in benchmarks/layers_speed.py, not asserted here)
    g = GROUPS["Oh"]
    reg, reg2 = reps.regular(g), reps.regular(g)
    clear_basis_cache()
    basis = equivariant_basis(reg, reg)
    assert basis.shape == (48, 48, 48)
    cached = _cache_len()
    assert cached >= 1
    again = equivariant_basis(reg2, reg2)  # other objects, same key: a cache hit
    assert _cache_len() == cached and torch.equal(again, basis)


def test_reps_of_different_groups_are_rejected():
    with pytest.raises(ValueError, match="rep_out"):
        equivariant_basis(reps.standard(GROUPS["D4"]), reps.standard(GROUPS["C4"]))
    with pytest.raises(ValueError, match="method"):
        equivariant_basis(reps.det(GROUPS["D4"]), reps.det(GROUPS["D4"]), method="svd")
