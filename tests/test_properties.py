"""Property tests (hypothesis): round trips hold and bad input only ever raises ValueError / TypeError."""

import json
import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.report import SymmetryReport
from torchsym.groups import Group
from torchsym.transforms import rotation_3d

# derandomized: the same examples on every run, so CI is reproducible (vary the seed by hand to explore)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


def _turned(group: Group, axis, angle) -> Group:
    q = rotation_3d(torch.tensor(axis, dtype=torch.float64), torch.tensor([angle], dtype=torch.float64))[0]
    return Group.from_matrices(q @ group.elements @ q.T, atol=1e-9)


groups_3d = st.sampled_from([Group.octahedral(), Group.octahedral(full=False), Group.cyclic(5, dim=3),
                             Group.dihedral(6, dim=3)])
axes = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: sum(x * x for x in v) > 0.01)


@FAST
@given(groups_3d, axes, st.floats(0, 2 * math.pi, allow_nan=False))
def test_a_group_in_any_orientation_round_trips_through_json(tmp_path_factory, group, axis, angle):
    g = _turned(group, axis, angle)
    path = tmp_path_factory.mktemp("g") / "g.json"
    g.save(path)
    assert Group.load(path) == g


json_values = st.recursive(st.none() | st.booleans() | st.integers(-10, 10) | st.floats(allow_nan=True)
                           | st.text(max_size=5),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                                        max_size=4),
                           max_leaves=20)


@FAST
@given(st.sampled_from(["format", "version", "dim", "finite", "elements", "axis", "representatives", "name"]),
       json_values)
def test_a_group_file_with_any_field_replaced_loads_or_is_a_value_error(tmp_path_factory, key, value):
    data = Group.dihedral(3).to_dict()
    data[key] = value
    path = tmp_path_factory.mktemp("g") / "g.json"
    path.write_text(json.dumps(data))
    try:
        Group.load(path)
    except ValueError:
        pass


@pytest.fixture(scope="module")
def report_dict():
    return torchsym.discover(demo_points("rectangle", 300, seed=51), seed=0).to_dict()


@FAST
@given(st.sampled_from(["method", "dim", "num_points", "params", "families", "elements", "group", "timings",
                        "points"]), json_values)
def test_a_report_with_any_field_replaced_loads_or_is_a_value_error(report_dict, key, value):
    data = json.loads(json.dumps(report_dict))
    data[key] = value
    try:
        report = SymmetryReport.from_dict(data)
    except ValueError:
        return
    str(report)  # what loads can be printed


bad_points = st.one_of(
    st.builds(lambda n, d: np.zeros((n, d)), st.integers(0, 6), st.integers(0, 5)),
    st.builds(lambda n: np.full((n, 2), np.nan), st.integers(1, 20)),
    st.builds(lambda n: np.full((n, 3), np.inf), st.integers(1, 20)),
    st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=4), max_size=6),
    st.text(max_size=6),
    st.just([[1, "a"], [2, 3]]),
    st.builds(lambda n: np.ones((n, 2), dtype=complex), st.integers(4, 8)),
)


@FAST
@given(bad_points)
def test_discover_on_bad_points_is_a_value_or_type_error(points):
    try:
        torchsym.discover(points, progress=False)
    except (ValueError, TypeError):
        pass


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.integers(4, 60), st.integers(2, 3), st.integers(0, 2**31 - 1), st.floats(-12, 12))
def test_discover_on_random_small_clouds_returns_a_group_or_a_clear_error(n, d, seed, log_scale):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, d, generator=g, dtype=torch.float64) * 10**log_scale
    if int(torch.randint(3, (1,), generator=g)) == 0:  # some rows repeated
        x = torch.cat([x, x[: n // 2]])
    try:
        report = torchsym.discover(x, seed=seed % 1000)
    except ValueError as exc:
        assert "distinct" in str(exc)
        return
    assert report.group.dim == d
    assert report.params["distinct_points"] <= x.shape[0]


# ----------------------------------------------------------------------------- representations, layers

planar_groups = st.sampled_from([Group.cyclic(3), Group.cyclic(4), Group.dihedral(1), Group.dihedral(3),
                                 Group.dihedral(4), Group.dihedral(6)])
any_groups = st.one_of(planar_groups, groups_3d)


def _turned_any(group: Group, axis, angle) -> Group:
    if group.dim == 3:
        return _turned(group, axis, angle)
    c, s = math.cos(angle), math.sin(angle)
    q = torch.tensor([[c, -s], [s, c]], dtype=torch.float64)
    return Group.from_matrices(q @ group.elements @ q.T, atol=1e-9)


def _rep(group: Group, kind: str):
    from torchsym.groups import representations as reps

    build = {"standard": reps.standard, "det": reps.det, "regular": reps.regular, "trivial": reps.trivial,
             "standard+det": lambda g: reps.direct_sum(reps.standard(g), reps.det(g)),
             "standard x standard": lambda g: reps.tensor_product(reps.standard(g), reps.standard(g))}
    return build[kind](group)


rep_kinds = st.sampled_from(["standard", "det", "regular", "trivial", "standard+det", "standard x standard"])


@FAST
@given(any_groups, axes, st.floats(0, 2 * math.pi, allow_nan=False), rep_kinds)
def test_every_representation_of_a_group_in_any_orientation_is_a_homomorphism(group, axis, angle, kind):
    g = _turned_any(group, axis, angle)
    rho = _rep(g, kind).matrices
    table = g.cayley_table()
    # rho(g_i) rho(g_j) = rho(g_i g_j) for every pair, and rho(e) = I
    prod = rho[:, None] @ rho[None]
    assert torch.allclose(prod, rho[table], atol=1e-9)
    assert torch.allclose(rho[0], torch.eye(rho.shape[-1], dtype=rho.dtype), atol=1e-12)


@FAST
@given(any_groups, axes, st.floats(0, 2 * math.pi, allow_nan=False), rep_kinds, rep_kinds,
       st.integers(0, 2**31 - 1))
def test_an_equivariant_layer_commutes_with_the_group_in_any_orientation(group, axis, angle, kind_in, kind_out, seed):
    from torchsym.nn import EquivariantLinear

    g = _turned_any(group, axis, angle)
    rep_in, rep_out = _rep(g, kind_in), _rep(g, kind_out)
    torch.manual_seed(seed)
    try:
        layer = EquivariantLinear(g, rep_in, rep_out).double()
    except ValueError as exc:  # no equivariant map between them (e.g. det into a group without mirrors)
        assert "no equivariant" in str(exc) or "zero" in str(exc)
        return
    x = torch.randn(7, rep_in.size, dtype=torch.float64, generator=torch.Generator().manual_seed(seed))
    y = layer(x)
    # the layer's basis is stored in float32 (its default dtype) before .double(): entries such as
    # sqrt(3)/2 of a 3-fold group keep float32's rounding, so equivariance holds to ~1e-7, not 1e-15
    for k in range(g.order):
        a, b = rep_in.matrices[k], rep_out.matrices[k]
        assert torch.allclose(layer(x @ a.T), y @ b.T, atol=1e-5)
    # the exported plain layer computes the same map
    assert torch.allclose(layer.export()(x), y, atol=1e-10)
