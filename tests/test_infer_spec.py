"""infer_spec: the spec of an environment inferred from its simulator, on real MuJoCo envs."""

import numpy as np
import pytest
import torch

from torchsym.envs import SpecInference, get_spec, infer_spec, make_env, verify
from torchsym.envs.inference import NoStateMap, state_map
from torchsym.envs.specs import catalogue
from torchsym.groups import Group

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _same_maps(inferred: SpecInference, env_id: str, rng) -> None:
    """The inferred spec and the built-in one move observations and actions alike."""
    spec, builtin = inferred.spec, get_spec(env_id)
    g, bg = inferred.group, builtin.default_group()
    assert g == bg, (g.name, bg.name)
    obs = rng.normal(size=(6, spec.obs_size))
    for k, e in enumerate(g.elements):
        kb = bg.index_of(e)
        assert np.allclose(spec.transform_obs(g, k, obs), builtin.transform_obs(bg, kb, obs), atol=1e-9)
        if spec.discrete:
            assert [spec.transform_action(g, k, a) for a in range(spec.act_size)] == \
                   [builtin.transform_action(bg, kb, a) for a in range(spec.act_size)]
        else:
            act = rng.uniform(-1, 1, size=(4, spec.act_size))
            assert np.allclose(spec.transform_action(g, k, act), builtin.transform_action(bg, kb, act))


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5", "Reacher-v5"])
def test_the_built_in_specs_are_recovered_from_scratch(env_id):
    """From the candidates alone: the built-in group, equivalent maps, the same verify verdicts."""
    seed = int(np.random.default_rng().integers(0, 1000))
    result = infer_spec(env_id, seed=seed, progress=False)
    _same_maps(result, env_id, np.random.default_rng(seed))
    mine = verify(env_id, result.group, spec=result.spec, seed=seed, progress=False)
    theirs = verify(env_id, result.group, seed=seed, progress=False)
    assert [c.status for c in mine.checks] == [c.status for c in theirs.checks], (str(mine), str(theirs))
    assert mine.passed


def test_fetchpush_says_why_no_state_map_exists():
    env = make_env("FetchPush-v4")
    try:
        env.reset(seed=0)
        origin = env.unwrapped.initial_gripper_xpos.copy()
    finally:
        env.close()
    result = infer_spec("FetchPush-v4", origin=origin, progress=False)
    assert result.group.order == 1
    mirror = next(e for e in result.elements if np.allclose(e.element, np.diag([1.0, -1.0, 1.0])))
    assert mirror.status == "no map" and "robot0:" in mirror.reason, mirror.reason
    assert all(e.reason.startswith("no state map") for e in result.dropped)


def test_swimmer_keeps_its_mirror_and_drops_the_turns_for_the_reward():
    result = infer_spec("Swimmer-v5", seed=3, progress=False)
    assert result.group == Group.from_matrices(torch.tensor([[[1.0, 0.0], [0.0, -1.0]]], dtype=torch.float64))
    mirror = next(e for e in result.kept if e.label != "identity")
    assert mirror.status == "exact"
    turns = [e for e in result.elements if e.label.startswith("rotation")]
    assert turns and all(not e.kept and "forward" in e.reason for e in turns)
    assert verify("Swimmer-v5", result.group, spec=result.spec, seed=11, progress=False).passed


def test_ant_mirror_permutes_its_legs():
    result = infer_spec("Ant-v5", seed=5, progress=False)
    y_mirror = torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64))
    assert result.group == Group.from_matrices(y_mirror[None])
    mirror = next(e for e in result.kept if e.label != "identity")
    assert mirror.status == "exact"
    S = np.asarray(mirror.state_matrix)
    legs = S[7:15, 7:15]  # the 8 leg joints: a signed permutation that swaps legs, not sign flips
    assert np.allclose(np.abs(legs).sum(0), 1) and not np.allclose(np.abs(legs), np.eye(8))
    x_mirror = next(e for e in result.elements if np.allclose(e.element, np.diag([-1.0, 1.0, 1.0])))
    assert not x_mirror.kept and "forward" in x_mirror.reason
    report = verify("Ant-v5", result.group, spec=result.spec, seed=7, progress=False)
    assert report.passed and {c.status for c in report.checks} == {"exact"}, str(report)


def test_half_cheetah_has_only_the_identity():
    result = infer_spec("HalfCheetah-v5", progress=False)
    assert result.group.order == 1
    assert all(not e.kept and e.reason for e in result.dropped)


@pytest.mark.parametrize("env_id", ["Ant-v5", "Reacher-v5"])
def test_a_state_map_moves_every_body_where_the_isometry_puts_it(env_id):
    """Set a random state and its image: every body lands on G times some body (physics, not a
    table); the elements drawn at random from those the model admits."""
    import mujoco

    rng = np.random.default_rng()
    env = make_env(env_id)
    try:
        env.reset(seed=int(rng.integers(1000)))
        for _ in range(int(rng.integers(1, 15))):
            env.step(env.action_space.sample())
        raw = env.unwrapped
        m, d = raw.model, raw.data
        dim = 3 if env_id == "Ant-v5" else 2
        cands = Group.octahedral(full=True) if dim == 3 else Group.o2().discretize(8)
        tried = 0
        for k in rng.permutation(cands.order):
            G = np.eye(3)
            G[:dim, :dim] = cands.elements[k].numpy()
            try:
                sm = state_map(m, G)
            except NoStateMap:
                continue
            s = np.concatenate([d.qpos, d.qvel])
            mujoco.mj_forward(m, d)
            before = d.xpos.copy()
            image = sm.state_matrix @ s + sm.state_offset
            raw.set_state(image[: m.nq], image[m.nq :])
            after = d.xpos.copy()
            raw.set_state(s[: m.nq], s[m.nq :])
            gap = np.abs((before @ G.T)[:, None, :] - after[None, :, :]).max(-1).min(1)
            assert gap.max() < 1e-9, (env_id, G.tolist(), gap.max())
            tried += 1
            if tried == 3:
                break
        assert tried >= 2
    finally:
        env.close()


def test_save_load_register(tmp_path):
    result = infer_spec("Swimmer-v5", progress=False)
    path = result.save(tmp_path / "spec.json")
    back = SpecInference.load(path)
    assert back.group == result.group and back.env_id == "Swimmer-v5"
    obs = np.random.default_rng(0).normal(size=(3, result.obs_size))
    for k in range(result.group.order):
        assert np.allclose(back.spec.transform_obs(back.group, k, obs), result.spec.transform_obs(result.group, k, obs))
    try:
        spec = back.register()
        assert get_spec("Swimmer-v5") is spec
        assert verify("Swimmer-v5", progress=False).passed  # the registered spec and its group
    finally:
        catalogue._REGISTRY.pop("Swimmer-v5", None)


def test_load_refuses_what_is_not_an_inference(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        SpecInference.load(bad)
    bad.write_text('{"env_id": "Swimmer-v5"}')
    with pytest.raises(ValueError, match="not an infer_spec file"):
        SpecInference.load(bad)
    with pytest.raises(ValueError, match="directory"):
        SpecInference.load(tmp_path)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(env_id=3), TypeError, "env_id"),
    (dict(group="D4"), TypeError, "group"),
    (dict(group=Group.o2()), ValueError, "continuous"),
    (dict(seed=-1), ValueError, "seed"),
    (dict(rtol=2.0), ValueError, "rtol"),
    (dict(num_states=0), ValueError, "num_states"),
])
def test_bad_arguments_are_named(kwargs, error, match):
    kwargs = {"env_id": "Swimmer-v5", **kwargs}
    with pytest.raises(error, match=match):
        infer_spec(progress=False, **kwargs)


def test_a_planar_group_needs_a_planar_model():
    with pytest.raises(ValueError, match="planar"):
        infer_spec("Ant-v5", Group.dihedral(2), progress=False)


def test_an_array_env_without_an_effector_is_refused():
    with pytest.raises(ValueError, match="effector"):
        infer_spec("MountainCar-v0", progress=False)


# ----------------------------------------------------------------------------- a model of our own

_ARM_XML = """
<mujoco>
  <option timestep="0.01"/>
  <worldbody>
    <body name="base" pos="{cx} {cy} 0" quat="{qw} 0 0 {qz}">
      <joint name="shoulder" type="hinge" axis="0 0 1" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="1"/>
      <body name="forearm" pos="0.2 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-2.5 2.5" limited="true" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.15 0 0" size="0.02" mass="0.5"/>
        <site name="tip" pos="0.15 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="shoulder" gear="2" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="elbow" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""


def _offset_arm_class():
    import gymnasium as gym
    from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

    class OffsetArm(MujocoEnv):
        """A planar arm whose base sits at ``centre``, its frame turned; the observation has the
        tip's world xy, the reward minus its squared distance from the base."""

        metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"], "render_fps": 50}

        def __init__(self, path, centre, **kwargs):
            self.centre = np.asarray(centre, dtype=np.float64)
            space = gym.spaces.Box(-np.inf, np.inf, (8,), np.float64)
            MujocoEnv.__init__(self, path, 2, observation_space=space, **kwargs)

        def step(self, action):
            self.do_simulation(action, self.frame_skip)
            tip = self.data.site("tip").xpos[:2]
            reward = -float(np.sum((tip - self.centre[:2]) ** 2)) - 0.01 * float(np.sum(np.square(action)))
            return self._get_obs(), reward, False, False, {}

        def _get_obs(self):
            q, v = self.data.qpos, self.data.qvel
            return np.concatenate([np.cos(q), np.sin(q), v, self.data.site("tip").xpos[:2]])

        def reset_model(self):
            q = self.init_qpos + self.np_random.uniform(-1, 1, self.model.nq)
            v = self.init_qvel + self.np_random.uniform(-0.1, 0.1, self.model.nv)
            self.set_state(q, v)
            return self._get_obs()

    return OffsetArm


def test_a_model_of_our_own_off_the_origin_and_turned(tmp_path):
    """A planar arm at a random base point, its frame turned by a random angle: about its base
    every element of D8 is exact, the observation's origin is the base in the tip's components;
    about the world origin only elements that fix the base pass."""
    import gymnasium as gym

    rng = np.random.default_rng()
    centre, turn = rng.uniform(-1, 1, 2), float(rng.uniform(0, np.pi))
    path = tmp_path / "arm.xml"
    path.write_text(_ARM_XML.format(cx=centre[0], cy=centre[1], qw=np.cos(turn / 2), qz=np.sin(turn / 2)))
    env_id = f"OffsetArm{rng.integers(10**9)}-v0"
    arm = _offset_arm_class()
    gym.register(env_id, entry_point=lambda **kw: arm(str(path), [*centre, 0.0], **kw), max_episode_steps=50)
    try:
        about_base = infer_spec(env_id, origin=[*centre, 0.0], seed=int(rng.integers(1000)), progress=False)
        assert about_base.group == Group.o2().discretize(8), (centre, turn, str(about_base))
        assert {e.status for e in about_base.kept} == {"exact"}
        assert np.allclose(about_base.obs_origin[6:], centre, atol=1e-9)
        assert verify(env_id, about_base.group, spec=about_base.spec, progress=False).passed
        # about the world origin only an element that fixes the base can pass (a mirror line
        # through the origin that the base happens to lie on, to the geometric tolerance)
        about_zero = infer_spec(env_id, progress=False)
        for e in about_zero.kept:
            g = np.asarray(e.element)
            assert np.linalg.norm(g @ centre - centre) < 0.05, (centre, turn, e.label)
    finally:
        gym.registry.pop(env_id, None)
