"""Kinematic sampling: real MJCF files, real forward kinematics, checked against MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

pytest.importorskip("pytorch_kinematics")
mujoco = pytest.importorskip("mujoco")
gym = pytest.importorskip("gymnasium")

from torchsym.envs import kinematics, sample_kinematics  # noqa: E402


@pytest.fixture(scope="module")
def fetch_env():
    gr = pytest.importorskip("gymnasium_robotics")
    gym.register_envs(gr)
    env = gym.make("FetchPush-v4")
    obs, _ = env.reset(seed=1)
    yield env, np.array(obs["observation"][:3], dtype=np.float64)
    env.close()


@pytest.mark.parametrize(
    "env_id, dim",
    [("InvertedPendulum-v5", 2), ("Reacher-v5", 2), ("FetchPush-v4", 3)],
    ids=["pendulum", "reacher", "fetch"],
)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["f32", "f64"])
def test_shape_and_dtype(env_id, dim, dtype):
    pts = sample_kinematics(env_id, 50, dtype=dtype)
    assert pts.shape == (50, dim)
    assert pts.dtype == dtype
    assert pts.device.type == "cpu"
    assert torch.isfinite(pts).all()


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Reacher-v5", "FetchPush-v4"])
def test_same_seed_same_buffer_other_seed_other_buffer(env_id):
    a = sample_kinematics(env_id, 100, seed=7)
    assert torch.equal(a, sample_kinematics(env_id, 100, seed=7))
    assert not torch.equal(a, sample_kinematics(env_id, 100, seed=8))


def test_reacher_matches_mujoco_fingertip():
    env = gym.make("Reacher-v5")
    env.reset(seed=0)
    model, data = env.unwrapped.model, env.unwrapped.data
    q = kinematics._joints("Reacher-v5", 20, 3)
    pts = sample_kinematics("Reacher-v5", 20, seed=3, dtype=torch.float64)
    expected = []
    for qi in q.numpy():
        data.qpos[:2] = qi
        mujoco.mj_forward(model, data)
        expected.append(env.unwrapped.get_body_com("fingertip")[:2].copy())
    env.close()
    np.testing.assert_allclose(pts.numpy(), np.array(expected), atol=1e-5)
    # float32 agrees as well
    np.testing.assert_allclose(sample_kinematics("Reacher-v5", 20, seed=3).numpy(),
                               np.array(expected), atol=1e-5)


def test_reacher_joint_limits_come_from_the_xml():
    bounds = kinematics._model("Reacher-v5").bounds
    assert bounds.tolist() == [[-math.pi, math.pi], [-3.0, 3.0]]  # joint0 unlimited


def test_reacher_buffer_fills_the_annulus():
    pts = sample_kinematics("Reacher-v5", 20000, seed=0, dtype=torch.float64)
    r = pts.norm(dim=1)
    assert r.max() <= 0.21 + 1e-6
    # |joint1| <= 3 keeps the tip at r >= sqrt(0.1^2 + 0.11^2 - 2 0.011 cos 0.1415...) ~ 0.0179
    assert r.min() >= 0.0179 - 1e-4
    assert r.max() > 0.209 and r.min() < 0.03
    angle = torch.atan2(pts[:, 1], pts[:, 0])
    counts = torch.histc(angle, bins=8, min=-math.pi, max=math.pi)
    assert counts.min() > 0.8 * counts.mean()  # every direction about equally covered


def test_fetch_reset_configuration_is_the_origin(fetch_env):
    model = kinematics._model("FetchPush-v4")
    q0 = torch.tensor(
        [[float(fetch_env[0].unwrapped.data.joint(n).qpos[0]) for n in model.joints]],
        dtype=torch.float64,
    )
    pts = kinematics._points("FetchPush-v4", q0, device=torch.device("cpu"), dtype=torch.float64)
    np.testing.assert_allclose(pts.numpy(), np.zeros((1, 3)), atol=1e-9)


def test_fetch_torso_frame_is_world_aligned(fetch_env):
    # the chain is rooted at robot0:torso_lift_link: its axes must be the world's for the
    # buffer to share the exploration buffer's frame
    rot = kinematics._model("FetchPush-v4").rotation
    np.testing.assert_allclose(rot.numpy(), np.eye(3), atol=1e-9)


def test_fetch_matches_mujoco_grip_site_minus_reset(fetch_env):
    env, reset_grip = fetch_env
    model, data = env.unwrapped.model, env.unwrapped.data
    joints = kinematics._model("FetchPush-v4").joints
    assert len(joints) == 7
    q = kinematics._joints("FetchPush-v4", 5, 11)
    pts = sample_kinematics("FetchPush-v4", 5, seed=11)
    expected = []
    for qi in q.numpy():
        for name, v in zip(joints, qi):
            data.joint(name).qpos[0] = v
        mujoco.mj_forward(model, data)
        expected.append(data.site("robot0:grip").xpos - reset_grip)
    np.testing.assert_allclose(pts.numpy(), np.array(expected), atol=1e-4)


def test_fetch_joints_within_limits():
    q = kinematics._joints("FetchPush-v4", 5000, 0)
    bounds = kinematics._model("FetchPush-v4").bounds
    assert (q >= bounds[:, 0]).all() and (q <= bounds[:, 1]).all()
    assert bounds[0].tolist() == pytest.approx([-1.6056, 1.6056])  # shoulder pan, from the XML
    assert bounds[2].tolist() == pytest.approx([-math.pi, math.pi])  # upperarm roll, unlimited


def test_pendulum_band():
    pts = sample_kinematics("InvertedPendulum-v5", 5000, dtype=torch.float64)
    assert pts[:, 0].min() >= -1 and pts[:, 0].max() <= 1  # slider range in the XML
    assert pts[:, 0].min() < -0.99 and pts[:, 0].max() > 0.99
    assert pts[:, 1].min() >= math.cos(0.2) - 1e-12 and pts[:, 1].max() <= 1


def test_unknown_env_lists_supported_ids():
    with pytest.raises(ValueError, match="Reacher-v5.*FetchPush-v4|FetchPush-v4.*Reacher-v5"):
        sample_kinematics("Hopper-v5", 10)


@pytest.mark.parametrize("n", [0, -3, 2.5, True], ids=["zero", "negative", "float", "bool"])
def test_bad_n_raises(n):
    with pytest.raises(ValueError, match="n must be"):
        sample_kinematics("Reacher-v5", n)


def test_missing_pytorch_kinematics_names_the_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pk(name, *args, **kwargs):
        if name == "pytorch_kinematics":
            raise ImportError("No module named 'pytorch_kinematics'")
        return real_import(name, *args, **kwargs)

    kinematics._model.cache_clear()
    monkeypatch.setattr(builtins, "__import__", no_pk)
    try:
        with pytest.raises(ImportError, match=r"torchsym\[envs\]"):
            sample_kinematics("Reacher-v5", 10)
    finally:
        monkeypatch.undo()
        kinematics._model.cache_clear()
        kinematics._chain_on.cache_clear()
