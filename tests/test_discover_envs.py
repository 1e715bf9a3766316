"""discover_envs: discovery over many envs and seeds in parallel processes, the same reports as
plain calls, a failing env as its own row, user registrations reaching the workers, and the CLI."""

import json
import warnings

import pytest
import torch

import torchsym
from torchsym.cli import main as cli
from torchsym.envs import ExplorationActor, collect

ENVS = ["InvertedPendulum-v5", "Reacher-v5"]


def _plain(env_id, seed, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return torchsym.discover(env_id, seed=seed, buffer_size=n, progress=False)


def test_a_sweep_in_processes_gives_the_reports_of_plain_calls(tmp_path):
    survey = torchsym.discover_envs(ENVS, seeds=[3, 4], buffer_size=400, jobs=2, progress=False)
    assert not survey.errors and set(survey.reports) == {(e, s) for e in ENVS for s in (3, 4)}
    for env_id in ENVS:
        plain = _plain(env_id, 4, 400)
        got = survey.reports[env_id, 4]
        assert got.group == plain.group and got.params["baseline"] == plain.params["baseline"]
    survey.save(tmp_path)
    rows = json.loads((tmp_path / "summary.json").read_text())["rows"]
    assert [r["env_id"] for r in rows] == ENVS
    for r in rows:
        assert set(r["groups"]) == {"3", "4"}
    table = (tmp_path / "summary.md").read_text()
    assert all(e in table for e in ENVS)
    for e in ENVS:
        for s in (3, 4):
            loaded = torchsym.SymmetryReport.load(tmp_path / e / f"seed{s}" / "report.json")
            assert loaded.group == survey.reports[e, s].group
            assert torchsym.Group.load(tmp_path / e / f"seed{s}" / "group.json") == loaded.group


def test_a_failing_env_is_its_row_and_the_others_go_on():
    from torchsym.envs import get_effector, register_effector

    register_effector("TorchsymNoSuchEnv-v0", get_effector("Reacher-v5"))
    try:
        survey = torchsym.discover_envs(["TorchsymNoSuchEnv-v0", "InvertedPendulum-v5"], buffer_size=200,
                                        jobs=1, progress=False)
    finally:
        from torchsym.envs.effectors import _REGISTRY

        _REGISTRY.pop("TorchsymNoSuchEnv-v0")
    assert list(survey.errors) == [("TorchsymNoSuchEnv-v0", 0)]
    assert "NameNotFound" in survey.errors["TorchsymNoSuchEnv-v0", 0]
    assert ("InvertedPendulum-v5", 0) in survey.reports
    assert "failed" in survey.table()


MODULE = '''
import gymnasium
from torchsym.envs import get_effector, register_effector

if "TorchsymPendulum-v0" not in gymnasium.registry:
    gymnasium.register("TorchsymPendulum-v0",
                       entry_point="gymnasium.envs.mujoco.inverted_pendulum_v5:InvertedPendulumEnv",
                       max_episode_steps=1000)
register_effector("TorchsymPendulum-v0", get_effector("InvertedPendulum-v5"))
'''


def test_an_env_registered_by_the_users_module_reaches_the_workers(tmp_path):
    module = tmp_path / "my_robot.py"
    module.write_text(MODULE)
    survey = torchsym.discover_envs(["TorchsymPendulum-v0"], seeds=2, buffer_size=300, jobs=2,
                                    imports=[str(module)], progress=False)
    assert not survey.errors, survey.errors
    for s in (0, 1):
        assert survey.reports["TorchsymPendulum-v0", s].group == _plain("InvertedPendulum-v5", s, 300).group


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(env_ids="Reacher-v5"), TypeError, "env_ids must be a non-empty list"),
    (dict(env_ids=["Nope-v9"]), ValueError, "no end-effector abstraction registered for env id 'Nope-v9'"),
    (dict(seeds=0), ValueError, "seeds must be >= 1"),
    (dict(seeds=[-1]), ValueError, "seeds must be >= 0"),
    (dict(backend="dask"), ValueError, "backend must be one of"),
    (dict(jobs=0), ValueError, "jobs must be >= 1"),
    (dict(address="ray://x:1"), ValueError, "is for backend='ray'"),
    (dict(seed=3), ValueError, "seed= is not a discover argument here"),
    (dict(buffer_size=2), ValueError, "buffer_size must be >= 4"),
    (dict(epsilon=-1.0), ValueError, "epsilon"),
    (dict(colour="red"), TypeError, r"no argument\(s\) \['colour'\]"),
])
def test_bad_arguments_are_named_before_any_work(kwargs, error, match):
    kwargs = {"env_ids": ["Reacher-v5"], **kwargs}
    with pytest.raises(error, match=match):
        torchsym.discover_envs(progress=False, **kwargs)


def test_the_cli_sweeps_every_env_it_is_given(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = cli(["discover", "--envs", "InvertedPendulum-v5,Reacher-v5", "--buffer-size", "300", "--quiet",
                "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0 and "InvertedPendulum-v5" in text and "Reacher-v5" in text
    assert (out / "summary.md").exists() and (out / "Reacher-v5" / "seed0" / "report.json").exists()
    for argv, match in [(["discover", "Reacher-v5", "--seeds", "2"], "are for a sweep"),
                        (["discover", "--all-envs", "Reacher-v5"], "give no ENV_ID"),
                        (["discover", "--all-envs", "--seed", "3"], "give --seeds N")]:
        with pytest.raises(SystemExit):
            cli(argv)
        assert match in capsys.readouterr().err


def test_the_exploration_actor_sweeps_a_discrete_action_space():
    import gymnasium as gym

    actor = ExplorationActor(gym.spaces.Discrete(3, start=-1), steps=5)
    assert actor.grid[:, 0].tolist() == [-1, 0, 1]
    assert [int(actor.reset_action()) for _ in range(4)] == [-1, 0, 1, -1]
    points = collect("CartPole-v1", 300, seed=2, progress=False)
    assert points.shape == (300, 2) and torch.isfinite(points).all()
    assert float(points[:, 0].std()) > 0  # the cart moved
