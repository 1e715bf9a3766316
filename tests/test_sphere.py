"""SO(3) and O(3): groups with every rotation about more than one axis, and their discovery."""

import json
import math

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.groups import Group, to_escnn
from torchsym.transforms import rotation_3d


def _random_orthogonal(g: torch.Generator, proper: bool) -> torch.Tensor:
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))
    if (torch.linalg.det(q) > 0) != proper:
        q = -q
    return q


def test_so3_and_o3_hold_what_they_should():
    g = torch.Generator().manual_seed(40)
    so3, o3 = Group.so3(), Group.o3()
    assert (so3.name, o3.name) == ("SO(3)", "O(3)") and not so3.is_finite and so3.order == math.inf
    for _ in range(20):
        rot, refl = _random_orthogonal(g, True), _random_orthogonal(g, False)
        assert so3.contains(rot) and not so3.contains(refl)
        assert o3.contains(rot) and o3.contains(refl)
    assert not o3.contains(2 * torch.eye(3, dtype=torch.float64))
    assert so3.axis is None and so3.lie_algebra.shape == (3, 3, 3)
    # the Lie algebra: three skew generators whose exponentials are rotations about x, y, z
    for k, axis in zip(so3.lie_algebra, torch.eye(3, dtype=torch.float64)):
        assert torch.allclose(k, -k.T)
        assert torch.allclose(torch.linalg.matrix_exp(0.7 * k), rotation_3d(axis, [0.7])[0], atol=1e-12)
    assert o3.generators.shape == (1, 3, 3) and torch.equal(o3.generators[0], -torch.eye(3, dtype=torch.float64))


@pytest.mark.parametrize("n,names", [(8, ("T", "Th")), (24, ("O", "Oh")), (60, ("I", "Ih"))])
def test_discretize_gives_the_polyhedral_subgroups(n, names):
    so3, o3 = Group.so3().discretize(n), Group.o3().discretize(n)
    assert (so3.name, o3.name) == names
    assert o3.order == 2 * so3.order
    assert so3.is_subgroup_of(Group.so3()) and o3.is_subgroup_of(Group.o3())
    assert not o3.is_subgroup_of(Group.so3())


def test_subgroups_and_equality():
    so3, o3 = Group.so3(), Group.o3()
    assert so3.is_subgroup_of(o3) and not o3.is_subgroup_of(so3)
    assert Group.continuous(axis=[1.0, 2.0, 0.5]).is_subgroup_of(so3)  # Cinf about any axis
    dinfh = Group.continuous(axis=[0.0, 0.0, 1.0], extra=-torch.eye(3, dtype=torch.float64)[None])
    assert dinfh.is_subgroup_of(o3) and not dinfh.is_subgroup_of(so3)
    assert not so3.is_subgroup_of(Group.continuous(axis=[0.0, 0.0, 1.0]))
    assert so3 == Group.so3() and so3 != o3 and so3 != Group.continuous()
    assert Group.icosahedral().name == "Ih" and Group.icosahedral(full=False).order == 60


def test_spherical_groups_round_trip_through_json(tmp_path):
    for g in (Group.so3(), Group.o3()):
        path = tmp_path / f"{g.name}.json"
        g.save(path)
        back = Group.load(path)
        assert back == g and back.name == g.name
    data = Group.so3().to_dict()
    data["sphere"] = "SO(4)"
    with pytest.raises(ValueError, match="'sphere' must be"):
        Group.from_dict(json.loads(json.dumps(data)))


def test_spherical_groups_go_to_escnn():
    pytest.importorskip("escnn")
    from torchsym.groups.escnn_interop import _o3_matrix

    g = torch.Generator().manual_seed(41)
    for group, proper in ((Group.so3(), True), (Group.o3(), False)):
        G, element_map = to_escnn(group, 2)
        assert G.name == group.name
        for _ in range(5):
            m = _random_orthogonal(g, proper)
            e = element_map(m)
            back = _o3_matrix(element_map.inclusion(e))
            assert float(abs(torch.as_tensor(back) - m).max()) < 1e-9


def _ball(n: int, seed: int, shell: bool = False) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    v = torch.randn(n, 3, generator=g, dtype=torch.float64)
    v = v / v.norm(dim=1, keepdim=True)
    r = torch.ones(n, 1, dtype=torch.float64) if shell else torch.rand(n, 1, generator=g, dtype=torch.float64) ** (1 / 3)
    return v * r


@pytest.mark.slow
@pytest.mark.parametrize("shell,seed", [(False, 51), (True, 52)])
def test_a_ball_and_a_spherical_shell_are_o3(shell, seed):
    report = torchsym.discover(_ball(3000, seed, shell), seed=seed)
    assert report.group.name == "O(3)" and report.conclusive
    assert "every rotation" in str(report)


@pytest.mark.slow
@pytest.mark.parametrize("n,seed,turned", [(500, 57, False), (1000, 58, False), (1000, 59, True)])
def test_a_small_cube_is_never_a_sphere(n, seed, turned):
    # rotations about a small cube's axes are undecided between its quarter turns ("nearly full"
    # circles); the octahedral rotations the SO(3) check tries must not be the cube's own
    q = _random_orthogonal(torch.Generator().manual_seed(seed), True) if turned else torch.eye(3, dtype=torch.float64)
    report = torchsym.discover(demo_points("cube", n, seed=seed).double() @ q.T, seed=seed)
    assert report.group.is_finite, report.group.name
    assert (q @ Group.octahedral(full=True).elements @ q.T).shape[0] % report.group.order == 0
    truth = Group.from_matrices(q @ Group.octahedral(full=True).elements @ q.T, atol=1e-6)
    assert all(truth.contains(m, atol=0.1) for m in report.group.elements), report.group.name


@pytest.mark.slow
def test_a_half_ball_on_a_table_stays_cinfv():
    report = torchsym.discover(demo_points("dome", 3000, seed=53), seed=53)
    assert report.group.name == "Cinfv"


def test_representations_treat_the_spherical_groups_as_the_other_continuous_ones():
    from torchsym.groups import representations
    from torchsym.groups.group import ContinuousGroupError

    for group in (Group.so3(), Group.o3()):
        with pytest.raises(ContinuousGroupError, match="discretize"):
            representations.standard(group)
        rep = representations.standard(group.discretize(60))
        assert rep.size == 3 and rep.check_homomorphism() < 1e-10
        assert rep.matrices.shape[0] == (60 if group.name == "SO(3)" else 120)
