"""Exploration on a real local Ray runtime: the same coverage as one process, the same buffer for
the same seed, a dead worker replaced with its share redone, and no Ray in the default import."""

import subprocess
import sys
import warnings

import numpy as np
import pytest
import torch

ray = pytest.importorskip("ray", reason="the ray extra: pip install 'torchsym[ray]'")

import torchsym  # noqa: E402
from torchsym import discover  # noqa: E402
from torchsym.envs import collect, coverage, get_effector  # noqa: E402
from torchsym.envs.ray_backend import ray_runtime  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def runtime():
    ray_runtime(num_cpus=2)
    yield ray
    ray.shutdown()


def test_the_ray_buffer_covers_the_workspace_as_one_process_does(runtime):
    seed = int(np.random.default_rng().integers(1000))
    local = collect("Reacher-v5", 1000, seed=seed, progress=False)
    remote = collect("Reacher-v5", 1000, seed=seed, backend="ray", num_workers=2, progress=False)
    a, b = coverage(local), coverage(remote)
    assert remote.shape == local.shape
    assert abs(a.occupied_fraction - b.occupied_fraction) < 0.05, (seed, a, b)
    assert np.allclose(a.low, b.low, atol=0.01) and np.allclose(a.high, b.high, atol=0.01), (seed, a, b)
    assert abs(a.mean_nn_distance / b.mean_nn_distance - 1) < 0.1, (seed, a, b)


def test_the_same_seed_and_workers_give_the_same_buffer(runtime):
    one = collect("InvertedPendulum-v5", 300, seed=4, backend="ray", num_workers=2, progress=False)
    two = collect("InvertedPendulum-v5", 300, seed=4, backend="ray", num_workers=2, progress=False)
    three = collect("InvertedPendulum-v5", 300, seed=4, backend="ray", num_workers=3, progress=False)
    assert torch.equal(one, two) and not torch.equal(one, three)


def test_a_worker_that_dies_is_replaced_and_its_share_redone(runtime, tmp_path):
    """Worker 1's process exits mid-share (once: a marker file); the buffer is the one an
    undisturbed run gives, and a warning says which worker was replaced."""
    marker = tmp_path / "died"
    base = get_effector("Reacher-v5")

    class DiesOnce:
        def __init__(self, armed):
            self.armed, self.count = armed, 0

        def reset(self, env, obs):
            base.reset(env, obs)

        def point(self, env, obs):
            self.count += 1
            if self.armed and self.count == 400 and env.unwrapped.np_random is not None:
                import os

                if not marker.exists() and os.environ.get("RAY_JOB_ID"):
                    marker.write_text("x")
                    os._exit(1)
            return base.point(env, obs)

    calm = collect("Reacher-v5", 500, seed=9, backend="ray", num_workers=2, progress=False,
                   effector=DiesOnce(False))
    with pytest.warns(RuntimeWarning, match=r"worker\(s\) \[\d\] died and were replaced"):
        hit = collect("Reacher-v5", 500, seed=9, backend="ray", num_workers=2, progress=False,
                      effector=DiesOnce(True))
    assert marker.exists() and torch.equal(calm, hit)


def test_discover_explores_on_ray(runtime):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        report = discover("InvertedPendulum-v5", backend="ray", num_workers=2, progress=False)
    assert report.group.order == 2 and report.group.contains(torch.diag(torch.tensor([-1.0, 1.0])))


@pytest.mark.parametrize("kwargs, match", [
    (dict(backend="spark"), "backend must be 'local' or 'ray'"),
    (dict(backend="ray", num_workers=0), "num_workers must be an int >= 1"),
    (dict(backend="ray", num_envs=2), "num_envs=2 is for backend='local'"),
])
def test_bad_ray_arguments_are_named_before_any_work(kwargs, match):
    with pytest.raises(ValueError, match=match):
        collect("Reacher-v5", 100, progress=False, **kwargs)
    with pytest.raises(ValueError, match="needs an env id"):
        discover(torch.randn(50, 2), backend="ray")


def test_the_default_import_needs_no_ray():
    code = ("import sys, torchsym, torchsym.envs, torchsym.rl; "
            "torchsym.envs.collect('Reacher-v5', 50, progress=False); "
            "sys.exit(1 if 'ray' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=300).returncode == 0


def _kill_when_it_evaluates(log, killed: list, timeout: float = 300.0) -> None:
    """SIGKILL the Ray worker running ``run_one`` once ``log`` has its first evaluation row."""
    import os
    import signal
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not killed:
        if log.exists() and len(log.read_text().splitlines()) >= 2:
            pids = subprocess.run(["pgrep", "-f", "ray::run_one"], capture_output=True, text=True).stdout.split()
            for pid in pids:
                os.kill(int(pid), signal.SIGKILL)
            if pids:
                killed.extend(pids)
        time.sleep(0.05)


def test_the_rl_benchmark_runs_on_ray_as_it_does_locally_retries_and_resumes(runtime, tmp_path, capsys):
    """One quick run as a Ray task, its worker killed midway (after its first evaluation): the
    task is retried, and gives the same curve as the process pool's run of it (seeded, one torch
    thread); a second call trains nothing (the finished run is on disk)."""
    import importlib.util
    import json
    import threading
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("rl_bench_ray", root / "benchmarks" / "rl_sample_efficiency.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench
    spec.loader.exec_module(bench)
    bench.QUICK["InvertedPendulum-v5"] = bench.Task(950.0, 1, 600, 300, 2)  # a smaller quick task
    argv = ["--quick", "--envs", "InvertedPendulum-v5", "--variants", "plain", "--seeds", "1"]
    run = ("runs", "InvertedPendulum-v5", "plain", "seed0")
    killed = []
    killer = threading.Thread(target=_kill_when_it_evaluates,
                              args=(tmp_path.joinpath("ray", *run, "log.csv"), killed), daemon=True)
    killer.start()
    bench.main(argv + ["--backend", "ray", "--out", str(tmp_path / "ray")])
    killer.join(timeout=1)
    assert killed, "the run finished before its worker could be killed"
    bench.main(argv + ["--jobs", "1", "--out", str(tmp_path / "local")])
    on_ray = json.loads(tmp_path.joinpath("ray", *run, "result.json").read_text())
    local = json.loads(tmp_path.joinpath("local", *run, "result.json").read_text())
    assert on_ray["curve"] == local["curve"] and on_ray["curve_steps"] == local["curve_steps"]
    capsys.readouterr()
    bench.main(argv + ["--backend", "ray", "--out", str(tmp_path / "ray")])
    assert "0 runs to do" in capsys.readouterr().out


def test_a_sweep_on_ray_gives_the_reports_of_the_process_pool(runtime):
    envs = ["InvertedPendulum-v5", "Reacher-v5"]
    on_ray = torchsym.discover_envs(envs, seeds=[5], buffer_size=300, backend="ray", progress=False)
    local = torchsym.discover_envs(envs, seeds=[5], buffer_size=300, jobs=2, progress=False)
    assert not on_ray.errors and set(on_ray.reports) == set(local.reports)
    for key, report in local.reports.items():
        assert on_ray.reports[key].group == report.group
        assert on_ray.reports[key].params["threshold"] == report.params["threshold"]
