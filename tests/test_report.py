"""SymmetryReport: candidates, accepted, a readable table, JSON round trip, corrupt files."""

import json

import pytest
import torch

import torchsym
from torchsym import SymmetryReport
from torchsym.datasets import demo_points


@pytest.fixture(scope="module")
def report():
    return torchsym.discover(demo_points("triangle", 800, seed=0))


def test_candidates_have_every_field(report):
    c = report.candidates[0]
    assert c.kind in ("rotation", "reflection", "rotoreflection")
    assert c.matrix.shape == (2, 2) and isinstance(c.confidence, float) and isinstance(c.accepted, bool)
    assert len(report.accepted) == sum(int(f.accepted.sum()) for f in report.families)
    refl = [c for c in report.candidates if c.kind == "reflection"]
    assert all(abs(torch.tensor(c.axis, dtype=torch.float64).norm().item() - 1) < 1e-6 for c in refl)


def test_str_is_a_table_with_the_group(report):
    text = str(report)
    assert "D3" in text and "rotation" in text and "reflection" in text and "threshold" not in text.split("\n")[0]


def test_save_load_round_trip(report, tmp_path):
    path = report.save(tmp_path / "r.json")
    back = SymmetryReport.load(path)
    assert back.group == report.group
    assert back.to_dict() == report.to_dict()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp")]


def test_truncated_report_raises(report, tmp_path):
    path = report.save(tmp_path / "r.json")
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        SymmetryReport.load(path)


def test_wrong_content_raises(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a torchsym symmetry report"):
        SymmetryReport.load(path)
    good = torchsym.discover(demo_points("square", 300)).to_dict()
    del good["group"]
    path.write_text(json.dumps(good))
    with pytest.raises(ValueError, match="corrupt symmetry report"):
        SymmetryReport.load(path)
