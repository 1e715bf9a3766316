"""The command line, end to end in a temporary folder."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from torchsym.cli import main
from torchsym.datasets import demo_points


def test_discover_demo_writes_report_and_group(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["discover", "--demo", "triangle", "--buffer-size", "800", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "D3" in text and "SymmetryReport" in text
    report = json.loads((out / "report.json").read_text())
    group = json.loads((out / "group.json").read_text())
    assert report["group"] == group and report["method"] == "calibrated"
    assert (out / "report.png").read_bytes()[:4] == b"\x89PNG"


def test_discover_env_id(tmp_path, capsys):
    out = tmp_path / "reacher"
    assert main(["discover", "Reacher-v5", "--buffer-size", "500", "--quiet", "--out", str(out)]) == 0
    assert "O(2)" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["group.json", "report.json", "report.png"]


def test_unknown_env_id_lists_the_registered_ones():
    with pytest.raises(SystemExit, match="Reacher-v5"):
        main(["discover", "NoSuchEnv-v0", "--quiet"])


def test_discover_points_file_paper_method(tmp_path, capsys):
    path = tmp_path / "pts.npy"
    np.save(path, demo_points("band", 600).numpy())
    assert main(["discover", str(path), "--method", "paper", "--epsilon", "0.1"]) == 0
    assert "D1" in capsys.readouterr().out


def test_discover_split_option(tmp_path):
    path, out = tmp_path / "pts.npy", tmp_path / "run"
    np.save(path, demo_points("square", 600).numpy())
    assert main(["discover", str(path), "--split", "blocks", "--out", str(out)]) == 0
    assert json.loads((out / "report.json").read_text())["params"]["split"] == "blocks"
    with pytest.raises(SystemExit):
        main(["discover", str(path), "--split", "sideways"])


def test_existing_out_is_not_overwritten(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(SystemExit, match="exists and is not empty"):
        main(["discover", "--demo", "square", "--buffer-size", "300", "--out", str(out)])
    assert (out / "keep.txt").read_text() == "mine" and not (out / "report.json").exists()


def test_bad_arguments_give_clear_errors(tmp_path):
    with pytest.raises(SystemExit, match="no such file"):
        main(["discover", str(tmp_path / "missing.npy")])
    with pytest.raises(SystemExit, match="epsilon must be > 0"):
        main(["discover", "--demo", "square", "--buffer-size", "300", "--epsilon", "-1"])
    bad = tmp_path / "pts.txt"
    bad.write_text("1 2")
    with pytest.raises(SystemExit, match=".npy or .pt"):
        main(["discover", str(bad)])


def test_console_script_help():
    res = subprocess.run([sys.executable, "-m", "torchsym", "discover", "--help"], capture_output=True, text=True,
                         check=True)
    for opt in ("--method", "--epsilon", "--seed", "--out", "--demo", "--buffer-size", "--source"):
        assert opt in res.stdout


def test_verify_default_group_writes_files(tmp_path, capsys):
    out = tmp_path / "verify"
    assert main(["verify", "InvertedPendulum-v5", "--states", "4", "--horizon", "5", "--quiet",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "approximate" in text and "confirmed group: D1" in text
    data = json.loads((out / "verify.json").read_text())
    assert data["env_id"] == "InvertedPendulum-v5" and data["passed"]
    assert (out / "verify.png").read_bytes()[:4] == b"\x89PNG"


def test_verify_discovered_group_from_a_file(tmp_path, capsys):
    """discover --out writes group.json; verify --group reads it (O(2) discretised to D8)."""
    run = tmp_path / "run"
    assert main(["discover", "Reacher-v5", "--source", "kinematics", "--buffer-size", "500",
                 "--quiet", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["verify", "Reacher-v5", "--group", str(run / "group.json"), "--states", "3",
                 "--horizon", "3", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "D8 (order 16)" in text and "FAILS" not in text


def test_verify_failing_group_exits_1(tmp_path, capsys):
    import torch

    from torchsym import Group

    path = tmp_path / "g.json"
    Group.from_matrices(torch.tensor([[[1.0, 0.0], [0.0, -1.0]]], dtype=torch.float64)).save(path)
    assert main(["verify", "InvertedPendulum-v5", "--group", str(path), "--states", "3",
                 "--horizon", "3", "--quiet"]) == 1
    assert "FAILS" in capsys.readouterr().out


def test_verify_errors():
    with pytest.raises(SystemExit, match="cannot check FetchPush-v4"):
        main(["verify", "FetchPush-v4", "--quiet"])
    with pytest.raises(SystemExit, match="no such file: nope.json"):
        main(["verify", "Reacher-v5", "--group", "nope.json"])
    with pytest.raises(SystemExit, match="no symmetry spec for env_id 'Hopper-v5'"):
        main(["verify", "Hopper-v5"])


def test_train_writes_a_readable_log(tmp_path, capsys):
    import csv

    out = tmp_path / "run"
    assert main(["train", "CartPole-v1", "--agent", "equivariant", "--steps", "300", "--eval-every",
                 "100", "--eval-episodes", "2", "--quiet", "--out", str(out)]) == 0
    assert "ms per step" in capsys.readouterr().out
    rows = list(csv.DictReader((out / "log.csv").open()))
    assert [int(r["step"]) for r in rows] == [0, 100, 200, 300]
    config = json.loads((out / "config.json").read_text())
    assert config["env_id"] == "CartPole-v1"
    with pytest.raises(SystemExit, match="already exists and is not an empty folder"):
        main(["train", "CartPole-v1", "--steps", "10", "--quiet", "--out", str(out)])


def test_train_errors():
    with pytest.raises(SystemExit, match="no symmetry spec for env_id 'Hopper-v5'"):
        main(["train", "Hopper-v5", "--quiet"])
    with pytest.raises(SystemExit, match="steps must be an int >= 1, got 0"):
        main(["train", "CartPole-v1", "--steps", "0", "--quiet"])


def _exit_code(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    return info.value.code, capsys.readouterr().err


def test_unreadable_inputs_and_outputs_are_one_line_and_status_2_before_any_work(tmp_path, capsys):
    empty, corrupt, folder = tmp_path / "empty.pt", tmp_path / "corrupt.pt", tmp_path / "folder"
    empty.write_bytes(b"")
    corrupt.write_bytes(b"\x80\x02not a pickle at all")
    folder.mkdir()
    (tmp_path / "bad.npy").write_bytes(b"garbage")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases = [
        (["discover", str(empty)], "cannot read"),
        (["discover", str(corrupt)], "cannot read"),
        (["discover", str(tmp_path / "bad.npy")], "cannot read"),
        (["discover", str(folder)], "must be a file"),
        (["discover", "--demo", "square", "--out", str(a_file)], "is a file, not a folder"),
        (["discover", "--demo", "square", "--buffer-size", "0"], "--buffer-size must be an integer >= 4"),
        (["verify", "InvertedPendulum-v5", "--group", str(folder)], "must be a file"),
        (["train", "InvertedPendulum-v5", "--group", str(folder)], "must be a file"),
    ]
    np.save(tmp_path / "pts.npy", demo_points("square", 300).numpy())
    cases.append((["discover", str(tmp_path / "pts.npy"), "--buffer-size", "500"], "not to a points file"))
    for argv, message in cases:
        code, err = _exit_code(argv, capsys)
        assert code == 2, argv
        assert err.startswith("torchsym: error: ") and message in err and err.count("\n") == 1, (argv, err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_out_folder_that_cannot_be_written_fails_before_the_work(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, err = _exit_code(["discover", "--demo", "cube", "--out", str(locked / "run")], capsys)
    finally:
        locked.chmod(0o700)
    assert code == 2 and "not writable" in err


def test_a_scratch_folder_left_by_a_killed_run_does_not_block_the_next(tmp_path):
    out = tmp_path / "run"
    (out / ".tmp-torchsym-abc123").mkdir(parents=True)
    (out / ".tmp-torchsym-abc123" / "report.json").write_text("{half")
    assert main(["discover", "--demo", "square", "--buffer-size", "300", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["group.json", "report.json", "report.png"]


def test_an_interrupted_train_says_so_in_one_line_marks_the_run_and_reruns_in_place(tmp_path):
    import signal
    import time

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "torchsym", "train", "InvertedPendulum-v5", "--agent", "plain",
           "--steps", "200000", "--eval-every", "200", "--eval-episodes", "1", "--quiet", "--out", str(out)]
    # A shell's background job (`cmd &`, as CI may run) starts with SIGINT ignored, and Python
    # then installs no KeyboardInterrupt handler: give the child the default disposition, as a
    # terminal would, so the test is about torchsym and not about how the suite was started.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not ((out / "log.csv").exists() and
                                              len((out / "log.csv").read_text().splitlines()) >= 3):
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:  # never leave a 200 000-step run behind a failed assertion
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "torchsym: interrupted" and "Traceback" not in err
    assert json.loads((out / "config.json").read_text())["status"] == "interrupted"
    rows = (out / "log.csv").read_text().splitlines()
    assert rows[0].startswith("step") and len(rows) >= 3
    # the incomplete run's folder is taken again without --force, and ends complete
    assert main(["train", "InvertedPendulum-v5", "--agent", "plain", "--steps", "200", "--eval-every", "200",
                 "--eval-episodes", "1", "--quiet", "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["status"] == "complete"
    with pytest.raises(SystemExit, match="already exists"):  # a finished run is never overwritten
        main(["train", "InvertedPendulum-v5", "--agent", "plain", "--steps", "200", "--quiet", "--out", str(out)])


def test_import_registers_a_users_environment_before_the_command(tmp_path):
    # a module of the user's, as a file: it registers an effector for an env torchsym has none for
    module = tmp_path / "my_robot.py"
    module.write_text(
        "import numpy as np\n"
        "from torchsym.envs import register_effector\n"
        "register_effector('Swimmer-v5', lambda env, obs: np.array(env.unwrapped.data.qpos[:2]))\n"
    )
    cmd = [sys.executable, "-m", "torchsym", "discover", "Swimmer-v5", "--buffer-size", "120", "--quiet"]
    without = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert without.returncode == 2 and "Swimmer-v5" in without.stderr
    with_import = subprocess.run(cmd[:3] + ["--import", str(module)] + cmd[3:], capture_output=True, text=True,
                                 timeout=600, check=False)
    assert with_import.returncode == 0, with_import.stderr
    assert "SymmetryReport: 2-D buffer of 120 points" in with_import.stdout


def test_a_bad_import_is_one_line_and_status_2(tmp_path, capsys):
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('my module is broken')\n")
    for name, message in ((str(broken), "RuntimeError: my module is broken"),
                          (str(tmp_path / "missing.py"), "no such file"),
                          ("no_such_module_xyz", "ModuleNotFoundError")):
        with pytest.raises(SystemExit) as err:
            main(["--import", name, "discover", "--demo", "square"])
        assert err.value.code == 2
        assert message in capsys.readouterr().err


def test_infer_spec_writes_a_spec_that_verify_and_train_take(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("TORCHSYM_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "swimmer"
    assert main(["infer-spec", "Swimmer-v5", "--states", "8", "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Swimmer-v5: D1" in printed and "forward" in printed
    assert main(["verify", "Swimmer-v5", "--spec", str(out / "spec.json"), "--states", "4", "--quiet"]) == 0
    assert "confirmed group: D1" in capsys.readouterr().out
    run = tmp_path / "run"
    assert main(["train", "Swimmer-v5", "--agent", "equivariant", "--spec", str(out / "spec.json"),
                 "--steps", "200", "--eval-every", "100", "--eval-episodes", "1", "--quiet", "--out", str(run)]) == 0
    config = json.loads((run / "config.json").read_text())
    assert config["group"] == "D1" and config["spec"] == "given"


def test_infer_spec_errors(tmp_path):
    with pytest.raises(SystemExit, match="--origin needs the 3 world coordinates"):
        main(["infer-spec", "Swimmer-v5", "--origin", "1,2", "--quiet"])
    with pytest.raises(SystemExit, match="no MuJoCo model and no registered effector"):
        main(["infer-spec", "MountainCar-v0", "--quiet"])
    (tmp_path / "f").write_text("x")
    with pytest.raises(SystemExit, match="is a file, not a folder"):
        main(["infer-spec", "Swimmer-v5", "--quiet", "--out", str(tmp_path / "f")])
    with pytest.raises(SystemExit, match="no such file"):
        main(["train", "Swimmer-v5", "--spec", str(tmp_path / "missing.json"), "--quiet"])
