"""Group and report files: large valid groups load, malformed files are refused, modes follow the umask."""

import json
import os

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.groups import Group


@pytest.mark.parametrize("group", [Group.dihedral(800), Group.cyclic(1201), Group.octahedral()])
def test_a_large_group_file_round_trips(tmp_path, group):
    path = tmp_path / "g.json"
    group.save(path)
    assert Group.load(path) == group


def test_a_set_that_is_not_closed_is_refused(tmp_path):
    data = Group.dihedral(300).to_dict()
    g = torch.Generator().manual_seed(0)
    for _ in range(3):  # drop a random non-identity element, or duplicate one
        broken = json.loads(json.dumps(data))
        i = int(torch.randint(1, len(broken["elements"]), (1,), generator=g))
        if int(torch.randint(2, (1,), generator=g)):
            del broken["elements"][i]
        else:
            broken["elements"][i] = broken["elements"][i - 1] if i > 1 else broken["elements"][i + 1]
        (tmp_path / "b.json").write_text(json.dumps(broken))
        with pytest.raises(ValueError, match="do not form a group"):
            Group.load(tmp_path / "b.json")


def test_deeply_nested_json_is_a_value_error(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(ValueError, match="not a valid group file"):
        Group.load(path)
    with pytest.raises(ValueError, match="not a valid symmetry report"):
        torchsym.SymmetryReport.load(path)


@pytest.mark.parametrize("elements", ["garbage", [{"kind": "reflection"}], [{"kind": "rotation", "angle": "x",
                                                                             "matrix": [[1, 0], [0, 1]]}]])
def test_a_report_with_malformed_elements_is_refused(tmp_path, elements):
    report = torchsym.discover(demo_points("rectangle", 400, seed=31), seed=0)
    path = report.save(tmp_path / "r.json")
    data = json.loads(path.read_text())
    data["elements"] = elements
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="elements"):
        torchsym.SymmetryReport.load(path)


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_written_files_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        Group.dihedral(3).save(tmp_path / "g.json")
        torchsym.discover(demo_points("square", 300, seed=32), seed=0).save(tmp_path / "r.json")
    finally:
        os.umask(old)
    for name in ("g.json", "r.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~mask


def test_elements_exact_only_to_1e_9_still_load(tmp_path):
    g = torch.Generator().manual_seed(40)
    group = Group.dihedral(60)
    data = group.to_dict()
    noisy = torch.tensor(data["elements"], dtype=torch.float64)
    noisy = noisy + 1e-9 * torch.randn(noisy.shape, generator=g, dtype=torch.float64)
    noisy[0] = torch.eye(2, dtype=torch.float64)
    data["elements"] = noisy.tolist()
    (tmp_path / "n.json").write_text(json.dumps(data))
    assert Group.load(tmp_path / "n.json") == group
