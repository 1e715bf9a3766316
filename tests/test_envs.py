"""Specification of torchsym.envs: exploration actor, end-effector abstractions, coverage buffer.

Real MuJoCo environments (CPU) with small buffers.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

gym = pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

import torchsym  # noqa: E402
from torchsym.envs import (  # noqa: E402
    ExplorationActor,
    collect,
    coverage,
    coverage_subsample,
    farthest_point_subsample,
    get_effector,
    register_effector,
    registered_effectors,
    voxel_downsample,
)
from torchsym.envs import effectors as effectors_module  # noqa: E402


class ActionLog:
    """Effector that records (applied ctrl..., steps since reset): MuJoCo's ``data.ctrl`` is the
    action of the last step, 0 right after a reset."""

    def reset(self, env, obs):
        self.t = -1

    def point(self, env, obs):
        self.t += 1
        return [*env.unwrapped.data.ctrl.tolist(), float(self.t)]


@pytest.fixture
def registry_guard():
    saved = dict(effectors_module._REGISTRY)
    yield
    effectors_module._REGISTRY.clear()
    effectors_module._REGISTRY.update(saved)


# --- exploration actor -------------------------------------------------------------------------

def test_actor_grid_is_nested_loop_order():
    space = gym.spaces.Box(np.array([-1.0, 0.0, -3.0]), np.array([1.0, 2.0, 3.0]), dtype=np.float64)
    actor = ExplorationActor(space, steps=3)
    axes = [np.linspace(-1, 1, 3), np.linspace(0, 2, 3), np.linspace(-3, 3, 3)]
    assert actor.grid.tolist() == [list(c) for c in itertools.product(*axes)]


def test_actor_reset_actions_cycle_through_grid_and_random_ones_come_from_it():
    actor = ExplorationActor(gym.spaces.Box(-1.0, 1.0, (2,)), steps=2, seed=3)
    resets = [actor.reset_action().tolist() for _ in range(6)]
    order = [[-1, -1], [-1, 1], [1, -1], [1, 1]]
    assert resets == order + order[:2]
    grid = {tuple(r) for r in order}
    assert all(tuple(actor.random_action().tolist()) in grid for _ in range(50))


def test_actor_random_actions_are_seeded():
    space = gym.spaces.Box(-1.0, 1.0, (2,))

    def draws(seed):
        actor = ExplorationActor(space, 5, seed=seed)
        return np.stack([actor.random_action() for _ in range(20)])

    assert np.array_equal(draws(7), draws(7))
    assert not np.array_equal(draws(7), draws(8))


def test_first_actions_after_each_reset_follow_nested_loop_order_in_a_real_env():
    pts = collect("Reacher-v5", 306, steps=2, oversample=1, progress=False, effector=ActionLog())
    first = pts[pts[:, 2] == 1][:, :2]  # the step right after each reset (50-step episodes)
    assert first.shape[0] >= 5
    order = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], dtype=first.dtype)
    expected = order[torch.arange(first.shape[0]) % 4]
    assert torch.equal(first, expected)
    assert torch.equal(pts[pts[:, 2] == 0][:, :2], torch.zeros_like(pts[pts[:, 2] == 0][:, :2]))
    assert set(pts[pts[:, 2] > 0][:, :2].abs().flatten().tolist()) == {1.0}


def test_terminated_states_are_dropped_and_the_env_is_reset():
    pts = collect("InvertedPendulum-v5", 400, steps=3, oversample=1, progress=False,
                  effector=lambda env, obs: [np.cos(env.unwrapped.data.qpos[1]), 0.0])
    assert pts.shape == (400, 2)
    assert float(pts[:, 0].min()) >= np.cos(0.2)


def test_an_action_space_that_is_neither_box_nor_discrete_is_a_clear_type_error():
    with pytest.raises(TypeError, match=r"MyArm-v0 has MultiBinary\(2\).*needs a Box or Discrete|needs a Box or "
                                        r"Discrete action space; MyArm-v0 has MultiBinary"):
        ExplorationActor(gym.spaces.MultiBinary(2), env_id="MyArm-v0")


@pytest.mark.parametrize("kwargs, match", [
    (dict(steps=1), "steps"), (dict(seed=-1), "seed"), (dict(num_envs=0), "num_envs"),
    (dict(max_steps=0), "max_steps"), (dict(oversample=0.5), "oversample"),
], ids=["steps", "seed", "num_envs", "max_steps", "oversample"])
def test_bad_collect_arguments_are_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        collect("Reacher-v5", 10, progress=False, **kwargs)


def test_max_steps_stops_early_with_a_warning():
    with pytest.warns(RuntimeWarning, match="max_steps"):
        pts = collect("Reacher-v5", 100, max_steps=20, oversample=1, progress=False)
    assert pts.shape == (21, 2)  # the reset point and 20 steps


# --- seeding ------------------------------------------------------------------------------------

def test_same_seed_gives_the_same_buffer():
    a = collect("Reacher-v5", 300, seed=4, progress=False)
    b = collect("Reacher-v5", 300, seed=4, progress=False)
    c = collect("Reacher-v5", 300, seed=5, progress=False)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_vector_env_collects_in_parallel_and_is_seeded():
    a = collect("Reacher-v5", 300, seed=1, num_envs=2, progress=False)
    b = collect("Reacher-v5", 300, seed=1, num_envs=2, progress=False)
    assert a.shape == (300, 2)
    assert torch.equal(a, b)
    assert float(a.norm(dim=1).max()) <= 0.21 + 1e-6


def test_vector_env_follows_the_actor_per_sub_env():
    pts = collect("Reacher-v5", 408, steps=2, oversample=1, num_envs=2, progress=False,
                  effector=ActionLog())
    first = pts[pts[:, 2] == 1][:, :2]
    order = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], dtype=first.dtype)
    assert first.shape[0] >= 6
    assert torch.equal(first, order[torch.arange(first.shape[0]) % 4])


# --- end-effector abstractions --------------------------------------------------------------------

def test_inverted_pendulum_points_are_cart_x_and_cos_angle():
    pts = collect("InvertedPendulum-v5", 300, progress=False)
    assert pts.shape == (300, 2)
    assert float(pts[:, 1].min()) >= 0.98 and float(pts[:, 1].max()) <= 1.0
    assert float(pts[:, 0].abs().max()) <= 1.0


def test_reacher_points_are_the_fingertip_in_its_annulus():
    pts = collect("Reacher-v5", 300, progress=False)
    assert pts.shape == (300, 2)
    r = pts.norm(dim=1)
    assert float(r.max()) <= 0.21 + 1e-6 and float(r.min()) >= 0.01 - 1e-6
    assert float(r.max()) > 0.2  # the arm stretches out


def test_fetch_points_are_the_gripper_relative_to_its_reset_position():
    pytest.importorskip("gymnasium_robotics")
    pts = collect("FetchPush-v4", 120, oversample=1, progress=False, env_kwargs={"max_episode_steps": 50})
    assert pts.shape == (120, 3)
    assert torch.equal(pts[0], torch.zeros(3, dtype=pts.dtype))
    assert torch.equal(pts[51], torch.zeros(3, dtype=pts.dtype))  # the second reset (50 steps)
    assert float(pts.abs().max()) < 1.0 and float(pts[1:51].norm(dim=1).max()) > 0.01


def test_fetch_explores_in_200_step_episodes_by_default():
    pytest.importorskip("gymnasium_robotics")
    from torchsym.envs.explore import EXPLORATION_DEFAULTS

    assert EXPLORATION_DEFAULTS["FetchPush-v4"]["env_kwargs"] == {"max_episode_steps": 200}
    pts = collect("FetchPush-v4", 260, oversample=1, progress=False)
    zero = torch.zeros(3, dtype=pts.dtype)
    assert torch.equal(pts[201], zero) and not torch.equal(pts[51], zero)  # one reset, after 200


def test_unknown_env_id_lists_the_registered_ones():
    with pytest.raises(ValueError, match=r"Reacher-v5") as err:
        collect("NoSuchEnv-v0", 10, progress=False)
    for env_id in ("InvertedPendulum-v5", "Reacher-v5", "FetchPush-v4"):
        assert env_id in str(err.value)


def test_user_registered_function_effector(registry_guard):
    def cart_and_cos(env, obs):
        qpos = env.unwrapped.data.qpos
        return [qpos[0], np.cos(qpos[1])]

    register_effector("InvertedDoublePendulum-v5", cart_and_cos)
    assert "InvertedDoublePendulum-v5" in registered_effectors()
    pts = collect("InvertedDoublePendulum-v5", 100, progress=False)
    assert pts.shape == (100, 2) and float(pts[:, 1].min()) > 0.5


def test_an_effector_returning_a_view_of_the_live_state_records_every_point(registry_guard):
    # qpos[:1] is a view into the simulator; each recorded point must be a copy
    register_effector("InvertedDoublePendulum-v5", lambda env, obs: env.unwrapped.data.qpos[:2])
    pts = collect("InvertedDoublePendulum-v5", 60, progress=False)
    assert len(torch.unique(pts, dim=0)) > 30


def test_user_registered_object_effector_gets_its_own_state(registry_guard):
    class CartFromReset:
        def reset(self, env, obs):
            self.start = float(env.unwrapped.data.qpos[0])

        def point(self, env, obs):
            return [float(env.unwrapped.data.qpos[0]) - self.start, 0.0]

    proto = CartFromReset()
    register_effector("InvertedPendulum-v5", proto)
    pts = collect("InvertedPendulum-v5", 50, oversample=1, progress=False)
    assert float(pts[0, 0]) == 0.0
    assert not hasattr(proto, "start")  # collect works on a copy
    assert get_effector("InvertedPendulum-v5") is not proto


def test_register_effector_rejects_what_is_not_an_effector():
    with pytest.raises(TypeError, match="reset"):
        register_effector("X-v0", 3)
    with pytest.raises(ValueError, match="env_id"):
        register_effector("", lambda env, obs: [0.0, 0.0])


# --- coverage buffer ----------------------------------------------------------------------------

def _clustered_stream(seed=0):
    g = torch.Generator().manual_seed(seed)
    dense = 0.05 * torch.randn(5000, 2, generator=g, dtype=torch.float64)  # lingering at reset
    edge = torch.rand(100, 2, generator=g, dtype=torch.float64) * 2 - 1  # rare far visits
    corners = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [1.0, -1.0]]).double()
    return torch.cat([dense, edge, corners])


def test_coverage_subsample_keeps_the_extremes():
    pts = _clustered_stream()
    kept = coverage_subsample(pts, 200)
    assert kept.shape == (200, 2)
    for corner in pts[-4:]:
        assert bool((kept == corner).all(dim=1).any())
    assert torch.equal(kept.amin(0), pts.amin(0)) and torch.equal(kept.amax(0), pts.amax(0))


def test_coverage_subsample_covers_better_than_a_random_subset():
    pts = _clustered_stream()
    kept = coverage_subsample(pts, 200)
    rand = pts[torch.randperm(pts.shape[0], generator=torch.Generator().manual_seed(0))[:200]]
    ours, theirs = coverage(kept, reference=pts), coverage(rand, reference=pts)
    assert ours.covering_radius < 0.5 * theirs.covering_radius
    assert ours.occupied_fraction > theirs.occupied_fraction


def test_coverage_subsample_removes_duplicates():
    base = torch.rand(50, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    stream = base.repeat(40, 1)  # each point visited 40 times
    kept = coverage_subsample(stream, 100)
    assert kept.shape == (50, 3) and torch.unique(kept, dim=0).shape[0] == 50


def test_voxel_downsample_keeps_one_point_per_voxel():
    pts = torch.tensor([[0.0, 0.0], [0.05, 0.05], [0.5, 0.5], [0.55, 0.52], [0.99, 0.0]])
    assert voxel_downsample(pts, 0.1).tolist() == [0, 2, 4]


def test_farthest_point_subsample_starts_far_and_spreads():
    pts = torch.tensor([[0.0, 0.0], [0.1, 0.0], [5.0, 0.0], [-1.0, 0.0], [2.0, 0.0]])
    assert farthest_point_subsample(pts, 3).tolist() == [2, 3, 4]


def test_large_buffers_use_the_voxel_path():
    pts = torch.rand(60_000, 2, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    kept = coverage_subsample(pts, 25_000, generator=torch.Generator().manual_seed(0))
    assert kept.shape == (25_000, 2)
    assert coverage(kept, bins=50).occupied_fraction == 1.0


def test_coverage_report_on_a_grid():
    grid = torch.cartesian_prod(torch.linspace(0, 1, 10), torch.linspace(0, 1, 10)).double()
    rep = coverage(grid, bins=10)
    assert rep.num_points == 100 and rep.occupied_fraction == 1.0 and rep.bins == (10, 10)
    assert rep.mean_nn_distance == pytest.approx(1 / 9)
    assert coverage(grid[:50], bins=10).occupied_fraction == 0.5  # 5 columns of x in 10 bins
    assert coverage(grid[:50], reference=grid).covering_radius == pytest.approx(5 / 9)
    line = torch.stack([torch.linspace(0, 1, 20), torch.zeros(20)], 1)
    assert coverage(line, bins=10).bins == (10, 1)


# --- end to end -----------------------------------------------------------------------------------

def test_reacher_buffer_is_discovered_as_O2():
    report = torchsym.discover(collect("Reacher-v5", 1000, progress=False))
    assert report.group.name == "O(2)"


def test_inverted_pendulum_buffer_is_discovered_as_D1():
    report = torchsym.discover(collect("InvertedPendulum-v5", 1000, progress=False))
    assert report.group.name == "D1"


def test_discover_takes_an_env_id():
    import torchsym

    rep = torchsym.discover("Reacher-v5", buffer_size=600, progress=False)
    assert rep.num_points == 600 and rep.group.name == "O(2)"
    assert rep.params["split"] == "blocks"  # the explored buffer is in stream order
    kin = torchsym.discover("Reacher-v5", buffer_size=600, source="kinematics")
    assert kin.group.name == "O(2)" and kin.params["split"] == "random"
    with pytest.raises(ValueError, match="source must be one of \\('explore', 'kinematics'\\)"):
        torchsym.discover("Reacher-v5", buffer_size=600, source="magic")
    with pytest.raises(ValueError, match="buffer_size applies to an env id"):
        torchsym.discover(torch.zeros(10, 2), buffer_size=5)
