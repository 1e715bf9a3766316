"""Specification of canonicalising frames (torchsym.nn.frames) and the canonical networks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from torchsym.envs.specs import EnvSymmetrySpec, Field, get_spec, scalar, vector
from torchsym.groups import Group
from torchsym.models import CanonicalActor, CanonicalCritic, CanonicalQNetwork, PlainActor, PlainCritic, frame_for, mlp
from torchsym.nn.frames import FiniteFrame, PlanarFrame, rotation_harmonics
from torchsym.rl import DQN, SAC, DQNConfig, SACConfig, train
from torchsym.transforms import rotation_2d

ATOL = 2e-5


def reacher_obs(n: int, seed: int = 0) -> torch.Tensor:
    """Observations of Reacher's layout: the first link's direction a unit vector."""
    s = torch.randn(n, 10, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    s[:, [0, 2]] /= s[:, [0, 2]].norm(dim=1, keepdim=True)
    return s


def o2_elements(seed: int = 0, n: int = 6) -> list[torch.Tensor]:
    """Rotations at generic angles and the reflections across generic lines."""
    angles = torch.rand(n, generator=torch.Generator().manual_seed(seed), dtype=torch.float64) * 2 * math.pi
    rots = rotation_2d(angles, dtype=torch.float64)
    flip = torch.diag(torch.tensor([1.0, -1.0], dtype=torch.float64))
    return list(rots) + [r @ flip for r in rots]


def test_rotation_harmonics_reproduce_the_representation_and_refuse_higher_frequencies():
    spec = get_spec("Reacher-v5")
    h = rotation_harmonics(spec.element_matrix, 10)
    for t in (0.1, 1.3, 4.0):
        r = rotation_2d(torch.tensor([t]), dtype=torch.float64)[0]
        torch.testing.assert_close(h[0] + math.cos(t) * h[1] + math.sin(t) * h[2], spec.element_matrix(r))

    def doubled(g):  # a component turning at twice the angle: no such (P, C, S)
        c, s = float(g[0, 0]), float(g[1, 0])
        return torch.tensor([[c * c - s * s, -2 * s * c], [2 * s * c, c * c - s * s]])

    with pytest.raises(ValueError, match="cannot canonicalise"):
        rotation_harmonics(doubled, 2)


@pytest.mark.parametrize("name", ["O(2)", "SO(2)"])
def test_planar_frame_is_invariant_under_every_element_and_aligns_the_reference(name):
    spec = get_spec("Reacher-v5")
    group = Group.o2() if name == "O(2)" else Group.so2()
    frame = frame_for(spec, group)
    assert isinstance(frame, PlanarFrame) and frame.mirror == (name == "O(2)")
    s = reacher_obs(64)
    z, act = frame.canonical(s)
    # the first link along +x; with the mirror, the target on the left of it
    torch.testing.assert_close(z[:, [0, 2]], torch.tensor([[1.0, 0.0]]).expand(64, 2), atol=ATOL, rtol=0)
    if name == "O(2)":
        assert bool((z[:, 5] >= 0).all())
    elements = o2_elements() if name == "O(2)" else o2_elements()[:6]
    for g in elements:
        rho, rho_a = spec.element_matrix(g), spec.element_matrix(g, "action")
        z2, act2 = frame.canonical(s @ rho.T)
        torch.testing.assert_close(z2, z, atol=ATOL, rtol=0)
        # g(h s) = g(s) h^-1 on the actions too
        torch.testing.assert_close(act2 @ rho_a.float(), act, atol=ATOL, rtol=0)


@pytest.mark.parametrize("name", ["O(2)", "SO(2)"])
def test_generic_planar_frame_is_invariant_and_aligns_its_own_reference(name):
    """The task-agnostic frame (a random equivariant reference map, a random odd handedness)."""
    spec = get_spec("Reacher-v5")
    group = Group.o2() if name == "O(2)" else Group.so2()
    frame = frame_for(spec, group, generic=True)
    assert frame.reference is None and frame.reference_map.shape == (2, 10)
    assert frame.mirror == (name == "O(2)")
    s = reacher_obs(64, seed=2)
    z, act = frame.canonical(s)
    turned = z.double() @ frame.reference_map.double().T  # the reference of the canonical observation
    assert bool((turned[:, 0] > 0).all()) and float(turned[:, 1].abs().max()) < 1e-4
    if name == "O(2)":
        assert bool((z @ frame.handedness_vector >= 0).all())
    elements = o2_elements(seed=3) if name == "O(2)" else o2_elements(seed=3)[:6]
    for g in elements:
        rho, rho_a = spec.element_matrix(g), spec.element_matrix(g, "action")
        z2, act2 = frame.canonical(s @ rho.T)
        torch.testing.assert_close(z2, z, atol=ATOL, rtol=0)
        torch.testing.assert_close(act2 @ rho_a.float(), act, atol=ATOL, rtol=0)
    # not the spec's frame: another canonical pose
    assert float((z - frame_for(spec, group).canonical(s).z).abs().max()) > 0.1


def test_planar_frames_reject_bad_reference_maps_and_handedness_vectors():
    spec = get_spec("Reacher-v5")
    act = lambda g: spec.element_matrix(g, "action")  # noqa: E731
    with pytest.raises(ValueError, match=r"finite \(2, 10\) tensor"):
        PlanarFrame(spec.element_matrix, 10, torch.zeros(3, 10), act, 2)
    bad = torch.zeros(2, 10)
    bad[0, 1], bad[1, 3] = 1.0, 1.0  # (cos q1, sin q1): scalars, not a vector
    with pytest.raises(ValueError, match="reference map does not transform as a planar vector"):
        PlanarFrame(spec.element_matrix, 10, bad, act, 2)
    pseudo = torch.zeros(2, 10)
    pseudo[0, 2], pseudo[1, 0] = -1.0, 1.0  # the first link turned by 90 degrees: a pseudo-vector
    PlanarFrame(spec.element_matrix, 10, pseudo, act, 2)  # fine for SO(2)
    with pytest.raises(ValueError, match="under the mirror"):
        PlanarFrame(spec.element_matrix, 10, pseudo, act, 2, mirror=True, handedness=5)
    even = torch.zeros(10)
    even[4] = 1.0  # the target's x: the mirror keeps it
    with pytest.raises(ValueError, match="the handedness vector: the mirror"):
        PlanarFrame(spec.element_matrix, 10, (0, 2), act, 2, mirror=True, handedness=even)
    with pytest.raises(ValueError, match="non-zero"):
        PlanarFrame(spec.element_matrix, 10, (0, 2), act, 2, mirror=True, handedness=torch.zeros(10))


def test_finite_frames_of_d8_d1_and_a_permutation():
    spec = get_spec("Reacher-v5")
    group = Group.o2().discretize(8)
    frame = frame_for(spec, group)
    assert isinstance(frame, FiniteFrame)
    obs_rep, act_rep = spec.representations(group)
    s = reacher_obs(64, seed=1)
    z, act = frame.canonical(s)
    for i in range(group.order):
        z2, act2 = frame.canonical(s @ obs_rep.matrices[i].T)
        torch.testing.assert_close(z2, z, atol=ATOL, rtol=0)
        torch.testing.assert_close(act2 @ act_rep.matrices[i].float(), act, atol=ATOL, rtol=0)
    cart = get_spec("CartPole-v1")
    frame = frame_for(cart, cart.default_group())
    s = torch.randn(32, 4)
    z, index = frame.canonical(s)
    assert bool((z[:, 2] >= 0).all())  # the pole angle made non-negative
    torch.testing.assert_close(z.abs(), s.abs())
    assert index.tolist() == [[0, 1] if float(v) >= 0 else [1, 0] for v in s[:, 2]]


def test_canonical_networks_are_equivariant_for_continuous_rotations_and_mirrors():
    torch.manual_seed(0)
    spec = get_spec("Reacher-v5")
    frame = frame_for(spec, Group.o2())
    actor = CanonicalActor(frame, PlainActor(10, 2, (32, 32)))
    critic = CanonicalCritic(frame, PlainCritic(10, 2, (32, 32)))
    s, a = reacher_obs(40, seed=2).float(), torch.rand(40, 2) * 2 - 1
    mean, log_std = actor(s)
    q = critic(s, a)
    assert mean.shape == (40, 2) and log_std.shape == (40, 2) and q.shape == (40, 1)
    for g in o2_elements(seed=3):
        rho, rho_a = spec.element_matrix(g).float(), spec.element_matrix(g, "action").float()
        m2, ls2 = actor(s @ rho.T)
        torch.testing.assert_close(m2, mean @ rho_a.T, atol=ATOL, rtol=0)
        torch.testing.assert_close(ls2, log_std, atol=ATOL, rtol=0)  # torques: a sign, the std stays
        torch.testing.assert_close(critic(s @ rho.T, a @ rho_a.T), q, atol=ATOL, rtol=0)
    # a plain critic is not: the test can fail
    plain = PlainCritic(10, 2, (32, 32))
    g = o2_elements(seed=3)[1]
    rho, rho_a = spec.element_matrix(g).float(), spec.element_matrix(g, "action").float()
    with torch.no_grad():
        assert float((plain(s @ rho.T, a @ rho_a.T) - plain(s, a)).abs().max()) > 1e-3


def test_canonical_q_network_permutes_cartpoles_actions():
    torch.manual_seed(0)
    spec = get_spec("CartPole-v1")
    group = spec.default_group()
    obs_rep, act_rep = spec.representations(group)
    net = CanonicalQNetwork(frame_for(spec, group), mlp(4, 2, (16,)))
    s = torch.randn(50, 4)
    q = net(s)
    mirrored = net(s @ obs_rep.matrices[1].float().T)
    torch.testing.assert_close(mirrored, q @ act_rep.matrices[1].float().T)  # left <-> right
    assert float((net.net(s) - q).detach().abs().max()) > 0  # the frame did flip some


def test_frames_reject_bad_input():
    spec = get_spec("Reacher-v5")
    with pytest.raises(ValueError, match="reference .* planar vector"):
        PlanarFrame(spec.element_matrix, 10, (1, 3), lambda g: spec.element_matrix(g, "action"), 2)
    with pytest.raises(ValueError, match="reference must be two distinct"):
        PlanarFrame(spec.element_matrix, 10, (0, 0), lambda g: spec.element_matrix(g, "action"), 2)
    with pytest.raises(ValueError, match="handedness 4"):  # the target's x: the mirror keeps it
        PlanarFrame(spec.element_matrix, 10, (0, 2), lambda g: spec.element_matrix(g, "action"), 2,
                    mirror=True, handedness=4)
    with pytest.raises(ValueError, match="handedness needs mirror"):
        PlanarFrame(spec.element_matrix, 10, (0, 2), lambda g: spec.element_matrix(g, "action"), 2,
                    handedness=5)
    with pytest.raises(TypeError, match="callables"):
        PlanarFrame(spec.element_matrix, 10, (0, 2), None, 2)
    with pytest.raises(ValueError, match="obs_matrices"):
        FiniteFrame(torch.eye(3), act_matrices=torch.eye(2)[None])
    with pytest.raises(ValueError, match="exactly one"):
        FiniteFrame(torch.eye(3)[None])
    with pytest.raises(ValueError, match="permutation of range"):
        FiniteFrame(torch.eye(3)[None], act_permutations=torch.tensor([[0, 0]]))
    with pytest.raises(ValueError, match="direction"):
        FiniteFrame(torch.eye(3)[None], act_matrices=torch.eye(2)[None], direction=torch.zeros(3))
    with pytest.raises(ValueError, match="obs must have 10 features"):
        CanonicalCritic(frame_for(spec, Group.o2()), PlainCritic(10, 2, (8,)))(torch.zeros(3, 9), torch.zeros(3, 2))
    with pytest.raises(ValueError, match="discrete"):
        CanonicalQNetwork(frame_for(spec, Group.o2()), mlp(10, 2, (8,)))
    with pytest.raises(TypeError, match="Frame"):
        CanonicalActor("frame", PlainActor(10, 2, (8,)))


def test_spec_frames_reject_what_they_cannot_build():
    with pytest.raises(ValueError, match="Discrete actions"):
        frame_for(get_spec("CartPole-v1"), Group.o2())
    with pytest.raises(ValueError, match="continuous 3-D"):
        frame_for(get_spec("FetchPush-v4"), Group.continuous(axis=[0, 0, 1]))
    with pytest.raises(ValueError, match="'pole angle' must be a vector"):
        frame_for(get_spec("InvertedPendulum-v5"), Group.so2())
    with pytest.raises(TypeError, match="group"):
        frame_for(get_spec("Reacher-v5"), "O(2)")
    with pytest.raises(ValueError, match="frame field 'nope'"):
        EnvSymmetrySpec("X-v0", 2, (Field("p", (0, 1), vector()), Field("c", (2,), scalar())), 3,
                        act_size=1, act_fields=(Field("a", (0,), scalar()),), frame=("nope",))
    with pytest.raises(ValueError, match="what must be"):
        get_spec("Reacher-v5").element_matrix(torch.eye(2), "state")
    with pytest.raises(ValueError, match=r"\(2, 2\) matrix"):
        get_spec("Reacher-v5").element_matrix(torch.eye(3))


def test_agents_need_a_frame_only_for_the_canonical_variant():
    spec = get_spec("Reacher-v5")
    group = spec.default_group()
    obs_rep, act_rep = spec.representations(group)
    low, high = -np.ones(2), np.ones(2)
    with pytest.raises(ValueError, match="needs frame="):
        SAC("canonical", obs_rep, act_rep, low, high, SACConfig(hidden=(16,)))
    with pytest.raises(ValueError, match="frame is for variant='canonical'"):
        SAC("plain", obs_rep, act_rep, low, high, SACConfig(hidden=(16,)), frame=frame_for(spec, group))
    cart = get_spec("CartPole-v1")
    c_obs, c_act = cart.representations(cart.default_group())
    with pytest.raises(ValueError, match="acts on 10 observation features"):
        DQN("canonical", c_obs, c_act, DQNConfig(hidden=(16,)), frame=frame_for(spec, group))


def test_a_canonical_reacher_run_on_o2_reproduces_from_its_seed():
    kw = dict(steps=200, eval_every=100, eval_episodes=2, progress=False, learning_starts=100, hidden=(32, 32))
    a = train("Reacher-v5", "canonical", group=Group.o2(), seed=3, **kw)
    b = train("Reacher-v5", "canonical", group=Group.o2(), seed=3, **kw)
    np.testing.assert_array_equal(a.eval_returns, b.eval_returns)
    assert a.config["group"] == "O(2)" and a.config["group_order"] is None
    with pytest.raises(Exception, match="discretize"):  # weight sharing needs a finite group
        train("Reacher-v5", "equivariant", group=Group.o2(), steps=5, progress=False)


def test_a_planar_mirror_must_act_diagonally():
    spec = get_spec("Reacher-v5")

    def mixed(g):  # the first link's components swapped by the mirror: not a sign per component
        m = spec.element_matrix(g)
        if float(torch.linalg.det(g)) < 0:
            m = m.clone()
            m[:, [1, 3]] = m[:, [3, 1]]
        return m

    with pytest.raises(ValueError, match="must be diagonal"):
        PlanarFrame(mixed, 10, (0, 2), lambda g: spec.element_matrix(g, "action"), 2, mirror=True, handedness=5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_canonical_networks_on_cuda_match_cpu():
    torch.manual_seed(0)
    spec = get_spec("Reacher-v5")
    actor = CanonicalActor(frame_for(spec, Group.o2()), PlainActor(10, 2, (32, 32)))
    s = reacher_obs(16, seed=4).float()
    mean, log_std = actor(s)
    gpu = actor.cuda()
    m2, l2 = gpu(s.cuda())
    torch.testing.assert_close(m2.cpu(), mean, atol=1e-5, rtol=0)
    torch.testing.assert_close(l2.cpu(), log_std, atol=1e-5, rtol=0)


def test_canonical_sac_and_dqn_act_equivariantly():
    spec = get_spec("Reacher-v5")
    obs_rep, act_rep = spec.representations(spec.default_group())
    torch.manual_seed(0)
    agent = SAC("canonical", obs_rep, act_rep, -np.ones(2), np.ones(2), SACConfig(hidden=(32, 32)),
                frame=frame_for(spec, Group.o2()))
    s = reacher_obs(16, seed=5).float()
    for g in o2_elements(seed=6, n=3):
        rho, rho_a = spec.element_matrix(g).float(), spec.element_matrix(g, "action").numpy()
        np.testing.assert_allclose(agent.greedy((s @ rho.T).numpy()), agent.greedy(s.numpy()) @ rho_a.T, atol=ATOL)
    cart = get_spec("CartPole-v1")
    c_obs, c_act = cart.representations(cart.default_group())
    dqn = DQN("canonical", c_obs, c_act, DQNConfig(hidden=(16,)), frame=frame_for(cart, cart.default_group()))
    for obs in torch.randn(10, 4):
        assert dqn.greedy((-obs).numpy()) == 1 - dqn.greedy(obs.numpy())  # the mirror swaps left, right


def test_the_canonical_agent_defaults_to_the_specs_frame_group():
    assert get_spec("Reacher-v5").frame_group().name == "O(2)"
    assert get_spec("CartPole-v1").frame_group().name == "D1"
    r = train("Reacher-v5", "canonical", steps=3, eval_every=3, eval_episodes=1, progress=False, hidden=(16,))
    assert r.config["group"] == "O(2)"


def test_a_generic_frame_direction_ignores_the_spec_field_and_stays_equivariant():
    spec = get_spec("CartPole-v1")
    group = spec.default_group()
    generic = frame_for(spec, group, generic=True)
    assert not torch.equal(generic.scores, frame_for(spec, group).scores)
    obs_rep = spec.representations(group)[0]
    s = torch.randn(64, 4)
    torch.testing.assert_close(generic.canonical(s @ obs_rep.matrices[1].float().T).z, generic.canonical(s).z)
    r = train("CartPole-v1", "canonical", frame=generic, steps=5, eval_every=5, eval_episodes=1, progress=False)
    assert r.agent.frame is generic
    with pytest.raises(ValueError, match="frame is for agent='canonical'"):
        train("CartPole-v1", "plain", frame=generic, steps=5, progress=False)
