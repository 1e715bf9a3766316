"""Specification of to_escnn(Group) and a cross-check of EquivariantLinear against escnn."""

from __future__ import annotations

import functools
import math
import sys

import escnn.group as eg
import numpy as np
import pytest
import torch
from conftest import TILT_3D
from escnn import gspaces
from escnn import nn as enn

from torchsym.groups import Group, to_escnn
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear, check_equivariance
from torchsym.transforms import (
    reflection_2d,
    reflection_3d,
    rotation_2d,
    rotation_3d,
    rotoreflection_3d,
)

F64 = torch.float64
PHI = (1 + 5**0.5) / 2
TILT = rotation_3d(torch.tensor([0.3, -1.0, 2.0], dtype=F64), [0.9])[0]


def _oct_gens():
    z = rotation_3d(torch.tensor([0, 0, 1.0], dtype=F64), [math.pi / 2])
    diag = rotation_3d(torch.tensor([1, 1, 1.0], dtype=F64), [2 * math.pi / 3])
    return torch.cat([z, diag])


def _ico_gens():
    five = rotation_3d(torch.tensor([0, 1.0, PHI], dtype=F64), [2 * math.pi / 5])
    three = rotation_3d(torch.tensor([1.0, 1, 1], dtype=F64), [2 * math.pi / 3])
    return torch.cat([five, three])


INV = -torch.eye(3, dtype=F64)[None]
PLANAR = {
    "C1": Group.cyclic(1),
    "C2": Group.cyclic(2),
    "C4": Group.cyclic(4),
    "C7": Group.cyclic(7),
    "D1": Group.dihedral(1),
    "D2": Group.dihedral(2),
    "D4": Group.dihedral(4),
    "D6": Group.dihedral(6),
    "D3-tilted": Group.from_matrices(
        torch.cat([rotation_2d([2 * math.pi / 3], dtype=F64), reflection_2d([0.74], dtype=F64)])
    ),
}
SPATIAL = {
    "O": Group.from_matrices(_oct_gens()),
    "O-tilted": Group.from_matrices(TILT @ _oct_gens() @ TILT.T),
    "Oh": Group.from_matrices(torch.cat([_oct_gens(), INV])),
    "I": Group.from_matrices(_ico_gens()),
    "Ih": Group.from_matrices(torch.cat([_ico_gens(), INV])),
}
AXIS, REF = TILT[:, 2], TILT[:, 0]  # a tilted main axis and a direction perpendicular to it


def _rot(axis, angle):
    return rotation_3d(axis, [angle])


def _mirror(normal):
    return reflection_3d(normal[None])


def _axial(n, *extra):
    """``Cn`` about the tilted axis plus the ``extra`` generators."""
    return Group.from_matrices(torch.cat([_rot(AXIS, 2 * math.pi / n), *extra]))


_D2H_FRAME = TILT_3D.double()  # discovery's D2h: a box with tilted edges
_BOX = torch.stack([torch.diag(torch.tensor(s, dtype=F64)) for s in ([-1, 1, 1], [1, -1, 1])])
# the other finite subgroups of O(3), in tilted frames, and their escnn O(3) subgroup ids
AXIAL = {
    "C1-3d": (Group.trivial(3), (False, False, 1)),
    "Ci-3d": (Group.from_matrices(INV), (True, False, 1)),
    "Cs-3d": (Group.from_matrices(_mirror(AXIS)), ("cone", 1)),
    "C2-3d": (Group.cyclic(2, dim=3, axis=AXIS), (False, False, 2)),
    "C5-3d": (Group.cyclic(5, dim=3, axis=AXIS), (False, False, 5)),
    "C2v-3d": (_axial(2, _mirror(REF)), ("cone", 2)),
    "C3v-3d": (_axial(3, _mirror(REF)), ("cone", 3)),
    "C4v-3d": (_axial(4, _mirror(REF)), ("cone", 4)),
    "C2h-3d": (_axial(2, INV), (True, False, 2)),
    "C4h-3d": (_axial(4, _mirror(AXIS)), (True, False, 4)),
    "S6-3d": (_axial(3, INV), (True, False, 3)),
    "D2-3d": (Group.dihedral(2, dim=3, axis=AXIS), (False, True, 2)),
    "D3-3d": (Group.dihedral(3, dim=3, axis=AXIS), (False, True, 3)),
    "D5-3d": (Group.dihedral(5, dim=3), (False, True, 5)),
    "D2h-3d": (
        Group.from_matrices(_D2H_FRAME @ torch.cat([_BOX, INV]) @ _D2H_FRAME.T),
        (True, True, 2),
    ),
    "D4h-3d": (_axial(4, _rot(REF, math.pi), INV), (True, True, 4)),
    "D6h-3d": (_axial(6, _rot(REF, math.pi), _mirror(AXIS)), (True, True, 6)),
    "D3d-3d": (_axial(3, _rot(REF, math.pi), INV), (True, True, 3)),
}
SPATIAL_IDS = {"O": (False, "octa"), "Oh": (True, "octa"), "I": (False, "ico"), "Ih": (True, "ico")}
ESCNN_NAMES = {
    "O": "Octahedral",
    "Oh": "FullOctahedral",
    "I": "Icosahedral",
    "Ih": "FullIcosahedral",
}


@functools.cache
def _o3():
    return eg.o3_group(3)


def _escnn_std(G, e, sg_id=None) -> np.ndarray:
    """escnn's standard (defining) matrix of ``e``; in 3-D that of its inclusion into O(3)."""
    if sg_id is not None:
        H, inclusion, _ = _o3().subgroup(sg_id)
        assert H == G
        return _o3().standard_representation()(inclusion(e))
    if isinstance(G, (eg.CyclicGroup, eg.SO2)):
        c, s = math.cos(e.to("radians")), math.sin(e.to("radians"))
        return np.array([[c, -s], [s, c]])
    f, theta = e.to("radians")
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]]) @ np.diag([1.0, (-1.0) ** f])


def _group(name):
    if name in AXIAL:
        return AXIAL[name][0]
    return {**PLANAR, **SPATIAL}[name]


def _sg_id(name):
    return AXIAL[name][1] if name in AXIAL else SPATIAL_IDS.get(name.split("-")[0])


# ----------------------------------------------------------------------------- element map


@pytest.mark.parametrize("name", list(PLANAR))
def test_planar_element_map_is_a_homomorphism(name):
    g = PLANAR[name]
    G, emap = to_escnn(g)
    assert G.order() == g.order == len(emap)
    assert G.name == g.name.split("-")[0]
    table = g.cayley_table()
    for i in range(g.order):
        for j in range(g.order):
            assert emap[int(table[i, j])] == emap[i] @ emap[j], (i, j)


@pytest.mark.parametrize("name", list(PLANAR) + list(SPATIAL) + list(AXIAL))
def test_element_map_is_geometric_and_bijective(name):
    """escnn's defining matrix of map(g) is Q g Q^T for one orthogonal Q, for every g."""
    g = _group(name)
    G, emap = to_escnn(g)
    q = emap.frame
    np.testing.assert_allclose(q @ q.T, np.eye(g.dim), atol=1e-12)
    sg_id = _sg_id(name)
    for m, e in zip(g.elements.numpy(), emap):
        np.testing.assert_allclose(_escnn_std(G, e, sg_id), q @ m @ q.T, atol=1e-9)
    assert len(set(emap)) == g.order == G.order()
    assert set(emap) == set(G.elements)
    assert emap.subgroup_id == sg_id
    if g.dim == 3:
        assert g.name == name.split("-")[0]
    if name.split("-")[0] in ESCNN_NAMES:
        assert G.name == ESCNN_NAMES[name.split("-")[0]]


@pytest.mark.parametrize("name", ["O-tilted"] + list(AXIAL))
def test_spatial_element_map_is_a_homomorphism(name):
    g = _group(name)
    _, emap = to_escnn(g)
    table = g.cayley_table()
    for i in range(g.order):
        for j in range(g.order):
            assert emap[int(table[i, j])] == emap[i] @ emap[j], (i, j)


def test_element_map_of_matrices_tolerates_noise():
    g = AXIAL["D2h-3d"][0]
    _, emap = to_escnn(g)
    noisy = g.elements + 1e-6 * torch.randn(
        g.order, 3, 3, dtype=F64, generator=torch.Generator().manual_seed(0)
    )
    assert [emap(m) for m in noisy] == list(emap)
    with pytest.raises(ValueError, match="not an element of D2h"):
        emap(_rot(AXIS, 0.3)[0])


@pytest.mark.parametrize("name", ["SO(2)", "O(2)"])
def test_continuous_groups_map_matrices(name):
    g = Group.so2() if name == "SO(2)" else Group.o2()
    G, emap = to_escnn(g, maximum_frequency=4)
    assert G.name == name and G.continuous
    a, b = rotation_2d([0.3], dtype=F64)[0], rotation_2d([1.1], dtype=F64)[0]
    if name == "O(2)":
        b = reflection_2d([0.8], dtype=F64)[0]
    assert emap(a @ b) == emap(a) @ emap(b)
    for m in (a, b):
        np.testing.assert_allclose(_escnn_std(G, emap(m)), m.numpy(), atol=1e-12)
    with pytest.raises(TypeError, match="continuous"):
        emap[0]


HALF_TURN, AXIS_MIRROR = _rot(REF, math.pi), _mirror(AXIS)
CONTINUOUS = {  # extra generators (about the tilted axis), escnn id, escnn group name
    "Cinf": (None, (False, False, -1), "SO(2)"),
    "Cinfv": (_mirror(torch.linalg.cross(AXIS, REF)), ("cone", -1), "O(2)"),
    "Cinfh": (AXIS_MIRROR, (True, False, -1), "Cylindrical"),
    "Dinf": (HALF_TURN, (False, True, -1), "O(2)"),
    "Dinfh": (torch.cat([HALF_TURN, AXIS_MIRROR]), (True, True, -1), "FullCylindrical"),
}


@pytest.mark.parametrize("name", list(CONTINUOUS))
def test_continuous_spatial_groups_map_matrices(name):
    extra, sg_id, escnn_name = CONTINUOUS[name]
    g = Group.continuous(AXIS, extra)
    assert g.name == name
    G, emap = to_escnn(g, maximum_frequency=2)
    assert G.name == escnn_name and G.continuous and emap.subgroup_id == sg_id
    q = emap.frame
    np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(q @ AXIS.numpy(), [0, 0, 1], atol=1e-12)
    # elements R(angle) h for a few angles and every coset representative h
    mats = [_rot(AXIS, t)[0] @ h for t in (0.0, 0.4, 2.9) for h in g.coset_representatives]
    std = _o3().standard_representation()
    for a in mats:
        np.testing.assert_allclose(std(emap.inclusion(emap(a))), q @ a.numpy() @ q.T, atol=1e-12)
        for b in mats:
            assert emap(a @ b) == emap(a) @ emap(b)
    with pytest.raises(TypeError, match="continuous"):
        emap[0]
    with pytest.raises(ValueError, match=f"not an element of {name}"):
        emap(_rot(REF, 0.5)[0])


def test_regular_representations_are_permutation_conjugate():
    for g in (Group.dihedral(4), AXIAL["D2h-3d"][0]):
        G, emap = to_escnn(g)
        position = {e: k for k, e in enumerate(G.elements)}
        p = np.zeros((g.order, g.order))
        for h, e in enumerate(emap):
            p[position[e], h] = 1.0
        ours = reps.regular(g).matrices.numpy()
        for i, e in enumerate(emap):
            np.testing.assert_allclose(G.regular_representation(e), p @ ours[i] @ p.T, atol=1e-9)


# ----------------------------------------------------------------------------- errors

_Z, _DIAG = torch.tensor([0, 0, 1.0], dtype=F64), torch.tensor([1.0, 1, 1], dtype=F64)
_T = [_rot(_Z, math.pi), _rot(_DIAG, 2 * math.pi / 3)]
_D2 = Group.dihedral(2, dim=3).elements[1:]
UNSUPPORTED = {  # name -> generators
    "T": _T,
    "Td": _T + [_mirror(torch.tensor([1.0, -1, 0], dtype=F64))],
    "Th": _T + [INV],
    "C3h": [_rot(AXIS, 2 * math.pi / 3), AXIS_MIRROR],
    "S4": [rotoreflection_3d(AXIS, [math.pi / 2])],
    "S8": [rotoreflection_3d(AXIS, [math.pi / 4])],
    "D3h": [_rot(AXIS, 2 * math.pi / 3), HALF_TURN, AXIS_MIRROR],
    "D2d": [_D2, _mirror(torch.tensor([1.0, -1, 0], dtype=F64))],
}


@pytest.mark.parametrize("name", list(UNSUPPORTED))
def test_unsupported_group_is_a_clear_error(name):
    g = Group.from_matrices(torch.cat(UNSUPPORTED[name]))
    assert g.name == name
    with pytest.raises(
        NotImplementedError, match=rf"3-D group {name} \(.*supports.*Dnh \(n even\)"
    ):
        to_escnn(g)


def test_missing_escnn_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "escnn.group", None)  # import escnn.group -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'torchsym\[escnn\]'"):
        to_escnn(Group.dihedral(4))


# ----------------------------------------------------------------------------- layers


# D2h: escnn computes its Clebsch-Gordan coefficients once (~15 s), then loads them from its cache
@pytest.mark.parametrize(
    "name", ["C4", "D4", "D6", "C4v-3d", pytest.param("D2h-3d", marks=pytest.mark.slow)]
)
def test_equivariant_linear_matches_escnn_linear(name):
    g = _group(name)
    G, emap = to_escnn(g)
    c_in, c_out = 3, 2
    gs = gspaces.no_base_space(G)
    in_type = enn.FieldType(gs, [G.regular_representation] * c_in)
    out_type = enn.FieldType(gs, [G.regular_representation] * c_out)
    theirs = enn.Linear(in_type, out_type, bias=True)
    ours = EquivariantLinear(g, (reps.regular(g), c_in), (reps.regular(g), c_out))

    # same number of free weights: c_out * c_in * |G| for regular -> regular
    n_ours = sum(p.numel() for p in ours.coeffs)
    assert theirs.basisexpansion.dimension() == n_ours == c_in * c_out * g.order

    # both equivariant, each under its own action
    assert check_equivariance(ours, g, (reps.regular(g), c_in), (reps.regular(g), c_out)) <= 1e-5
    theirs.eval()
    x = enn.GeometricTensor(torch.randn(16, in_type.size), in_type)
    with torch.no_grad():
        y = theirs(x)
        for e in G.elements:
            err = (theirs(x.transform(e)).tensor - y.transform(e).tensor).abs().max()
            assert float(err) <= 1e-5

    # escnn's weight, moved to torchsym's coordinates by the element map, is torchsym-equivariant
    position = {e: k for k, e in enumerate(G.elements)}
    perm = torch.tensor([position[e] for e in emap])  # torchsym coordinate h <- escnn position

    def to_ours(c):
        return torch.cat([perm + k * g.order for k in range(c)])

    w = theirs.export().weight.detach().double()[to_ours(c_out)][:, to_ours(c_in)]
    reg = reps.regular(g).matrices
    for k in range(g.order):
        r_in = torch.block_diag(*[reg[k]] * c_in)
        r_out = torch.block_diag(*[reg[k]] * c_out)
        torch.testing.assert_close(r_out @ w, w @ r_in, atol=1e-5, rtol=0)
