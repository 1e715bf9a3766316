"""The command line, end to end in a temporary folder."""

import json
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
