"""Specification of Group.to_escnn() and a cross-check of EquivariantLinear against escnn."""

from __future__ import annotations

import math
import sys

import escnn.group as eg
import numpy as np
import pytest
import torch
from escnn import gspaces
from escnn import nn as enn

from torchsym.groups import Group
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear, check_equivariance
from torchsym.transforms import reflection_2d, rotation_2d, rotation_3d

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
ESCNN_NAMES = {
    "O": "Octahedral",
    "Oh": "FullOctahedral",
    "I": "Icosahedral",
    "Ih": "FullIcosahedral",
}


def _escnn_std(G, e) -> np.ndarray:
    """escnn's standard (defining) matrix of ``e``."""
    if isinstance(G, (eg.CyclicGroup, eg.SO2)):
        c, s = math.cos(e.to("radians")), math.sin(e.to("radians"))
        return np.array([[c, -s], [s, c]])
    if isinstance(G, (eg.DihedralGroup, eg.O2)):
        f, theta = e.to("radians")
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s], [s, c]]) @ np.diag([1.0, (-1.0) ** f])
    from torchsym.groups.escnn_interop import _escnn_matrix

    return _escnn_matrix(e, full=G.name.startswith("Full"))


# ----------------------------------------------------------------------------- element map


@pytest.mark.parametrize("name", list(PLANAR))
def test_planar_element_map_is_a_homomorphism(name):
    g = PLANAR[name]
    G, emap = g.to_escnn()
    assert G.order() == g.order == len(emap)
    assert G.name == g.name.split("-")[0]
    table = g.cayley_table()
    for i in range(g.order):
        for j in range(g.order):
            assert emap[int(table[i, j])] == emap[i] @ emap[j], (i, j)


@pytest.mark.parametrize("name", list(PLANAR) + list(SPATIAL))
def test_element_map_is_geometric_and_bijective(name):
    """escnn's defining matrix of map(g) is Q g Q^T for one orthogonal Q, for every g."""
    g = {**PLANAR, **SPATIAL}[name]
    G, emap = g.to_escnn()
    q = emap.frame
    np.testing.assert_allclose(q @ q.T, np.eye(g.dim), atol=1e-12)
    for m, e in zip(g.elements.numpy(), emap):
        np.testing.assert_allclose(_escnn_std(G, e), q @ m @ q.T, atol=1e-9)
    assert len(set(emap)) == g.order
    if g.dim == 3:
        assert G.name == ESCNN_NAMES[name.split("-")[0]]


def test_octahedral_element_map_is_a_homomorphism():
    g = SPATIAL["O-tilted"]
    _, emap = g.to_escnn()
    table = g.cayley_table()
    for i in range(g.order):
        for j in range(g.order):
            assert emap[int(table[i, j])] == emap[i] @ emap[j]


@pytest.mark.parametrize("name", ["SO(2)", "O(2)"])
def test_continuous_groups_map_matrices(name):
    g = Group.so2() if name == "SO(2)" else Group.o2()
    G, emap = g.to_escnn(maximum_frequency=4)
    assert G.name == name and G.continuous
    a, b = rotation_2d([0.3], dtype=F64)[0], rotation_2d([1.1], dtype=F64)[0]
    if name == "O(2)":
        b = reflection_2d([0.8], dtype=F64)[0]
    assert emap(a @ b) == emap(a) @ emap(b)
    for m in (a, b):
        np.testing.assert_allclose(_escnn_std(G, emap(m)), m.numpy(), atol=1e-12)
    with pytest.raises(TypeError, match="continuous"):
        emap[0]


def test_regular_representations_are_permutation_conjugate():
    g = Group.dihedral(4)
    G, emap = g.to_escnn()
    position = {e: k for k, e in enumerate(G.elements)}
    p = np.zeros((g.order, g.order))
    for h, e in enumerate(emap):
        p[position[e], h] = 1.0
    ours = reps.regular(g).matrices.numpy()
    for i, e in enumerate(emap):
        np.testing.assert_allclose(G.regular_representation(e), p @ ours[i] @ p.T, atol=1e-9)


# ----------------------------------------------------------------------------- errors


def test_unsupported_group_is_a_clear_error():
    with pytest.raises(NotImplementedError, match="3-D group C4"):
        Group.cyclic(4, dim=3).to_escnn()


def test_missing_escnn_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "escnn.group", None)  # import escnn.group -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'torchsym\[escnn\]'"):
        Group.dihedral(4).to_escnn()


# ----------------------------------------------------------------------------- layers


@pytest.mark.parametrize("name", ["C4", "D4", "D6"])
def test_equivariant_linear_matches_escnn_linear(name):
    g = PLANAR[name]
    G, emap = g.to_escnn()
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
