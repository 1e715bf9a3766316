"""Specification of torchsym.groups.representations: exact homomorphisms of finite groups."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchsym.groups import ContinuousGroupError, Group, Representation
from torchsym.groups import representations as reps
from torchsym.transforms import rotation_3d

F64 = torch.float64


def cube_rotations() -> Group:
    z = rotation_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 2])
    diag = rotation_3d(torch.tensor([1, 1, 1.0], dtype=F64), [2 * math.pi / 3])
    return Group.from_matrices(torch.cat([z, diag]))


GROUPS = {"C5": Group.cyclic(5), "D4": Group.dihedral(4), "O": cube_rotations()}


BUILDERS = {
    "standard": reps.standard,
    "trivial3": lambda g: reps.trivial(g, 3),
    "det": reps.det,
    "regular": reps.regular,
    "permutation": lambda g: reps.permutation(g, group_inverse_right_action(g)),
    "direct-sum": lambda g: reps.direct_sum(reps.standard(g), reps.det(g), reps.trivial(g)),
    "tensor-product": lambda g: reps.tensor_product(reps.standard(g), reps.standard(g)),
    "add-operator": lambda g: reps.standard(g) + reps.det(g),
    "from-callable": lambda g: reps.from_callable(
        g, lambda m: torch.kron(m, torch.linalg.det(m).reshape(1, 1))
    ),
}


def group_inverse_right_action(group: Group) -> torch.Tensor:
    """pi_g(h) = h g^-1: a permutation action different from the left-regular one."""
    table, inv = group.cayley_table(), group.inverses
    return table[:, inv].T.contiguous()


@pytest.mark.parametrize("builder", BUILDERS.values(), ids=BUILDERS.keys())
@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
def test_representation_is_a_homomorphism(group, builder):
    rho = builder(group)
    m = rho.matrices
    table = group.cayley_table()
    lhs = m[:, None] @ m[None]
    assert torch.allclose(lhs, m[table], atol=1e-10)
    assert rho.check_homomorphism() < 1e-10


def test_regular_representation_of_d4_is_8x8_permutation_matrices():
    rho = reps.regular(Group.dihedral(4))
    m = rho.matrices
    assert m.shape == (8, 8, 8)
    assert set(m.unique().tolist()) == {0.0, 1.0}
    assert torch.equal(m.sum(1), torch.ones(8, 8, dtype=F64))
    assert torch.equal(m.sum(2), torch.ones(8, 8, dtype=F64))


def test_regular_representation_maps_e_h_to_e_gh():
    g = Group.dihedral(3)
    rho, table = reps.regular(g), g.cayley_table()
    assert torch.equal(rho(4)[:, 2], torch.nn.functional.one_hot(table[4, 2], 6).to(F64))


def test_regular_character_is_order_at_identity_and_zero_elsewhere():
    chi = reps.regular(Group.dihedral(4)).character
    assert chi.tolist() == [8.0] + [0.0] * 7


def test_det_is_the_sign_of_each_element():
    assert reps.det(Group.dihedral(2)).matrices.flatten().tolist() == [1.0, 1.0, -1.0, -1.0]


def test_standard_representation_of_an_element_given_as_a_matrix():
    g = Group.dihedral(4)
    assert torch.equal(reps.standard(g)(g.elements[5]), g.elements[5])


def test_direct_sum_is_block_diagonal():
    g = Group.dihedral(4)
    rho = reps.standard(g) + reps.det(g)
    assert rho.size == 3
    assert torch.equal(rho.matrices[:, :2, :2], g.elements)
    assert torch.equal(rho.matrices[:, 2:, :2], torch.zeros(8, 1, 2, dtype=F64))


def test_tensor_product_has_the_product_dimension():
    g = GROUPS["O"]
    assert reps.tensor_product(reps.standard(g), reps.regular(g)).size == 3 * 24


def test_non_homomorphic_permutation_is_rejected():
    g = Group.dihedral(4)
    perms = torch.arange(3).expand(8, 3).clone()
    perms[1] = torch.tensor([1, 0, 2])
    with pytest.raises(ValueError, match="perms is not a homomorphism"):
        reps.permutation(g, perms)


def test_row_that_is_not_a_permutation_is_rejected():
    perms = torch.arange(3).expand(5, 3).clone()
    perms[2] = torch.tensor([0, 0, 1])
    with pytest.raises(ValueError, match=r"perms\[2\] = \[0, 0, 1\] is not a permutation of 0..2"):
        reps.permutation(Group.cyclic(5), perms)


def test_permutation_with_the_wrong_number_of_rows_is_rejected():
    with pytest.raises(ValueError, match=r"perms must have shape \(\|G\|=5, n\), got \(4, 3\)"):
        reps.permutation(Group.cyclic(5), torch.zeros(4, 3, dtype=torch.long))


def test_float_permutations_are_rejected():
    with pytest.raises(TypeError, match="perms must hold integers"):
        reps.permutation(Group.cyclic(2), torch.zeros(2, 1))


def test_transpose_is_not_a_representation_of_a_non_abelian_group():
    def transpose(m):
        return m.T

    with pytest.raises(ValueError, match="fn 'transpose' does not define a representation"):
        reps.from_callable(Group.dihedral(4), transpose)


def test_callable_returning_inconsistent_shapes_is_rejected():
    with pytest.raises(ValueError, match="fn 'grow' must return shape"):
        reps.from_callable(
            Group.cyclic(3), lambda m: torch.eye(int(m[0, 0] < 0.9) + 1), name="grow"
        )


def test_direct_sum_of_different_groups_is_rejected():
    with pytest.raises(ValueError, match="direct_sum: representation 1 .* need the same group"):
        reps.direct_sum(reps.standard(Group.cyclic(4)), reps.standard(Group.dihedral(2)))


def test_direct_sum_of_equal_groups_built_twice_is_allowed():
    rho = reps.direct_sum(reps.standard(Group.dihedral(3)), reps.det(Group.dihedral(3)))
    assert rho.size == 3


def test_representation_of_a_continuous_group_points_to_discretize():
    with pytest.raises(ContinuousGroupError, match=r"O\(2\) is continuous.*discretize\(n\)"):
        reps.standard(Group.o2())


def test_matrices_of_the_wrong_count_are_rejected():
    with pytest.raises(
        ValueError, match=r"matrices must have shape \(\|G\|=4, n, n\), got \(3, 2, 2\)"
    ):
        Representation(Group.cyclic(4), torch.zeros(3, 2, 2))


def test_explicit_non_homomorphic_matrices_are_rejected():
    g = Group.dihedral(4)
    with pytest.raises(
        ValueError, match=r"rho is not a homomorphism: rho\(g\d+\) rho\(g\d+\) != rho"
    ):
        Representation(g, g.elements.transpose(1, 2))


def test_matrices_whose_identity_image_is_not_identity_are_rejected():
    g = Group.cyclic(4)
    with pytest.raises(ValueError, match=r"rho\(identity\) is not the identity"):
        Representation(g, 2 * g.elements)


def test_call_rejects_an_index_out_of_range():
    with pytest.raises(IndexError, match=r"element index must be in \[0, 5\)"):
        reps.standard(Group.cyclic(5))(5)


def test_repr_names_the_group_and_size():
    assert (
        repr(reps.regular(Group.dihedral(4)))
        == "Representation(name='regular', group='D4', size=8)"
    )


@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 7), dihedral=st.booleans(), dim=st.sampled_from([2, 3]))
def test_tensor_and_direct_sums_of_random_groups_are_homomorphisms(n, dihedral, dim):
    g = Group.dihedral(n, dim=dim) if dihedral else Group.cyclic(n, dim=dim)
    rho = reps.tensor_product(reps.standard(g) + reps.det(g), reps.regular(g))
    assert rho.check_homomorphism() < 1e-10
