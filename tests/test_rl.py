"""Specification of torchsym.rl: replay, augmentation, SAC / DQN variants and ``train``."""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from torchsym.envs.specs import get_spec
from torchsym.groups import Group
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear
from torchsym.rl import (
    COLUMNS,
    DQN,
    SAC,
    VARIANTS,
    Augmenter,
    Batch,
    CsvLog,
    DQNConfig,
    EnvLoop,
    ReplayBuffer,
    SACConfig,
    TrainResult,
    area_under_curve,
    augment_batch,
    final_return,
    read_log,
    steps_to_hold,
    steps_to_threshold,
    train,
)
from torchsym.models import hidden_widths
from torchsym.rl.sac import squashed_sample

ATOL = 1e-5


def spec_reps(env_id: str):
    spec = get_spec(env_id)
    group = spec.default_group()
    return (spec, group, *spec.representations(group))


def random_batch(d_obs: int, d_act: int | None, n: int = 64, seed: int = 0) -> Batch:
    gen = torch.Generator().manual_seed(seed)
    if d_act is None:
        action = torch.randint(0, 2, (n,), generator=gen)
    else:
        action = torch.rand(n, d_act, generator=gen) * 2 - 1
    return Batch(
        torch.randn(n, d_obs, generator=gen), action, torch.randn(n, generator=gen),
        torch.randn(n, d_obs, generator=gen), (torch.rand(n, generator=gen) < 0.2).float(),
    )


# ----------------------------------------------------------------------------- replay


def test_truncated_transition_is_not_terminal_and_keeps_the_final_obs():
    env = gym.make("CartPole-v1", max_episode_steps=5)
    twin = gym.make("CartPole-v1", max_episode_steps=5)  # replays the episode to record its obs
    buf = ReplayBuffer(100, obs_dim=4, action_dim=None, seed=0)
    loop = EnvLoop(env, buf, seed=3)
    twin.reset(seed=3)
    actions = [0, 1, 0, 1, 0]  # alternating pushes: CartPole cannot fall in 5 steps
    for a in actions[:-1]:
        assert loop.step(a) is None
        twin.step(a)
    final_obs, _, terminated, truncated, _ = twin.step(actions[-1])
    assert truncated and not terminated
    assert loop.step(actions[-1]) == 5.0  # the episode's return, reported when it ends
    assert len(buf) == 5 and loop.episodes == 1
    assert buf.terminated[:5].tolist() == [0.0] * 5
    assert torch.allclose(buf.next_obs[4], torch.as_tensor(final_obs))
    reset_obs = torch.as_tensor(loop.obs, dtype=torch.float32)
    assert not torch.allclose(buf.next_obs[4], reset_obs)
    loop.step(0)  # the new episode starts from the reset obs
    assert torch.equal(buf.obs[5], reset_obs)


def test_terminal_transition_is_flagged():
    env = gym.make("CartPole-v1")
    buf = ReplayBuffer(100, obs_dim=4, action_dim=None)
    loop = EnvLoop(env, buf, seed=0)
    ret = None
    while ret is None:
        ret = loop.step(0)  # always push left: the pole falls within a few dozen steps
    n = len(buf)
    assert ret == n < 500
    assert buf.terminated[: n - 1].sum() == 0 and buf.terminated[n - 1] == 1


def test_replay_overwrites_oldest_and_samples_reproducibly():
    buf = ReplayBuffer(3, obs_dim=1, action_dim=1, seed=7)
    for i in range(5):
        buf.add([i], [i], float(i), [i + 1], False)
    assert len(buf) == 3 and sorted(buf.reward.tolist()) == [2.0, 3.0, 4.0]
    other = ReplayBuffer(3, obs_dim=1, action_dim=1, seed=7)
    for i in range(5):
        other.add([i], [i], float(i), [i + 1], False)
    a, b = buf.sample(16), other.sample(16)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert a.obs.shape == (16, 1) and a.action.shape == (16, 1) and a.reward.shape == (16,)
    assert torch.equal(a.next_obs, a.obs + 1)  # fields of one transition stay together


def test_replay_errors_name_the_argument():
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, obs_dim=4, action_dim=None)
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(10, obs_dim=4, action_dim=None).sample(4)


# ----------------------------------------------------------------------------- augmentation


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5"])
def test_mirror_twice_gives_back_the_batch(env_id):
    spec, group, obs_rep, act_rep = spec_reps(env_id)
    batch = random_batch(obs_rep.size, None if spec.discrete else act_rep.size)
    aug = Augmenter(obs_rep, act_rep, spec.obs_offset)
    mirror = torch.full((64,), 1 - group.identity_index)
    once = aug.apply(batch, mirror)
    twice = aug.apply(once, mirror)
    assert not torch.allclose(once.obs, batch.obs)
    for name in ("obs", "action", "next_obs"):
        assert torch.allclose(getattr(twice, name), getattr(batch, name), atol=ATOL), name
    assert once.reward is batch.reward and once.terminated is batch.terminated


def test_discrete_mirror_swaps_the_actions():
    spec, group, obs_rep, act_rep = spec_reps("CartPole-v1")
    batch = random_batch(4, None)
    out = Augmenter(obs_rep, act_rep).apply(batch, torch.full((64,), 1 - group.identity_index))
    assert torch.equal(out.action, 1 - batch.action)
    assert torch.allclose(out.obs, -batch.obs)


def test_augmentation_matches_the_spec_per_element_on_reacher_d8():
    spec, group, obs_rep, act_rep = spec_reps("Reacher-v5")
    assert group.order == 16
    batch = random_batch(10, 2, n=48)
    index = torch.arange(48) % 16
    out = Augmenter(obs_rep, act_rep, spec.obs_offset).apply(batch, index)
    for i in range(48):
        g = int(index[i])
        want_obs = spec.transform_obs(group, g, batch.obs[i].double().numpy())
        want_next = spec.transform_obs(group, g, batch.next_obs[i].double().numpy())
        want_act = spec.transform_action(group, g, batch.action[i].double().numpy())
        np.testing.assert_allclose(out.obs[i].numpy(), want_obs, atol=ATOL)
        np.testing.assert_allclose(out.next_obs[i].numpy(), want_next, atol=ATOL)
        np.testing.assert_allclose(out.action[i].numpy(), want_act, atol=ATOL)


def test_random_augmentation_draws_elements_from_the_generator():
    spec, group, obs_rep, act_rep = spec_reps("Reacher-v5")
    batch = random_batch(10, 2, n=512)
    out = augment_batch(batch, obs_rep, act_rep, spec.obs_offset, torch.Generator().manual_seed(1))
    index = torch.randint(0, 16, (512,), generator=torch.Generator().manual_seed(1))
    want = Augmenter(obs_rep, act_rep, spec.obs_offset).apply(batch, index)
    assert all(torch.equal(x, y) for x, y in zip(out, want))
    kept = (out.obs == batch.obs).all(1)  # the identity is one of the 16 elements
    assert 0 < int(kept.sum()) < 512


def test_augmentation_moves_about_the_offset():
    _, group, obs_rep, act_rep = spec_reps("InvertedPendulum-v5")
    offset = np.array([0.5, 0.0, 0.0, 0.0])
    batch = random_batch(4, 1, n=2)._replace(obs=torch.tensor([[0.5, 0.1, 0.2, 0.3]] * 2))
    mirror = torch.full((2,), 1 - group.identity_index)
    out = Augmenter(obs_rep, act_rep, offset).apply(batch, mirror)
    assert torch.allclose(out.obs[0], torch.tensor([0.5, -0.1, -0.2, -0.3]))


def test_augmenter_errors():
    _, _, obs_rep, act_rep = spec_reps("InvertedPendulum-v5")
    with pytest.raises(ValueError, match="offset"):
        Augmenter(obs_rep, act_rep, np.zeros(3))
    with pytest.raises(ValueError, match="permutation"):
        Augmenter(obs_rep, act_rep)(random_batch(4, None))
    g = Group.dihedral(4)
    with pytest.raises(ValueError, match="same group"):
        Augmenter(obs_rep, reps.standard(g))


# ----------------------------------------------------------------------------- agents


def test_squashed_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    mean, log_std = torch.randn(1000, 2) * 0.5, torch.randn(1000, 2) * 0.3 - 0.5
    scale, shift = torch.tensor([3.0, 0.5]), torch.tensor([0.0, 1.0])
    a, logp = squashed_sample(mean, log_std, scale, shift)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Independent(torch.distributions.Normal(mean, log_std.exp()), 1),
        [torch.distributions.TanhTransform(), torch.distributions.AffineTransform(shift, scale)],
    )
    inside = ((a - shift) / scale).abs().amax(-1) < 0.999  # atanh is ill-conditioned at the edge
    assert inside.float().mean() > 0.9
    assert torch.allclose(logp[inside], dist.log_prob(a)[inside], atol=2e-3)
    assert ((a >= shift - scale) & (a <= shift + scale)).all()


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Reacher-v5"])
def test_equivariant_sac_is_equivariant(env_id):
    spec, group, obs_rep, act_rep = spec_reps(env_id)
    d_act = act_rep.size
    offset = np.linspace(-0.3, 0.4, obs_rep.size)  # a non-zero origin exercises the centring
    torch.manual_seed(0)
    agent = SAC("equivariant", obs_rep, act_rep, -np.ones(d_act), np.ones(d_act),
                offset=offset)
    s = torch.randn(32, obs_rep.size, dtype=torch.float64)
    mats_obs, mats_act = obs_rep.matrices, act_rep.matrices
    with torch.no_grad():
        a = torch.randn(32, d_act)
        for g in range(group.order):
            gs = torch.as_tensor(offset) + (s - torch.as_tensor(offset)) @ mats_obs[g].T
            ga = a @ mats_act[g].float().T
            want = agent.greedy(s.numpy()) @ mats_act[g].numpy().T  # (32, d_act) at once
            assert np.abs(want).max() > 1e-3  # not the trivially equivariant zero policy
            np.testing.assert_allclose(agent.greedy(gs.numpy()), want, atol=ATOL)
            q = agent._q(agent.critics, agent._inputs(s.float()), a)
            gq = agent._q(agent.critics, agent._inputs(gs.float()), ga)
            assert torch.allclose(q, gq, atol=ATOL)
            _, log_std = agent._policy(s.float())
            _, g_log_std = agent._policy(gs.float())
            assert torch.allclose(log_std @ mats_act[g].abs().float().T, g_log_std, atol=ATOL)


def test_equivariant_sac_rejects_what_the_squash_cannot_keep():
    _, _, obs_rep, act_rep = spec_reps("InvertedPendulum-v5")
    with pytest.raises(ValueError, match="bounds"):
        SAC("equivariant", obs_rep, act_rep, low=[-1.0], high=[2.0])
    SAC("plain", obs_rep, act_rep, low=[-1.0], high=[2.0])  # no constraint on plain networks
    g = Group.dihedral(8)
    std = reps.standard(g)
    with pytest.raises(ValueError, match="signed permutation"):
        SAC("equivariant", std + std, std, low=[-1.0, -1.0], high=[1.0, 1.0])
    with pytest.raises(ValueError, match="variant"):
        SAC("mirror", obs_rep, act_rep, low=[-1.0], high=[1.0])


def test_equivariant_dqn_permutes_q_values():
    _, group, obs_rep, act_rep = spec_reps("CartPole-v1")
    torch.manual_seed(0)
    agent = DQN("equivariant", obs_rep, act_rep)
    s = torch.randn(64, 4)
    with torch.no_grad():
        assert torch.allclose(agent.q(-s), agent.q(s).flip(-1), atol=ATOL)
        assert not torch.allclose(agent.q(s), agent.q(s).flip(-1), atol=1e-3)
    assert all(agent.greedy(-x.numpy()) == 1 - agent.greedy(x.numpy()) for x in s[:8])


def _hidden_coefficients(net) -> int:
    """Coefficients of the layers between two hidden layers (weights and biases)."""
    layers = [m for m in net.modules() if isinstance(m, (torch.nn.Linear, EquivariantLinear))]
    return sum(p.numel() for m in layers[1:-1] for p in m.parameters())


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Reacher-v5"])
def test_matched_width_gives_about_plain_parameters(env_id):
    _, _, obs_rep, act_rep = spec_reps(env_id)  # D1 and D8
    if env_id == "CartPole-v1":
        def make(variant, width):
            return DQN(variant, obs_rep, act_rep, DQNConfig(equivariant_width=width)).q
    else:
        def make(variant, width):
            return SAC(variant, obs_rep, act_rep, -np.ones(act_rep.size), np.ones(act_rep.size),
                       SACConfig(equivariant_width=width)).critics[0]
    plain = _hidden_coefficients(make("plain", "matched"))  # plain ignores the rule
    assert plain == _hidden_coefficients(make("plain", "same"))
    same = _hidden_coefficients(make("equivariant", "same"))
    matched = _hidden_coefficients(make("equivariant", "matched"))
    assert same < 0.6 * plain  # 1/|G| of plain's at equal widths
    assert 0.9 < matched / plain < 1.2


def test_width_rule_is_validated():
    assert hidden_widths((64, 64), 2, "matched") == (92, 92)
    assert hidden_widths((128,), 16, "matched") == (512,)
    with pytest.raises(ValueError, match="equivariant_width"):
        hidden_widths((64,), 2, "wide")
    with pytest.raises(ValueError, match="equivariant_width"):
        train("InvertedPendulum-v5", "plain", steps=10, progress=False, equivariant_width="wide")
    _, _, obs_rep, act_rep = spec_reps("CartPole-v1")
    with pytest.raises(ValueError, match="equivariant_width"):  # refused by a plain agent too
        DQN("plain", obs_rep, act_rep, DQNConfig(equivariant_width="wide"))


def test_dqn_epsilon_schedule():
    _, _, obs_rep, act_rep = spec_reps("CartPole-v1")
    agent = DQN("plain", obs_rep, act_rep)
    assert agent.epsilon(0) == 1.0 and agent.epsilon(5000) == pytest.approx(0.02)
    assert agent.epsilon(2500) == pytest.approx(0.51)
    assert agent.epsilon(10**6) == pytest.approx(0.02)


# ----------------------------------------------------------------------------- log


def test_csv_log_is_readable_before_close(tmp_path):
    log = CsvLog(tmp_path / "log.csv")
    log.write(step=0, episode=0, eval_return=1.5, wall_time=0.1)
    log.write(step=10, episode=2, eval_return=3.0, train_return=2.0, wall_time=0.2)
    data = read_log(tmp_path / "log.csv")  # an interrupted run leaves this much on disk
    assert data["step"].tolist() == [0, 10] and data["eval_return"].tolist() == [1.5, 3.0]
    assert math.isnan(data["train_return"][0])
    with pytest.raises(ValueError, match="unknown log columns"):
        log.write(step=1, loss=0.3)
    log.close()


def test_steps_to_threshold_and_area():
    steps, returns = np.array([0, 100, 200, 300]), np.array([0.0, 5.0, 10.0, 10.0])
    assert steps_to_threshold(steps, returns, 10.0) == 200
    assert steps_to_threshold(steps, returns, 11.0) is None
    assert area_under_curve(steps, returns, 300) == pytest.approx((2.5 + 7.5 + 10) * 100 / 300)
    assert area_under_curve(steps, returns, 600) == pytest.approx((2000 + 3000) / 600)


def test_steps_to_hold_asks_for_k_evaluations_in_a_row():
    steps = np.arange(0, 800, 100)
    returns = np.array([0.0, 10.0, 3.0, 10.0, 12.0, 4.0, 10.0, 10.0])  # hits at 100, 300-400, 600-700
    assert steps_to_threshold(steps, returns, 10.0) == 100  # one lucky evaluation
    assert steps_to_hold(steps, returns, 10.0, k=1) == 100  # k = 1 is the first hit
    assert steps_to_hold(steps, returns, 10.0, k=2) == 300  # the start of the held stretch
    # three in a row never happen: 600-700 is cut off by the end of the curve
    assert steps_to_hold(steps, returns, 10.0) is None
    # one more evaluation at or above it completes the stretch
    assert steps_to_hold(np.arange(0, 900, 100), np.r_[returns, 11.0], 10.0) == 600
    assert steps_to_hold([0, 100], [10.0, 10.0], 10.0, k=3) is None  # shorter than k
    assert steps_to_hold([0, 100, 200], [10.0, np.nan, 10.0], 10.0, k=1) == 0
    assert steps_to_hold([0, 100, 200], [10.0, np.nan, 10.0], 10.0, k=2) is None  # NaN misses
    for k in (0, -1, 2.0, True, "3"):
        with pytest.raises(ValueError, match="k must be"):
            steps_to_hold(steps, returns, 10.0, k=k)
    with pytest.raises(ValueError, match="steps and returns"):
        steps_to_hold(steps, returns[:-1], 10.0)


def test_final_return_is_the_mean_of_the_last_evaluations():
    assert final_return([0.0, 1.0, 5.0, 6.0, 10.0]) == pytest.approx(7.0)
    assert final_return([0.0, 1.0, 5.0, 6.0, 10.0], last=1) == 10.0
    assert final_return([4.0, 8.0]) == pytest.approx(6.0)  # fewer than three: all of them
    with pytest.raises(ValueError, match="last must be"):
        final_return([1.0, 2.0], last=0)
    with pytest.raises(ValueError, match="returns must be"):
        final_return([])


def test_train_result_reports_every_figure_of_its_curve():
    steps, returns = np.arange(0, 600, 100), np.array([40.0, 100.0, 20.0, 100.0, 100.0, 100.0])
    r = TrainResult(steps=steps, eval_returns=returns, rows=[], config={"steps": 500},
                    wall_time=1.0, train_time=1.0)
    assert r.metrics(100.0) == {
        "steps_to_threshold": 100, "steps_to_hold": 300, "hold_k": 3,
        "auc": pytest.approx((70 + 60 + 60 + 100 + 100) / 5), "final_return": 100.0,
        "initial_return": 40.0,
    }
    assert r.metrics(100.0, k=4)["steps_to_hold"] is None
    assert r.metrics(100.0, budget=200)["auc"] == pytest.approx((70 + 60) / 2)
    assert r.steps_to_hold(100.0, k=2) == 300 and r.final_return(last=2) == 100.0
    with pytest.raises(ValueError, match="k must be"):
        r.metrics(100.0, k=0)
    with pytest.raises(ValueError, match="step 0"):
        _ = TrainResult(steps=steps[1:], eval_returns=returns[1:], rows=[], config={"steps": 500},
                        wall_time=1.0, train_time=1.0).initial_return


ROOT = Path(__file__).resolve().parents[1]
RL_RESULTS = ROOT / "benchmarks" / "results" / "rl_sample_efficiency"


def _benchmark():
    spec = importlib.util.spec_from_file_location(
        "rl_sample_efficiency", ROOT / "benchmarks" / "rl_sample_efficiency.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _table(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("|")]


def test_the_committed_rl_table_rebuilds_from_the_committed_runs(tmp_path, monkeypatch):
    bench = _benchmark()

    def no_training(*args, **kwargs):
        raise AssertionError("--summarise must not train")

    for name in ("run_one", "run_all", "benchmark_group", "frame_group"):
        monkeypatch.setattr(bench, name, no_training)
    monkeypatch.setattr("torchsym.rl.train", no_training)
    monkeypatch.setattr(bench, "plot_curves", lambda *args, **kwargs: None)
    for name in ("runs", "groups"):  # the committed runs, read in place
        (tmp_path / name).symlink_to(RL_RESULTS / name, target_is_directory=True)
    bench.main(["--summarise", "--out", str(tmp_path)])
    table = (tmp_path / "summary.md").read_text()
    assert table == (RL_RESULTS / "summary.md").read_text()  # the committed summary is current
    assert "hold ratio vs plain" in table and "first-hit ratio vs plain" in table
    assert "Partial" not in table  # every planned run has finished
    rows = _table(table)
    # and BENCHMARKS.md shows that table
    text = (ROOT / "BENCHMARKS.md").read_text()
    shown = text[text.index("<!-- rl-table:start -->"):text.index("<!-- rl-table:end -->")]
    assert _table(shown) == rows
    # each figure is read off the run's curve: one run checked by hand
    summary = json.loads((tmp_path / "summary.json").read_text())
    run = json.loads((RL_RESULTS / "runs" / "CartPole-v1" / "plain" / "seed0" / "result.json").read_text())
    curve = np.array(run["curve"])
    assert steps_to_threshold(run["curve_steps"], curve, 475) == run["steps_to_threshold"]
    assert summary["CartPole-v1"]["plain"]["runs"] == 20 and summary["CartPole-v1"]["plain"]["hold_k"] == 3
    log = read_log(RL_RESULTS / "runs" / "CartPole-v1" / "plain" / "seed0" / "log.csv")
    np.testing.assert_allclose(log["eval_return"], curve, rtol=1e-5)  # result.json's = log.csv's


def test_the_fallback_shares_are_counted_off_the_committed_curves(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # it imports the benchmark by name
    monkeypatch.setitem(sys.modules, "rl_sample_efficiency", _benchmark())
    spec = importlib.util.spec_from_file_location("rl_fallback", ROOT / "benchmarks" / "rl_fallback.py")
    fallback = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fallback)
    seed = int(np.random.default_rng().integers(20))
    start = int(np.random.default_rng().integers(1, 40)) * 1000
    log = read_log(RL_RESULTS / "runs" / "CartPole-v1" / "canonical" / f"seed{seed}" / "log.csv")
    late = log["eval_return"][log["step"] >= start]
    shares = fallback.late_shares(RL_RESULTS, "canonical", 475.0, start)
    assert shares[seed] == pytest.approx(float((late >= 475).mean()))
    table = fallback.summary(RL_RESULTS, ["plain", "canonical"], start)
    assert f"from step {start} on" in table and "| canonical | 40 |" in table


def test_the_rl_benchmark_rejects_a_hold_below_one(capsys):
    with pytest.raises(SystemExit):
        _benchmark().main(["--summarise", "--hold", "0"])
    assert "--hold must be >= 1" in capsys.readouterr().err


def test_the_rl_benchmark_runs_with_overridden_hyper_parameters_in_their_own_folder(tmp_path, capsys):
    """--hparams reaches every run (its config.json), the summary names it, and a folder holding
    runs of other settings is refused rather than mixed into one table."""
    bench = _benchmark()
    bench.QUICK["CartPole-v1"] = bench.Task(475.0, 1, 300, 150, 1)  # a smaller quick task
    tau = round(float(np.random.default_rng().uniform(0.01, 0.5)), 4)
    argv = ["--quick", "--envs", "CartPole-v1", "--variants", "plain", "--jobs", "1", "--out", str(tmp_path)]
    bench.main(argv + ["--hparams", f"target_tau={tau}"])
    config = json.loads((tmp_path / "runs" / "CartPole-v1" / "plain" / "seed0" / "config.json").read_text())
    assert config["hparams"]["target_tau"] == tau and config["status"] == "complete"
    summary = next(tmp_path.glob("summary_*.md")).read_text()
    assert f"target_tau={tau!r} over the defaults" in summary
    with pytest.raises(SystemExit, match="use another --out"):
        bench.main(argv)  # the same folder without the override
    with pytest.raises(SystemExit):
        bench.main(argv + ["--hparams", "target_tau=1.5"])
    assert "target_tau must be None or a number in (0, 1]" in capsys.readouterr().err


# ----------------------------------------------------------------------------- train

TINY = dict(steps=300, eval_every=100, eval_episodes=2, progress=False, learning_starts=100)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "CartPole-v1"])
def test_tiny_run_writes_a_readable_log_and_a_seed_reproduces_it(tmp_path, env_id, variant):
    result = train(env_id, variant, seed=1, out=tmp_path / "a", **TINY)
    again = train(env_id, variant, seed=1, out=tmp_path / "b", **TINY)
    log, log2 = read_log(tmp_path / "a" / "log.csv"), read_log(tmp_path / "b" / "log.csv")
    assert log["step"].tolist() == [0, 100, 200, 300]
    np.testing.assert_array_equal(log["eval_return"], result.eval_returns)
    for col in ("step", "episode", "eval_return", "eval_std", "train_return"):
        np.testing.assert_array_equal(log[col], log2[col], err_msg=col)
    for name, net in result.agent.networks().items():  # the trained weights too, bit for bit
        other = again.agent.networks()[name].state_dict()
        assert all(torch.equal(v, other[k]) for k, v in net.state_dict().items()), name
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert config["agent"] == variant and config["seed"] == 1
    assert config["hparams"]["learning_starts"] == 100 and config["group_order"] == 2
    with open(tmp_path / "a" / "log.csv") as f:
        assert f.readline().strip().split(",") == list(COLUMNS)
    assert result.ms_per_step > 0 and result.agent.variant == variant
    assert 0 < result.train_cpu_time <= result.wall_time * 2 + 0.5  # one torch thread (+ MuJoCo)


def test_different_seeds_give_different_runs():
    a = train("CartPole-v1", "plain", seed=0, **TINY)
    b = train("CartPole-v1", "plain", seed=2, **TINY)
    assert [r["episode"] for r in a.rows] != [r["episode"] for r in b.rows] or not np.array_equal(
        a.eval_returns, b.eval_returns)


def test_train_keeps_the_callers_thread_count():
    threads = torch.get_num_threads()
    train("CartPole-v1", "plain", steps=5, eval_every=5, eval_episodes=1, progress=False)
    assert torch.get_num_threads() == threads


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(agent="mirror"), "agent"),
        (dict(env_id="Pong-v5"), "env_id"),
        (dict(env_id=3), "env_id"),
        (dict(steps=0), "steps"),
        (dict(steps=10.5), "steps"),
        (dict(seed=-1), "seed"),
        (dict(eval_every=0), "eval_every"),
        (dict(eval_episodes=0), "eval_episodes"),
        (dict(group="C2"), "group"),
        (dict(lr=-1.0), "lr"),
        (dict(hidden=64), "hidden"),
        (dict(target_every=10), "unknown hyper-parameter"),  # a DQN field, not SAC's
    ],
    ids=lambda v: v if isinstance(v, str) else "-".join(map(str, v)),
)
def test_train_rejects_bad_arguments(kwargs, match):
    args = dict(env_id="InvertedPendulum-v5", agent="plain", steps=10, progress=False)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        train(**args)


def test_train_refuses_a_non_empty_out(tmp_path):
    (tmp_path / "old.csv").write_text("x\n")
    with pytest.raises(ValueError, match="out"):
        train("CartPole-v1", "plain", steps=5, out=tmp_path, progress=False)


def test_train_refuses_a_group_the_dynamics_contradict():
    """(x, cos theta) -> (x, -cos theta) lifts to a valid representation, but not to the physics."""
    from torchsym import Group

    wrong = Group.from_matrices(torch.tensor([[[1.0, 0.0], [0.0, -1.0]]], dtype=torch.float64))
    with pytest.raises(ValueError, match="dynamics of InvertedPendulum-v5 contradict 1 element"):
        train("InvertedPendulum-v5", "equivariant", group=wrong, steps=5, progress=False)
    with pytest.raises(ValueError, match="contradict"):
        train("InvertedPendulum-v5", "augment", group=wrong, steps=5, progress=False)
    # the plain agent ignores the group; check_dynamics=False is the explicit opt-out
    train("InvertedPendulum-v5", "plain", group=wrong, steps=5, eval_every=5, eval_episodes=1,
          progress=False)
    train("InvertedPendulum-v5", "equivariant", group=wrong, steps=5, eval_every=5,
          eval_episodes=1, progress=False, check_dynamics=False)


def test_train_warns_about_an_approximate_symmetry():
    with pytest.warns(UserWarning, match="only approximate for mirror line 90 deg"):
        train("InvertedPendulum-v5", "equivariant", steps=5, eval_every=5, eval_episodes=1,
              progress=False)


def test_equivariant_targets_follow_their_online_networks():
    """Targets live in eval mode (cached weights): each copy / soft update must still reach them."""
    spec, group, obs_rep, act_rep = spec_reps("CartPole-v1")
    torch.manual_seed(0)
    dqn = DQN("equivariant", obs_rep, act_rep, DQNConfig(hidden=(16, 16), target_every=3))
    batch = random_batch(obs_rep.size, None, n=8)
    s = torch.randn(5, obs_rep.size)
    for k in range(1, 7):
        dqn.update(batch)
        with torch.no_grad():
            same = torch.allclose(dqn.target(s), dqn.q(s))
        assert same == (k % 3 == 0), k  # equal right after each copy, apart in between
    assert not dqn.target.training

    spec, group, obs_rep, act_rep = spec_reps("InvertedPendulum-v5")
    sac = SAC("equivariant", obs_rep, act_rep, [-3.0], [3.0], SACConfig(hidden=(16, 16), tau=0.5))
    batch = random_batch(obs_rep.size, 1, n=8)
    s, a = torch.randn(5, obs_rep.size), torch.rand(5, 1)
    for _ in range(3):
        sac.update(batch)
    with torch.no_grad():
        for c, t in zip(sac.critics, sac.targets):
            want = copy.deepcopy(c).train()  # an exact expansion of the target's coefficients
            want.load_state_dict(t.state_dict())
            assert torch.allclose(t(s, a), want(s, a), atol=1e-6)
            assert not t.training


@pytest.mark.parametrize("variant", ["plain", "equivariant", "canonical"])
def test_a_polyak_dqn_target_moves_by_its_rate_after_every_update(variant):
    """target_tau: after each update the target is (1 - tau) old + tau online, parameter by
    parameter, and an equivariant target's cached weights follow (its outputs are those of a
    fresh expansion of its coefficients)."""
    from torchsym.models import frame_for

    spec, group, obs_rep, act_rep = spec_reps("CartPole-v1")
    tau = float(np.random.default_rng().uniform(0.05, 0.95))
    torch.manual_seed(0)
    frame = frame_for(spec, group) if variant == "canonical" else None
    dqn = DQN(variant, obs_rep, act_rep, DQNConfig(hidden=(16, 16), target_tau=tau), frame=frame)
    batch = random_batch(obs_rep.size, None, n=8)
    s = torch.randn(5, obs_rep.size)
    for _ in range(3):
        old = [t.detach().clone() for t in dqn.target.parameters()]
        dqn.update(batch)
        for o, t, q in zip(old, dqn.target.parameters(), dqn.q.parameters()):
            assert torch.allclose(t, (1 - tau) * o + tau * q, atol=1e-6)
        with torch.no_grad():
            want = copy.deepcopy(dqn.target).train()
            assert torch.allclose(dqn.target(s), want(s), atol=1e-5)
            assert not torch.allclose(dqn.target(s), dqn.q(s))
    assert not dqn.target.training
    with pytest.raises(ValueError, match="target_tau"):
        DQNConfig(target_tau=0.0).check()
    with pytest.raises(ValueError, match="target_tau"):
        train("CartPole-v1", "plain", steps=5, target_tau=2.0, progress=False)


def test_train_on_the_discovered_group_caches_it_and_names_what_differs(tmp_path, monkeypatch):
    import warnings

    from torchsym.rl.discovered import compare_groups, discovered_group

    monkeypatch.setenv("TORCHSYM_CACHE", str(tmp_path / "cache"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = train("InvertedPendulum-v5", "equivariant", group="discover", steps=200, eval_every=200,
                       eval_episodes=1, progress=False)
    assert result.config["group"] == "D1"
    assert not [w for w in caught if "discovered group" in str(w.message)]  # the spec's D1 exactly
    cached = list((tmp_path / "cache").glob("discover-InvertedPendulum-v5-*.json"))
    assert len(cached) == 1
    group, from_cache = discovered_group("InvertedPendulum-v5", progress=False)
    assert from_cache and group == Group.load(cached[0])
    note = compare_groups(Group.dihedral(2), Group.from_matrices(torch.diag(torch.tensor([-1.0, 1.0]))[None]))
    assert "D2" in note and "found but not in the spec's" in note and "rotation 180 deg" in note
    # a Discrete action space is explored too: CartPole trains on what its buffer shows, and a
    # group other than the spec's D1 is named in a warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cart = train("CartPole-v1", "equivariant", group="discover", steps=10, eval_every=10, eval_episodes=1,
                     progress=False)
    named = [w for w in caught if "discovered group" in str(w.message)]
    assert (cart.config["group"] == "D1") == (not named), (cart.config["group"], named)


def test_train_infers_a_spec_for_an_env_without_one(tmp_path, monkeypatch):
    """spec='infer' on Swimmer (no built-in spec): the inferred mirror, cached for the next run."""
    from torchsym.rl import train

    monkeypatch.setenv("TORCHSYM_CACHE", str(tmp_path))
    result = train("Swimmer-v5", "canonical", spec="infer", steps=200, eval_every=100, eval_episodes=1,
                   progress=False)
    assert result.config["group"] == "D1" and result.config["spec"] == "inferred"
    assert len(list(tmp_path.glob("infer-Swimmer-v5-*.json"))) == 1
    with pytest.raises(ValueError, match="spec must be None, 'infer' or an EnvSymmetrySpec"):
        train("Swimmer-v5", "plain", spec="guess", steps=10, progress=False)
