"""Specification of torchsym.models: the reference RL networks (Q-network, critic, actor)."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib
import torch
from torch import nn

from torchsym.groups import Group
from torchsym.groups import representations as reps
from torchsym.models import EquivariantActor, EquivariantCritic, EquivariantQNetwork
from torchsym.nn import TORCH_INIT_GAIN, EquivariantLinear, check_equivariance

ROOT = Path(__file__).resolve().parents[1]
ATOL = 1e-5
HIDDEN = (32, 32)


def _action_perms(group: Group, directions: torch.Tensor) -> torch.Tensor:
    """``(|G|, |A|)``: action j goes to the action whose direction is ``g @ directions[j]``."""
    moved = torch.einsum("gij,aj->gai", group.elements, directions)
    dist = (moved[:, :, None] - directions[None, None]).abs().amax(-1)
    return dist.argmin(-1)


def cartpole():
    """C2 = {I, -I}: the mirror x -> -x flips all four of (x, x_dot, theta, theta_dot) and
    swaps push-left / push-right."""
    g = Group.cyclic(2)
    obs = reps.standard(g) + reps.standard(g)
    return g, obs, reps.permutation(g, [[0, 1], [1, 0]], name="swap"), reps.det(g)


def reacher():
    """D1 = {I, diag(1, -1)}: Reacher-v5's mirror y -> -y, q -> -q.

    obs = cos q (2, invariant), sin q (2, sign), target xy (standard), qvel (2, sign),
    fingertip - target xy (standard); torques (2, sign); discrete actions: the four unit
    pushes +x, -x, +y, -y (the mirror swaps +y and -y).
    """
    g = Group.dihedral(1)
    sign = reps.Representation(g, torch.tensor([1.0, -1.0])[:, None, None], name="sign")
    obs = reps.direct_sum(
        reps.trivial(g, 2), sign, sign, reps.standard(g), sign, sign, reps.standard(g)
    )
    act = sign + sign
    dirs = torch.tensor([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=torch.float64)
    return g, obs, reps.permutation(g, _action_perms(g, dirs)), act


def d4_grid():
    """D4 on a planar position and velocity; force in the plane plus an invariant throttle;
    discrete actions: the four unit moves."""
    g = Group.dihedral(4)
    obs = reps.standard(g) + reps.standard(g) + reps.det(g)
    act = reps.standard(g) + reps.trivial(g)
    dirs = torch.tensor([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=torch.float64)
    return g, obs, reps.permutation(g, _action_perms(g, dirs)), act


SETUPS = {"C2-cartpole": cartpole, "D1-reacher": reacher, "D4-grid": d4_grid}


@pytest.fixture(params=list(SETUPS), ids=list(SETUPS))
def setup(request):
    torch.manual_seed(0)
    return SETUPS[request.param]()


class _Cat(nn.Module):
    """Actor as one map obs -> [mean, log_std] (for check_equivariance)."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor

    def forward(self, x):
        return torch.cat(self.actor(x), -1)


class _Joint(nn.Module):
    """Critic as one map [obs, act] -> Q (for check_equivariance)."""

    def __init__(self, critic):
        super().__init__()
        self.critic = critic

    def forward(self, x):
        return self.critic(x[:, : self.critic.obs_size], x[:, self.critic.obs_size :])


# ----------------------------------------------------------------------------- equivariance


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_q_values_permute_like_the_actions(setup, mode):
    g, obs, perm, _ = setup
    q = EquivariantQNetwork(g, obs, perm, hidden=HIDDEN).train(mode == "train")
    assert check_equivariance(q, g, obs, perm) <= ATOL


def test_models_start_at_nn_linear_scale_unless_told(setup):
    g, obs, perm, act = setup
    nets = [EquivariantQNetwork(g, obs, perm, hidden=HIDDEN),
            EquivariantCritic(g, obs, act, hidden=HIDDEN), EquivariantActor(g, obs, act, hidden=HIDDEN)]
    for net in nets:
        gains = {m.init_gain for m in net.modules() if isinstance(m, EquivariantLinear)}
        assert gains == {TORCH_INIT_GAIN}
    q = EquivariantQNetwork(g, obs, perm, hidden=HIDDEN, init_gain=1.0)
    assert {m.init_gain for m in q.modules() if isinstance(m, EquivariantLinear)} == {1.0}


def test_cartpole_mirror_swaps_left_and_right_values():
    g, obs, perm, _ = cartpole()
    q = EquivariantQNetwork(g, obs, perm, hidden=HIDDEN)
    s = torch.randn(16, 4)
    torch.testing.assert_close(q(-s), q(s).flip(-1), atol=ATOL, rtol=0)


def test_critic_is_invariant(setup):
    g, obs, _, act = setup
    critic = EquivariantCritic(g, obs, act, hidden=HIDDEN)
    assert check_equivariance(_Joint(critic), g, obs + act, reps.trivial(g)) <= ATOL
    assert critic(torch.randn(7, obs.size), torch.randn(7, act.size)).shape == (7, 1)


@pytest.mark.parametrize("state_dependent", [True, False], ids=["state-std", "param-std"])
def test_actor_mean_equivariant_and_log_std_invariant(setup, state_dependent):
    g, obs, _, act = setup
    actor = EquivariantActor(g, obs, act, hidden=HIDDEN, state_dependent_std=state_dependent)
    out_rep = act + reps.trivial(g, act.size)
    assert check_equivariance(_Cat(actor), g, obs, out_rep) <= ATOL
    mean, log_std = actor(torch.randn(5, obs.size))
    assert mean.shape == log_std.shape == (5, act.size)


def test_actor_log_std_is_shared_within_a_rotation_block():
    g, obs, _, act = d4_grid()  # act = standard (mixed by rotations) + trivial
    actor = EquivariantActor(g, obs, act, hidden=HIDDEN)
    assert actor.std_class.tolist() == [0, 0, 1]
    _, log_std = actor(torch.randn(9, obs.size))
    assert torch.equal(log_std[:, 0], log_std[:, 1])


def test_actor_gaussian_density_is_equivariant():
    g, obs, _, act = d4_grid()
    actor = EquivariantActor(g, obs, act, hidden=HIDDEN)
    s, a = torch.randn(6, obs.size), torch.randn(6, act.size)
    mats_o, mats_a = obs.matrices.float(), act.matrices.float()
    mean, log_std = actor(s)
    base = torch.distributions.Normal(mean, log_std.exp()).log_prob(a).sum(-1)
    for k in range(g.order):
        m2, ls2 = actor(s @ mats_o[k].T)
        moved = torch.distributions.Normal(m2, ls2.exp()).log_prob(a @ mats_a[k].T).sum(-1)
        torch.testing.assert_close(moved, base, atol=1e-4, rtol=0)


# ----------------------------------------------------------------------------- export, save/load


def test_export_matches_in_eval_mode(setup):
    g, obs, perm, act = setup
    s, a = torch.randn(8, obs.size), torch.randn(8, act.size)
    q = EquivariantQNetwork(g, obs, perm, hidden=HIDDEN).eval()
    torch.testing.assert_close(q.export()(s), q(s), atol=1e-6, rtol=0)
    critic = EquivariantCritic(g, obs, act, hidden=HIDDEN).eval()
    joint = torch.cat([s, a], -1)
    torch.testing.assert_close(critic.export()(joint), critic(s, a), atol=1e-6, rtol=0)
    actor = EquivariantActor(g, obs, act, hidden=HIDDEN).eval()
    plain = actor.export()(s)
    torch.testing.assert_close(plain[:, : act.size], actor(s)[0], atol=1e-6, rtol=0)


def _round_trip(model, make):
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    buf.seek(0)
    fresh = make()
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    return fresh


def test_save_load_round_trips_exactly(setup):
    g, obs, perm, act = setup
    s, a = torch.randn(8, obs.size), torch.randn(8, act.size)
    makers = {
        "q": (lambda: EquivariantQNetwork(g, obs, perm, hidden=HIDDEN), lambda m: m(s)),
        "critic": (lambda: EquivariantCritic(g, obs, act, hidden=HIDDEN), lambda m: m(s, a)),
        "actor": (
            lambda: EquivariantActor(g, obs, act, hidden=HIDDEN, state_dependent_std=False),
            lambda m: torch.cat(m(s), -1),
        ),
    }
    for name, (make, run) in makers.items():
        torch.manual_seed(1)
        model = make()
        with torch.no_grad():
            for p in model.parameters():
                p.add_(0.1)  # make sure the state differs from a fresh init
        torch.manual_seed(2)
        fresh = _round_trip(model, make)
        assert torch.equal(run(fresh), run(model)), name
        assert model.state_dict().keys() == model.eval().state_dict().keys(), name


# ----------------------------------------------------------------------------- errors


def test_wrong_observation_size_is_a_clear_error():
    g, obs, perm, act = cartpole()
    q = EquivariantQNetwork(g, obs, perm, hidden=HIDDEN)
    with pytest.raises(ValueError, match=r"obs must have last dimension obs_rep.size=4"):
        q(torch.randn(3, 5))
    critic = EquivariantCritic(g, obs, act, hidden=HIDDEN)
    with pytest.raises(ValueError, match=r"act must have last dimension act_rep.size=1"):
        critic(torch.randn(3, 4), torch.randn(3, 2))
    with pytest.raises(ValueError, match="same batch shape"):
        critic(torch.randn(3, 4), torch.randn(2, 1))
    actor = EquivariantActor(g, obs, act, hidden=HIDDEN)
    with pytest.raises(ValueError, match=r"obs must have last dimension"):
        actor(torch.randn(4, 3))


def test_representation_of_another_group_is_a_clear_error():
    g, obs, perm, act = cartpole()
    other = Group.dihedral(1)
    with pytest.raises(ValueError, match=r"obs_rep .* representation of .*C2.* but group is .*D1"):
        EquivariantQNetwork(other, obs, reps.permutation(other, [[0, 1], [1, 0]]))
    with pytest.raises(ValueError, match=r"act_rep .* representation of .*D1"):
        EquivariantCritic(g, obs, reps.det(other))
    with pytest.raises(ValueError, match=r"act_rep"):
        EquivariantActor(g, obs, reps.det(other))


def test_non_permutation_action_representation_is_rejected():
    g, obs, _, _ = cartpole()
    with pytest.raises(ValueError, match="must be a permutation representation"):
        EquivariantQNetwork(g, obs, reps.standard(g))


def test_continuous_group_asks_for_discretize():
    g = Group.so2()
    d8 = g.discretize(8)
    with pytest.raises(ValueError, match=r"discretize"):
        EquivariantQNetwork(g, reps.standard(d8), reps.trivial(d8, 2))


def test_non_representation_argument_is_a_type_error():
    g, obs, _, _ = cartpole()
    with pytest.raises(TypeError, match="obs_rep must be a torchsym Representation"):
        EquivariantCritic(g, torch.eye(4), reps.det(g))


# ----------------------------------------------------------------------------- packaging


def test_importable_as_torchsym_models_outside_the_repository(tmp_path):
    code = "import torchsym.models as m; print(m.EquivariantQNetwork.__module__)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "torchsym.models.networks"


def test_pyproject_lists_every_package():
    from setuptools import find_packages

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(config["tool"]["setuptools"]["packages"])
    found = set(find_packages(str(ROOT), include=["torchsym*"])) | {"torchsym.models"}
    assert listed == found
