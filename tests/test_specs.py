"""Environment symmetry specs (torchsym.envs.specs) and the dynamics check (torchsym.verify).

Real environments: the spec's observation map is checked against the simulator itself (set the
state to g.s and read the observation), and verify() against known exact / approximate / wrong
symmetries.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

gym = pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

import torchsym  # noqa: E402
from torchsym import Group  # noqa: E402
from torchsym.envs import make_env  # noqa: E402
from torchsym.envs import specs as specs_module  # noqa: E402
from torchsym.envs.specs import catalogue  # noqa: E402
from torchsym.envs.specs import (  # noqa: E402
    EnvSymmetrySpec,
    angle,
    component,
    custom,
    get_spec,
    planar_vector,
    pseudo_scalar,
    pseudo_vector,
    register_spec,
    registered_specs,
    scalar,
    vector,
)
from torchsym.envs.verify import _Sim  # noqa: E402

F64 = torch.float64
MIRROR_X = Group.from_matrices(torch.tensor([[[-1.0, 0.0], [0.0, 1.0]]], dtype=F64))
MIRROR_Y = Group.from_matrices(torch.tensor([[[1.0, 0.0], [0.0, -1.0]]], dtype=F64))


@pytest.fixture
def registry_guard():
    saved = dict(catalogue._REGISTRY)
    yield
    catalogue._REGISTRY.clear()
    catalogue._REGISTRY.update(saved)


# --- kinds ---------------------------------------------------------------------------------------

def test_kinds_give_the_documented_blocks():
    g = Group.dihedral(4).elements[5]  # a mirror: det -1
    assert torch.equal(scalar(2).block(g), torch.eye(2, dtype=F64))
    assert torch.equal(pseudo_scalar(3).block(g), -torch.eye(3, dtype=F64))
    assert torch.equal(vector().block(g), g)
    assert torch.equal(pseudo_vector().block(g), -g)
    r3 = Group.dihedral(4, dim=3).elements[1]
    assert torch.equal(planar_vector().block(r3), r3[:2, :2])
    assert component(0).block(MIRROR_X.elements[1]).item() == -1.0


def test_kinds_refuse_elements_they_cannot_represent():
    with pytest.raises(ValueError, match="component\\(0\\) needs elements that map axis 0"):
        component(0).block(Group.cyclic(4).elements[1])
    tilted = Group.octahedral().elements[2]  # 120 deg about (1, 1, 1): mixes z into xy
    with pytest.raises(ValueError, match="planar_vector needs elements that map the xy plane"):
        planar_vector().block(tilted)
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        scalar(0)
    with pytest.raises(TypeError, match="fn must be callable"):
        custom(3, 1)


def test_angle_kind_maps_directions():
    g = Group.cyclic(4).elements[1]  # +90 deg
    q = torch.tensor([0.1, 3.0], dtype=F64)
    out = angle().apply(g, q)
    want = torch.atan2(torch.sin(q + torch.pi / 2), torch.cos(q + torch.pi / 2))
    assert torch.allclose(out, want)
    assert not angle().linear


# --- the registered specs ------------------------------------------------------------------------

@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5", "Reacher-v5", "FetchPush-v4"])
def test_spec_matches_the_real_spaces(env_id):
    spec = get_spec(env_id)
    env = make_env(env_id)
    try:
        obs_space = env.observation_space
        size = gym.spaces.flatdim(obs_space) if spec.flatten else obs_space.shape[0]
        assert spec.obs_size == size
        if spec.discrete:
            assert spec.act_size == env.action_space.n
        else:
            assert spec.act_size == env.action_space.shape[0]
            low, high = env.action_space.low, env.action_space.high
            assert np.allclose(low, -high), "equivariant actions need symmetric bounds"
    finally:
        env.close()
    group = spec.default_group()
    obs_rep, act_rep = spec.representations(group)
    assert obs_rep.check_homomorphism() < 1e-10 and act_rep.check_homomorphism() < 1e-10
    assert obs_rep.size == spec.obs_size and act_rep.size == spec.act_size


def test_fetch_flattened_layout_matches_the_dict():
    spec = get_spec("FetchPush-v4")
    env = gym.wrappers.FlattenObservation(make_env("FetchPush-v4"))
    try:
        flat, _ = env.reset(seed=3)
        d = env.unwrapped._get_obs()
    finally:
        env.close()
    by_name = {f.name: list(f.indices) for f in spec.obs_fields}
    assert np.allclose(flat[by_name["achieved goal"]], d["achieved_goal"])
    assert np.allclose(flat[by_name["desired goal"]], d["desired_goal"])
    assert np.allclose(flat[by_name["gripper position"]], d["observation"][:3])
    assert np.allclose(flat[by_name["object position"]], d["observation"][3:6])
    # the symmetry origin is the gripper's reset position: centred, the gripper starts at 0
    assert np.allclose(d["observation"][:3] - spec.obs_offset[by_name["gripper position"]], 0, atol=1e-3)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5", "Reacher-v5"])
def test_obs_map_agrees_with_the_state_map(env_id):
    """g.obs(s) computed by the spec equals the simulator's obs of the state g.s, for every g."""
    spec = get_spec(env_id)
    group = spec.default_group()
    env = make_env(env_id)
    try:
        sim = _Sim(env, env_id)
        rng = np.random.default_rng(0)
        for i in range(4):
            env.reset(seed=i)
            for _ in range(int(rng.integers(0, 6))):
                env.step(env.action_space.sample())
            s = sim.get()
            obs = sim.set(s)
            for k, g in enumerate(group.elements):
                want = sim.set(spec.transform_state(g, s))
                assert np.allclose(spec.transform_obs(group, k, obs), want, atol=1e-9), (env_id, k)
    finally:
        env.close()


def test_discrete_action_permutation():
    spec = get_spec("CartPole-v1")
    assert spec.discrete
    assert spec.transform_action(MIRROR_X, 1, 0) == 1 and spec.transform_action(MIRROR_X, 1, 1) == 0
    assert spec.transform_action(MIRROR_X, 0, 1) == 1


def test_spec_rejects_a_group_it_cannot_lift():
    with pytest.raises(ValueError, match="observation field 'cart x'.*map axis 0 to itself"):
        get_spec("InvertedPendulum-v5").representations(Group.dihedral(4))
    with pytest.raises(ValueError, match="acts in 3-D, but the Reacher-v5 workspace is 2-D"):
        get_spec("Reacher-v5").representations(Group.dihedral(4, dim=3))
    with pytest.raises(ValueError, match="continuous"):
        get_spec("Reacher-v5").representations(Group.o2())
    with pytest.raises(ValueError, match="no symmetry spec for env_id 'Nope-v0'"):
        get_spec("Nope-v0")


def test_custom_field_that_is_not_a_homomorphism_is_reported(registry_guard):
    # "rotate by twice the angle, but flip under reflections as a vector would not": not a rep of D4
    def bad(g):
        return np.array([[float(np.trace(g.numpy())) + 1.0]])

    spec = EnvSymmetrySpec(
        "Bad-v0", 2,
        obs_fields=(specs_module.Field("bogus", (0,), custom(bad, 1, name="bogus")),),
        obs_size=1, act_size=1, act_fields=(specs_module.Field("u", (0,), scalar()),),
    )
    register_spec("Bad-v0", spec)
    assert "Bad-v0" in registered_specs()
    with pytest.raises(ValueError, match="observation field 'bogus'.*not a representation of D4"):
        get_spec("Bad-v0").representations(Group.dihedral(4))


def test_spec_layout_is_checked():
    with pytest.raises(ValueError, match="must cover components 0..2 exactly once"):
        EnvSymmetrySpec("X-v0", 2, obs_fields=(specs_module.Field("a", (0, 1), vector()),),
                        obs_size=3, act_size=1, act_fields=(specs_module.Field("u", (0,), scalar()),))
    with pytest.raises(ValueError, match="exactly one of act_fields"):
        EnvSymmetrySpec("X-v0", 2, obs_fields=(specs_module.Field("a", (0, 1), vector()),),
                        obs_size=2, act_size=1)


# --- verify against the dynamics -----------------------------------------------------------------

def test_cartpole_and_reacher_symmetries_are_exact():
    for env_id in ("CartPole-v1", "Reacher-v5"):
        report = torchsym.verify(env_id, num_states=6, horizon=6, progress=False)
        assert report.passed
        assert {c.status for c in report.checks} == {"exact"}, str(report)
        assert report.confirmed_group().order == report.group.order


def test_pendulum_mirror_is_approximate_and_drifts():
    report = torchsym.verify("InvertedPendulum-v5", num_states=8, horizon=8, progress=False)
    mirror = next(c for c in report.checks if c.label != "identity")
    assert mirror.status == "approximate", str(report)
    assert 1e-5 < mirror.one_step_error < 1e-2
    growth = [v for v in mirror.growth_median if not np.isnan(v)]
    assert growth[-1] > 3 * growth[0], growth  # the tilted pole: mirror trajectories drift apart
    assert report.passed and report.confirmed_group().order == 2
    assert report.confirmed_group(allow_approximate=False).order == 1


def test_a_wrong_symmetry_fails():
    # (x, cos theta) -> (x, -cos theta) maps the spec consistently but not the physics
    report = torchsym.verify("InvertedPendulum-v5", MIRROR_Y, num_states=6, horizon=4, progress=False)
    assert not report.passed
    assert [c.label for c in report.failing] == ["mirror line 0 deg"]
    assert report.confirmed_group().order == 1
    assert "FAILS" in str(report)


def test_report_files(tmp_path):
    report = torchsym.verify("Reacher-v5", Group.dihedral(2), num_states=3, horizon=3, progress=False)
    data = json.loads(report.save(tmp_path / "verify.json").read_text())
    assert data["passed"] and len(data["checks"]) == 4
    png = report.plot(tmp_path / "growth.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["growth.png", "verify.json"]


def test_verify_refuses_bad_input():
    with pytest.raises(ValueError, match="cannot check FetchPush-v4: the arm.s joint posture has no mirror image"):
        torchsym.verify("FetchPush-v4", progress=False)
    with pytest.raises(ValueError, match="num_states must be an int >= 1, got 0"):
        torchsym.verify("Reacher-v5", num_states=0)
    with pytest.raises(ValueError, match="approx_atol .* must be >= atol"):
        torchsym.verify("Reacher-v5", atol=1e-2, approx_atol=1e-3)
    with pytest.raises(TypeError, match="group must be a torchsym Group"):
        torchsym.verify("Reacher-v5", "D8")
