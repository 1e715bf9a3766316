"""Specification of torchsym.groups.Group: construction, snapping, closure, names, I/O."""

from __future__ import annotations

import json
import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from torchsym.groups import ContinuousGroupError, Group
from torchsym.transforms import (
    describe_matrix,
    reflection_2d,
    reflection_3d,
    rotation_2d,
    rotation_3d,
    rotoreflection_3d,
)

F64 = torch.float64
EYE3 = torch.eye(3, dtype=F64)
PHI = (1 + 5**0.5) / 2


def rot2(angle):
    return rotation_2d([angle], dtype=F64)


def ref2(line_angle):
    return reflection_2d([line_angle], dtype=F64)


def rot3(axis, angle):
    return rotation_3d(torch.tensor(axis, dtype=F64), [angle])


def mirror(normal):
    return reflection_3d(torch.as_tensor(normal, dtype=F64))


def assert_is_group(g: Group) -> None:
    """Identity first, closed (Latin-square Cayley table), correct inverses."""
    e = g.elements
    n = g.order
    assert torch.equal(e[0], torch.eye(g.dim, dtype=F64))
    table = g.cayley_table()
    full = torch.arange(n)
    assert all(torch.equal(torch.sort(row).values, full) for row in table)
    assert all(torch.equal(torch.sort(col).values, full) for col in table.T)
    products = e @ e[g.inverses]
    assert torch.allclose(products, torch.eye(g.dim, dtype=F64).expand(n, -1, -1), atol=1e-9)


# ----------------------------------------------------------------------------- planar families


@pytest.mark.parametrize("n", range(1, 9), ids=[f"C{n}" for n in range(1, 9)])
def test_cyclic_2d_is_a_group_of_order_n(n):
    g = Group.cyclic(n)
    assert (g.order, g.name, g.dim) == (n, f"C{n}", 2)
    assert_is_group(g)


@pytest.mark.parametrize("n", range(1, 7), ids=[f"D{n}" for n in range(1, 7)])
def test_dihedral_2d_is_a_group_of_order_2n(n):
    g = Group.dihedral(n)
    assert (g.order, g.name) == (2 * n, f"D{n}")
    assert_is_group(g)


def test_d1_is_the_reflection_across_the_x_axis():
    g = Group.dihedral(1)
    assert torch.equal(g.elements[1], torch.tensor([[1.0, 0.0], [0.0, -1.0]], dtype=F64))


def test_dihedral_reflections_are_across_lines_at_multiples_of_pi_over_n():
    g = Group.dihedral(4)
    assert torch.allclose(
        g.elements[4:],
        reflection_2d(torch.arange(4, dtype=F64) * math.pi / 4, dtype=F64),
        atol=1e-12,
    )


@pytest.mark.parametrize(
    "bad, error",
    [(0, ValueError), (-2, ValueError), (2.0, TypeError), (True, TypeError)],
    ids=["zero", "negative", "float", "bool"],
)
def test_cyclic_rejects_bad_orders(bad, error):
    with pytest.raises(error, match="n must"):
        Group.cyclic(bad)


def test_trivial_group_has_only_the_identity():
    g = Group.trivial(3)
    assert (g.order, g.name) == (1, "C1")
    assert g.generators.shape == (0, 3, 3)


# ----------------------------------------------------------------------------- snapping


def test_near_quarter_turn_snaps_to_exactly_pi_over_2_and_closes_to_c4():
    g = Group.from_matrices(rot2(math.pi / 2 + 3e-4))
    assert (g.order, g.name) == (4, "C4")
    assert torch.allclose(g.elements[1], rot2(math.pi / 2)[0], atol=1e-15, rtol=0)
    assert describe_matrix(g.elements[1])["angle"] == pytest.approx(math.pi / 2, abs=1e-14)


def test_sixth_turn_and_a_reflection_close_to_d6():
    g = Group.from_matrices(torch.cat([rot2(math.pi / 3), ref2(0.0)]))
    assert (g.order, g.name) == (12, "D6")
    assert_is_group(g)


def test_noisy_generators_snap_to_an_exact_group():
    noise = 2e-4 * torch.randn(2, 2, 2, generator=torch.Generator().manual_seed(0), dtype=F64)
    g = Group.from_matrices(torch.cat([rot2(2 * math.pi / 5), ref2(0.0)]) + noise)
    assert (g.order, g.name) == (10, "D5")
    assert g == Group.dihedral(5)


def test_noisy_3d_axis_snaps_to_the_body_diagonal():
    axis = torch.tensor([1.0, 1.0, 1.0 + 1e-4], dtype=F64)
    g = Group.from_matrices(rotation_3d(axis, [2 * math.pi / 3]))
    assert describe_matrix(g.elements[1])["axis"] == pytest.approx([3**-0.5] * 3, abs=1e-14)


def test_identity_is_added_when_not_given():
    g = Group.from_matrices(ref2(0.3))
    assert g.order == 2
    assert torch.equal(g.elements[0], torch.eye(2, dtype=F64))


def test_empty_input_with_dim_is_the_trivial_group():
    assert Group.from_matrices([], dim=2) == Group.trivial(2)


def test_empty_input_without_dim_is_rejected():
    with pytest.raises(ValueError, match="mats is empty: pass dim"):
        Group.from_matrices([])


@pytest.mark.parametrize("atol", [1e-10, 1e-3], ids=["tiny-atol", "default-atol"])
def test_irrational_angle_raises_that_the_closure_did_not_terminate(atol):
    with pytest.raises(
        ValueError, match=r"did not terminate.*mats\[0\] is a rotation by 1.000000 rad"
    ):
        Group.from_matrices(rot2(1.0), atol=atol, max_size=200)


def test_two_mirrors_at_an_irrational_angle_name_the_product_rotation():
    with pytest.raises(ValueError, match="did not terminate.*a product of mats is a rotation"):
        Group.from_matrices(torch.cat([ref2(0.0), ref2(0.5)]), max_size=200)


def test_noisy_generators_in_a_generic_orientation_raise_that_axes_are_inconsistent():
    q = rot3([0.3, -0.5, 0.8], 0.7)[0]
    noise = 1e-4 * torch.randn(2, 3, 3, generator=torch.Generator().manual_seed(1), dtype=F64)
    with pytest.raises(
        ValueError, match="did not terminate.*axes or mirrors of mats are slightly inconsistent"
    ):
        Group.from_matrices(q @ CUBE_ROTATIONS @ q.T + noise, max_size=200)


def test_non_orthogonal_matrix_is_rejected_with_its_index_and_error():
    mats = torch.cat([rot2(0.0), rot2(0.0), torch.tensor([[[1.2, 0.0], [0.0, 1.0]]], dtype=F64)])
    with pytest.raises(
        ValueError, match=r"mats\[2\] is not orthogonal: max \|M\^T M - I\| = 0.44 > atol=0.001"
    ):
        Group.from_matrices(mats)


@pytest.mark.parametrize(
    "mats",
    [torch.zeros(2, 4, 4), torch.zeros(2, 2, 3), torch.zeros(3), [["a", "b"], ["c", "d"]]],
    ids=["4x4", "non-square", "vector", "strings"],
)
def test_malformed_matrices_are_rejected_naming_mats(mats):
    with pytest.raises(ValueError, match="mats"):
        Group.from_matrices(mats)


def test_non_finite_matrix_is_rejected():
    with pytest.raises(ValueError, match=r"mats\[0\] has non-finite entries"):
        Group.from_matrices(torch.full((1, 2, 2), math.nan))


# ----------------------------------------------------------------------------- 3-D point groups

BOX = mirror(torch.eye(3))
SQUARE_PRISM = torch.cat([rot3([0, 0, 1], math.pi / 2), mirror([1, 0, 0]), mirror([0, 0, 1])])
CUBE_ROTATIONS = torch.cat([rot3([0, 0, 1], math.pi / 2), rot3([1, 1, 1], 2 * math.pi / 3)])
TETRAHEDRON = torch.cat(
    [
        rot3([1, 1, 1], 2 * math.pi / 3),
        mirror([1, -1, 0]),
        rotoreflection_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 2]),
    ]
)
ICOSA_ROTATIONS = torch.cat([rot3([0, 1, PHI], 2 * math.pi / 5), rot3([1, 1, 1], 2 * math.pi / 3)])

POINT_GROUPS = [
    ("box-D2h", BOX, "D2h", 8),
    ("square-prism-D4h", SQUARE_PRISM, "D4h", 16),
    ("cube-Oh", torch.cat([CUBE_ROTATIONS, -EYE3[None]]), "Oh", 48),
    ("cube-rotations-O", CUBE_ROTATIONS, "O", 24),
    ("tetrahedron-Td", TETRAHEDRON, "Td", 24),
    (
        "tetrahedron-rotations-T",
        torch.cat([rot3([0, 0, 1], math.pi), rot3([1, 1, 1], 2 * math.pi / 3)]),
        "T",
        12,
    ),
    (
        "pyritohedron-Th",
        torch.cat([rot3([0, 0, 1], math.pi), rot3([1, 1, 1], 2 * math.pi / 3), -EYE3[None]]),
        "Th",
        24,
    ),
    ("icosahedron-rotations-I", ICOSA_ROTATIONS, "I", 60),
    ("icosahedron-Ih", torch.cat([ICOSA_ROTATIONS, -EYE3[None]]), "Ih", 120),
    ("ammonia-C3v", torch.cat([rot3([0, 0, 1], 2 * math.pi / 3), mirror([0, 1, 0])]), "C3v", 6),
    ("C4h", torch.cat([rot3([0, 0, 1], math.pi / 2), mirror([0, 0, 1])]), "C4h", 8),
    ("S4", rotoreflection_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 2]), "S4", 4),
    ("S6", rotoreflection_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 3]), "S6", 6),
    ("inversion-Ci", -EYE3[None], "Ci", 2),
    ("mirror-Cs", mirror([1, 2, 3]), "Cs", 2),
    ("C5", rot3([0, 0, 1], 2 * math.pi / 5), "C5", 5),
    ("D3", torch.cat([rot3([0, 0, 1], 2 * math.pi / 3), rot3([1, 0, 0], math.pi)]), "D3", 6),
    (
        "ethane-staggered-D3d",
        torch.cat([rot3([0, 0, 1], 2 * math.pi / 3), rot3([1, 0, 0], math.pi), -EYE3[None]]),
        "D3d",
        12,
    ),
    (
        "allene-D2d",
        torch.cat(
            [
                rotoreflection_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 2]),
                rot3([1, 0, 0], math.pi),
            ]
        ),
        "D2d",
        8,
    ),
    (
        "D6h",
        torch.cat([rot3([0, 0, 1], math.pi / 3), rot3([1, 0, 0], math.pi), mirror([0, 0, 1])]),
        "D6h",
        24,
    ),
]


@pytest.mark.parametrize(
    "mats, name, order", [p[1:] for p in POINT_GROUPS], ids=[p[0] for p in POINT_GROUPS]
)
def test_3d_point_group_from_generators_has_its_order_and_schoenflies_name(mats, name, order):
    g = Group.from_matrices(mats)
    assert (g.order, g.name) == (order, name)
    assert_is_group(g)


@pytest.mark.parametrize("n", [1, 2, 3, 6], ids=lambda n: f"n={n}")
def test_3d_dihedral_contains_half_turns_about_perpendicular_axes(n):
    g = Group.dihedral(n, dim=3)
    assert g.order == 2 * n
    assert g.contains(rot3([1, 0, 0], math.pi)[0])
    assert_is_group(g)


def test_3d_cyclic_about_a_given_axis():
    g = Group.cyclic(4, dim=3, axis=[1.0, 0.0, 0.0])
    assert g.contains(rot3([1, 0, 0], math.pi / 2)[0])
    assert not g.contains(rot3([0, 0, 1], math.pi / 2)[0])


def test_cyclic_2d_rejects_an_axis():
    with pytest.raises(ValueError, match="axis is only used in 3-D"):
        Group.cyclic(3, axis=[0, 0, 1])


# ----------------------------------------------------------------------------- elements API


def test_generators_are_few_and_generate_the_group():
    g = Group.from_matrices(torch.cat([CUBE_ROTATIONS, -EYE3[None]]))
    gens = g.generators
    assert gens.shape[0] <= 3
    assert Group.from_matrices(gens) == g


def test_generators_prefer_elements_of_large_order():
    gens = Group.dihedral(4).generators
    assert gens.shape[0] == 2
    assert describe_matrix(gens[0]) == {
        "kind": "rotation",
        "axis": None,
        "angle": pytest.approx(math.pi / 2),
    }


def test_index_of_finds_the_element_and_rejects_non_elements():
    g = Group.dihedral(4)
    assert g.index_of(rot2(math.pi)[0] + 1e-6) == 2
    with pytest.raises(ValueError, match="not an element of D4"):
        g.index_of(rot2(0.3)[0])


def test_index_of_rejects_a_matrix_of_the_wrong_size():
    with pytest.raises(ValueError, match=r"matrix must have shape \(2, 2\)"):
        Group.cyclic(3).index_of(EYE3)


def test_describe_gives_kind_angle_and_order_per_element():
    rows = Group.dihedral(3).describe()
    assert [r["kind"] for r in rows] == ["identity", "rotation", "rotation"] + ["reflection"] * 3
    assert [r["order"] for r in rows] == [1, 3, 3, 2, 2, 2]


def test_equality_ignores_element_order_but_not_content():
    a = Group.from_matrices(torch.cat([ref2(0.0), rot2(math.pi / 2)]))
    assert a == Group.dihedral(4)
    assert a != Group.cyclic(8)
    assert Group.cyclic(4) != Group.cyclic(4, dim=3)


def test_repr_and_len():
    g = Group.dihedral(4)
    assert repr(g) == "Group(name='D4', dim=2, order=8)"
    assert len(g) == 8


def test_subgroup_relation():
    assert Group.cyclic(4).is_subgroup_of(Group.dihedral(8))
    assert not Group.dihedral(8).is_subgroup_of(Group.cyclic(16))
    assert Group.dihedral(6).is_subgroup_of(Group.o2())
    assert not Group.o2().is_subgroup_of(Group.so2())


# ----------------------------------------------------------------------------- continuous


@pytest.mark.parametrize(
    "group, name", [(Group.so2(), "SO(2)"), (Group.o2(), "O(2)")], ids=["SO2", "O2"]
)
def test_planar_continuous_groups_are_named_and_infinite(group, name):
    assert group.name == name
    assert group.order == math.inf
    assert not group.is_finite


@pytest.mark.parametrize("angle", [0.1, 1.0, 2.5, 4.0], ids=lambda a: f"{a}rad")
def test_so2_contains_every_rotation_but_no_reflection(angle):
    assert Group.so2().contains(rot2(angle)[0])
    assert not Group.so2().contains(ref2(angle)[0])
    assert Group.o2().contains(ref2(angle)[0])


def test_elements_of_a_continuous_group_point_to_discretize():
    with pytest.raises(ContinuousGroupError, match=r"SO\(2\) is continuous.*group.discretize\(n\)"):
        _ = Group.so2().elements


def test_discretized_o2_is_d8_with_16_elements():
    g = Group.o2().discretize(8)
    assert (g.name, g.order) == ("D8", 16)
    assert g == Group.dihedral(8)


@pytest.mark.parametrize("n, error", [(0, ValueError), (2.5, TypeError)], ids=["zero", "float"])
def test_discretize_rejects_bad_n(n, error):
    with pytest.raises(error):
        Group.so2().discretize(n)


Z = [0.0, 0.0, 1.0]
CONTINUOUS_3D = [
    ("Cinf", None, "Cinf", "C4"),
    ("Cinfv", [mirror([0, 1, 0])[0]], "Cinfv", "C4v"),
    ("Cinfh", [mirror(Z)[0]], "Cinfh", "C4h"),
    ("Dinf", [rot3([1, 0, 0], math.pi)[0]], "Dinf", "D4"),
    ("Dinfh", [rot3([1, 0, 0], math.pi)[0], -EYE3], "Dinfh", "D4h"),
]


@pytest.mark.parametrize(
    "extra, name, finite", [c[1:] for c in CONTINUOUS_3D], ids=[c[0] for c in CONTINUOUS_3D]
)
def test_3d_continuous_group_name_and_discretize_4(extra, name, finite):
    g = Group.continuous(axis=Z, extra=extra)
    assert g.name == name
    assert g.discretize(4).name == finite
    assert_is_group(g.discretize(4))


def test_continuous_group_contains_rotations_about_its_axis_only():
    g = Group.continuous(axis=[1.0, 1.0, 0.0], extra=[mirror([0, 0, 1])[0]])
    assert g.contains(rot3([1, 1, 0], 0.77)[0])
    assert g.contains(rot3([1, 1, 0], 0.77)[0] @ mirror([0, 0, 1])[0])
    assert not g.contains(rot3([0, 0, 1], 0.77)[0])


@pytest.mark.parametrize("which", [c[0] for c in CONTINUOUS_3D] + ["SO2", "O2"])
def test_contains_of_one_matrix_agrees_with_the_batched_test(which):
    # contains() of a continuous group answers one matrix in plain floats, the batch on tensors:
    # the same answers on elements, elements moved by less and by more than atol, and strangers
    if which in ("SO2", "O2"):
        g = Group.so2() if which == "SO2" else Group.o2()
    else:
        g = Group.continuous(axis=[1.0, 2.0, 2.0], extra=_tilted(CONTINUOUS_3D, which))
    gen = torch.Generator().manual_seed(7)
    d = g.dim
    members = g.discretize(7).elements
    strangers = torch.linalg.qr(torch.randn(20, d, d, generator=gen, dtype=F64))[0]
    every_coset = (Group.o2() if d == 2 else
                   Group.continuous(axis=[1.0, 2.0, 2.0], extra=_tilted(CONTINUOUS_3D, "Dinfh"))).discretize(5)
    strangers = torch.cat([strangers, every_coset.elements])
    nudged = [members + s * torch.randn(members.shape, generator=gen, dtype=F64) for s in (2e-5, 3e-3)]
    mats = torch.cat([members, *nudged, strangers])
    batch = g._contains_all(mats, 1e-3)
    one = torch.tensor([g.contains(m, atol=1e-3) for m in mats])
    assert torch.equal(one, batch)
    assert bool(one[: members.shape[0]].all()) and not bool(one.all())


def _tilted(table, which):
    """The extra elements of ``which`` for the axis (1, 2, 2) / 3 instead of z."""
    extra = dict((c[0], c[1]) for c in table)[which]
    if extra is None:
        return None
    u = torch.tensor([1.0, 2.0, 2.0], dtype=F64) / 3
    z = torch.tensor(Z, dtype=F64)
    axis = torch.linalg.cross(z, u)
    q = rot3((axis / axis.norm()).tolist(), math.acos(float(z @ u)))[0]  # takes z to u
    return [q @ torch.as_tensor(e, dtype=F64) @ q.T for e in extra]


def test_continuous_rejects_an_extra_that_moves_the_axis():
    with pytest.raises(ValueError, match=r"extra\[0\] does not map the axis"):
        Group.continuous(axis=Z, extra=[rot3([1, 0, 0], math.pi / 2)[0]])


def test_continuous_coset_representatives_are_deduplicated_modulo_rotations():
    extra = [mirror([0, 1, 0])[0], mirror([1, 0, 0])[0], rot3(Z, 0.3)[0] @ mirror([1, 1, 0])[0]]
    g = Group.continuous(axis=Z, extra=extra)
    assert g.coset_representatives.shape == (2, 3, 3)


def test_discretize_keeps_the_orientation_of_the_given_mirror():
    g = Group.continuous(axis=Z, extra=[mirror([1, 1, 0])[0]]).discretize(4)
    assert g.contains(mirror([1, 1, 0])[0])


# ----------------------------------------------------------------------------- serialisation


@pytest.mark.parametrize(
    "group",
    [
        Group.dihedral(5),
        Group.from_matrices(TETRAHEDRON),
        Group.o2(),
        Group.continuous(axis=[0, 1, 0], extra=[-EYE3]),
    ],
    ids=["D5", "Td", "O2", "Cinfh-y"],
)
def test_save_load_round_trip(tmp_path, group):
    path = tmp_path / "group.json"
    group.save(path)
    loaded = Group.load(path)
    assert loaded == group
    assert loaded.name == group.name
    assert [p.name for p in tmp_path.iterdir()] == ["group.json"]


def test_loaded_finite_group_keeps_the_element_order(tmp_path):
    g = Group.from_matrices(CUBE_ROTATIONS)
    g.save(tmp_path / "o.json")
    assert torch.equal(Group.load(tmp_path / "o.json").elements, g.elements)


def test_truncated_file_raises_value_error_naming_the_path(tmp_path):
    path = tmp_path / "group.json"
    Group.dihedral(3).save(path)
    path.write_text(path.read_text()[:40])
    with pytest.raises(ValueError, match="group.json is not a valid group file"):
        Group.load(path)


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d.pop("elements"),
        lambda d: d.update(dim=4),
        lambda d: d.update(format="other"),
        lambda d: d.update(elements=d["elements"][:5]),
        lambda d: d.update(elements=d["elements"][::-1]),
        lambda d: d.update(elements="oops"),
    ],
    ids=[
        "missing-elements",
        "bad-dim",
        "bad-format",
        "not-closed",
        "identity-not-first",
        "elements-not-numbers",
    ],
)
def test_corrupt_group_data_is_rejected(tmp_path, edit):
    data = Group.dihedral(3).to_dict()
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="bad.json is not a valid group file"):
        Group.load(path)


def test_to_dict_is_json_serialisable():
    data = json.loads(json.dumps(Group.from_matrices(BOX).to_dict()))
    assert Group.from_dict(data).name == "D2h"


# ----------------------------------------------------------------------------- property


def random_rotation(q: list[float]) -> torch.Tensor:
    w, x, y, z = (torch.tensor(q, dtype=F64) / torch.tensor(q, dtype=F64).norm()).tolist()
    return torch.tensor(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ],
        dtype=F64,
    )


quaternions = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: sum(v * v for v in q) > 0.1
)


def test_group_with_only_some_axes_near_snapping_targets_still_closes_exactly():
    rot = random_rotation([0.0, 1.0, 0.5, 1e-8])  # maps z to z up to 1e-8, x to a generic axis
    g = Group.from_matrices(rot @ Group.dihedral(2, dim=3).generators @ rot.T)
    assert g.name == "D2"
    products = (g.elements[:, None] @ g.elements[None]).reshape(-1, 3, 3)
    assert torch.allclose(products, g.elements[g.cayley_table().flatten()], atol=1e-13, rtol=0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 8), dihedral=st.booleans(), q=quaternions)
def test_conjugated_cyclic_and_dihedral_groups_close_exactly(n, dihedral, q):
    base = Group.dihedral(n, dim=3) if dihedral else Group.cyclic(n, dim=3)
    rot = random_rotation(q)
    g = Group.from_matrices(rot @ base.generators @ rot.T)
    assert g.order == base.order
    assert g.name == base.name
    assert_is_group(g)


def test_octahedral_constructor():
    assert (Group.octahedral().name, Group.octahedral().order) == ("Oh", 48)
    rot = Group.octahedral(full=False)
    assert (rot.name, rot.order) == ("O", 24) and rot.is_subgroup_of(Group.octahedral())


def test_batched_membership_agrees_with_contains():
    # the group assembly filters whole batches with _contains_all: it must say what contains says
    g = torch.Generator().manual_seed(0)
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    mirror_z = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64))
    mirror_y = torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64))
    groups = [Group.continuous(axis=z, dim=3), Group.continuous(axis=z, extra=torch.stack([mirror_z, mirror_y]), dim=3),
              Group.continuous(dim=2, extra=torch.diag(torch.tensor([1.0, -1.0], dtype=torch.float64))[None]),
              Group.from_matrices(torch.stack([mirror_y, mirror_z]))]
    for grp in groups:
        d = grp.dim
        els = grp.discretize(8).elements if not grp.is_finite else grp.elements
        mats = torch.cat([torch.linalg.qr(torch.randn(100, d, d, generator=g, dtype=torch.float64))[0], els, -els,
                          els + 1e-3])  # the last: near elements, not orthogonal
        batched = grp._contains_all(mats, atol=1e-6)
        assert batched.tolist() == [grp.contains(m, atol=1e-6) for m in mats]
        assert 0 < int(batched.sum()) < mats.shape[0]


def test_describe_matrix_round_trips_every_kind_of_orthogonal_matrix():
    # each matrix rebuilt from what describe_matrix says of it: kind, axis (sign-normalised:
    # first clear component positive) and angle
    g = torch.Generator().manual_seed(7)
    axes = torch.randn(40, 3, generator=g, dtype=F64)
    axes[:3] = torch.eye(3, dtype=F64)  # coordinate axes too
    angles = torch.rand(40, generator=g, dtype=F64) * 2 * math.pi
    angles[3] = math.pi  # a half-turn: the axis comes from the symmetric part
    turns = angles.clone()
    turns[3] = 1.0  # a rotoreflection by pi is the inversion
    built = {"rotation": rotation_3d(axes, angles), "rotoreflection": rotoreflection_3d(axes, turns),
             "reflection": reflection_3d(axes)}
    for kind, mats in built.items():
        for m in mats:
            info = describe_matrix(m)
            assert info["kind"] == kind
            axis = torch.tensor(info["axis"], dtype=F64)
            lead = axis[axis.abs() > 1e-6][0]
            assert float(axis.norm()) == pytest.approx(1.0, abs=1e-12) and float(lead) > 0
            ang = torch.tensor([info["angle"]], dtype=F64)
            again = {"rotation": lambda: rotation_3d(axis, ang)[0], "reflection": lambda: reflection_3d(axis)[0],
                     "rotoreflection": lambda: rotoreflection_3d(axis, ang)[0]}[kind]()
            assert torch.allclose(again, m, atol=1e-12)
    assert describe_matrix(EYE3)["kind"] == "identity" and describe_matrix(-EYE3)["kind"] == "inversion"
    for t in angles[:10].tolist():
        r = describe_matrix(rot2(t)[0])
        assert r["kind"] == "rotation" and torch.allclose(rot2(r["angle"]), rot2(t), atol=1e-12)
        f = describe_matrix(ref2(t / 2)[0])  # the mirror line at t / 2
        assert f["kind"] == "reflection" and f["angle"] == pytest.approx(t / 2 % math.pi, abs=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_new_cosets_are_the_discretized_elements_a_subgroup_lacks(dim):
    # what the group assembly verifies: every element of discretize(n) outside the smaller
    # continuous group, and no other
    axis = None if dim == 2 else torch.tensor([1.0, 2.0, 2.0], dtype=torch.float64) / 3
    turn = Group.continuous(axis=axis, dim=dim)
    if dim == 2:
        extras = [torch.diag(torch.tensor([1.0, -1.0], dtype=torch.float64))]
    else:
        e = torch.tensor([2.0, -1.0, 0.0], dtype=torch.float64) / math.sqrt(5)
        extras = [2 * torch.outer(e, e) - torch.eye(3, dtype=torch.float64),  # a half-turn across
                  torch.eye(3, dtype=torch.float64) - 2 * torch.outer(axis, axis)]  # the mirror normal to it
    for k in range(1, len(extras) + 1):
        bigger = Group.continuous(axis=axis, extra=torch.stack(extras[:k]), dim=dim)
        for smaller in (turn, *([Group.continuous(axis=axis, extra=torch.stack(extras[:1]), dim=dim)] if k > 1 else [])):
            els = bigger.discretize(12).elements
            lacking = els[~smaller._contains_all(els, atol=1e-6)]
            new = bigger._coset_elements(12, without=smaller)
            assert new.shape[0] == lacking.shape[0] > 0
            assert torch.allclose(new, lacking, atol=1e-12)
    assert bigger._coset_elements(12, without=bigger).shape[0] == 0
