"""The three-way decision: weak evidence leaves candidates undecided, never accepted.

Every test here draws its clouds and orientations at random (seeded), and counts false
acceptances: elements of the returned group that are not symmetries of the shape.
"""

import json
import math

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.calibration import ALPHA, MARGIN, calibrate
from torchsym.transforms import reflection_2d, rotation_2d


def _square_false_elements(report, turn: float) -> int:
    """Elements of the report's group more than 10 degrees (a mirror's line: 20 degrees in the
    matrix) from every element of D4 turned by ``turn``: a small buffer fixes the frame to a few
    degrees only; a wrong element is 22.5 degrees off or more."""
    group = report.group
    if not group.is_finite:
        return 1  # every rotation: not a symmetry of a square
    q = rotation_2d([turn], dtype=torch.float64)[0]
    false = 0
    for m in group.elements:
        local = q.T @ m.double() @ q  # in the square's own frame: a signed permutation if true
        if not bool(((local.abs() - local.abs().round()).abs() < math.sin(math.radians(20))).all()):
            false += 1
    return false


def _turned_square(n: int, seed: int):
    turn = float(torch.rand(1, generator=torch.Generator().manual_seed(1000 + seed))) * math.pi / 2
    pts = demo_points("square", n, seed=seed).double() @ rotation_2d([turn], dtype=torch.float64)[0].T
    return pts, turn


@pytest.mark.slow
def test_weak_evidence_never_accepts_a_false_symmetry_over_many_seeds():
    # small buffers, few tests, a tolerance too fine: each at random sizes and orientations
    false, inconclusive, runs = 0, 0, 0
    for seed in range(24):
        n = int(torch.randint(60, 400, (1,), generator=torch.Generator().manual_seed(seed)))
        pts, turn = _turned_square(n, seed)
        for kwargs in ({}, {"num_tests": 60}):
            report = torchsym.discover(pts, seed=seed, **kwargs)
            false += _square_false_elements(report, turn)
            inconclusive += not report.conclusive
            runs += 1
            if report.group.order < 8:  # a subgroup: the report must say the evidence is short
                assert not report.conclusive and "warning: inconclusive" in str(report)
    assert false == 0
    assert inconclusive > runs // 2  # these buffers are too weak to settle D4 most of the time


def test_a_tolerance_finer_than_the_sampling_accepts_nothing_false():
    pts, turn = _turned_square(2000, 3)
    report = torchsym.discover(pts, seed=3, epsilon=0.002)  # the identity itself hits few points
    assert report.params["baseline"] < 0.5
    assert _square_false_elements(report, turn) == 0


def test_enough_evidence_decides_the_square():
    for seed in (11, 12, 13):
        pts, turn = _turned_square(2000, seed)
        report = torchsym.discover(pts, seed=seed)
        assert report.group.name == "D4" and _square_false_elements(report, turn) == 0


def test_the_intervals_separate_a_symmetry_from_a_non_symmetry():
    pts = demo_points("square", 2000, seed=21).double()
    unit = pts / pts.norm(dim=1).pow(2).mean().sqrt()
    cal = calibrate(unit, num_tests=None, generator=torch.Generator().manual_seed(21))
    mats = torch.stack([rotation_2d([math.pi / 2], dtype=torch.float64)[0],
                        reflection_2d([math.pi / 4], dtype=torch.float64)[0],
                        rotation_2d([math.pi / 4], dtype=torch.float64)[0],
                        rotation_2d([2 * math.pi / 7], dtype=torch.float64)[0]])
    j = cal.judge(mats)
    assert j.accepted.tolist() == [True, True, False, False]
    assert j.rejected.tolist() == [False, False, True, True]
    assert cal.margin == pytest.approx(MARGIN * cal.baseline)
    # a quarter of the tests: the same symmetry is not accepted as surely
    few = calibrate(unit, num_tests=100, generator=torch.Generator().manual_seed(21))
    jf = few.judge(mats[:1])
    assert float(jf.upper - jf.lower) > 3 * float(j.upper[0] - j.lower[0])


def _cored_square(n_rim: int, n_core: int, g: torch.Generator) -> torch.Tensor:
    """A square [-1, 1]^2 of ``n_rim`` uniform points plus ``n_core`` in a central disc of radius 0.3."""
    rim = torch.rand(n_rim, 2, generator=g, dtype=torch.float64) * 2 - 1
    r = 0.3 * torch.rand(n_core, generator=g, dtype=torch.float64).sqrt()
    a = torch.rand(n_core, generator=g, dtype=torch.float64) * 2 * math.pi
    return torch.cat([rim, torch.stack([r * a.cos(), r * a.sin()], 1)])


def test_a_dense_core_cannot_vouch_for_what_its_rim_refutes():
    # a square whose points are 80 % in a central disc: the rim decides, never a group of another order
    for seed in range(4):
        pts = _cored_square(400, 1600, torch.Generator().manual_seed(300 + seed))
        report = torchsym.discover(pts, seed=seed)
        assert _square_false_elements(report, 0.0) == 0, report.group.name


def test_a_sparse_rim_refutes_the_core_through_the_hull():
    # 90 % of the points in a central disc, on seeds and turns drawn here: the points test accepts
    # the disc's O(2), the hull check refuses it, and what is left is true and says it is unsure
    for seed in range(3):
        g = torch.Generator().manual_seed(900 + seed)
        pts = _cored_square(200, 1800, g)
        turn = float(torch.rand(1, generator=g)) * math.pi / 2
        pts = pts @ rotation_2d([turn], dtype=torch.float64)[0].T
        with pytest.warns(torchsym.InconclusiveWarning):
            report = torchsym.discover(pts, seed=seed)
        assert _square_false_elements(report, turn) == 0, report.group.name
        support = report.params["support"]
        if support["group"] is not None:  # refused: the group the points test had accepted
            assert not support["passed"] and support["ratio"] > support["limit"]
            assert "convex hull" in report.warning and "support:" in str(report)
        assert json.loads(json.dumps(report.to_dict()))["params"]["support"] == support


def test_the_hull_check_passes_true_groups_of_small_buffers():
    # the check's false refusals are what LIMIT is chosen against: small i.i.d. buffers, random turns
    for name, n in (("square", 300), ("triangle", 300), ("box", 600)):
        for seed in range(2):
            pts = demo_points(name, n, seed=950 + seed).double()
            report = torchsym.discover(pts, seed=seed)
            support = report.params["support"]
            assert support is None or support["passed"], (name, seed, support)


def test_a_repeated_buffer_gives_the_original_group():
    pts = demo_points("rectangle", 1500, seed=4)
    once = torchsym.discover(pts, seed=4)
    twice = torchsym.discover(pts.repeat(2, 1), seed=4)
    assert once.group.name == twice.group.name == "D2"
    assert twice.params["duplicates"] == 1500


def test_the_report_states_its_guarantee_and_what_would_decide(tmp_path):
    pts, _ = _turned_square(150, 5)
    report = torchsym.discover(pts, seed=5)
    p = report.params
    assert p["alpha"] == ALPHA and p["margin"] == pytest.approx(MARGIN * p["baseline"])
    assert p["detectable_excess"] > p["margin"] and p["decisions"] >= 0
    assert p["z"] == pytest.approx(3.0902, abs=1e-3)
    if not report.conclusive:
        assert report.warning.startswith("inconclusive")
        for e in report.undecided:
            assert e["lower"] < p["threshold"] <= e["upper"] or e["decision"] == "closure undecided"
            assert e["points_needed"] is None or e["points_needed"] > 0
    path = report.save(tmp_path / "r.json")
    json.loads(path.read_text())  # strict JSON: no infinity
    back = torchsym.SymmetryReport.load(path)
    assert back.conclusive == report.conclusive and len(back.undecided) == len(report.undecided)
    assert str(back) == str(report)


def test_an_undecided_candidate_is_settled_by_the_points_it_asked_for():
    pts = demo_points("square", 120, seed=8)
    report = torchsym.discover(pts, seed=8)
    assert not report.conclusive
    need = max(e["points_needed"] for e in report.undecided if e["points_needed"] is not None)
    # the estimate is for 90 % power on each element: twice as many points settle all seven
    bigger = torchsym.discover(demo_points("square", min(2 * need, 6000), seed=9), seed=9)
    assert bigger.group.name == "D4"


def test_a_users_threshold_is_the_plain_rule():
    report = torchsym.discover(demo_points("square", 2000, seed=2), seed=2, threshold=0.9)
    assert report.params["alpha"] is None and report.conclusive
    assert "accepted if confidence >= 0.900" in str(report)


def test_an_inconclusive_call_warns_in_python_and_on_the_command_line(capsys):
    from torchsym.cli import main

    with pytest.warns(torchsym.InconclusiveWarning, match="inconclusive"):
        report = torchsym.discover(demo_points("square", 150, seed=6), seed=6)
    assert not report.conclusive
    with pytest.warns(torchsym.InconclusiveWarning):
        assert main(["discover", "--demo", "square", "--buffer-size", "150", "--seed", "6"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"torchsym: warning: {report.warning}"]


def test_degenerate_shapes_get_their_true_groups():
    g = torch.Generator().manual_seed(71)
    x = torch.rand(400, generator=g, dtype=torch.float64) * 2 - 1
    turn = rotation_2d([float(torch.rand(1, generator=g)) * math.pi], dtype=torch.float64)[0]
    segment = torch.stack([x, torch.zeros_like(x)], 1) @ turn.T  # a segment in the plane: D2
    report = torchsym.discover(segment, seed=71)
    assert report.group.name == "D2"
    square = demo_points("square", 1500, seed=72).double()
    flat = torch.cat([square, torch.zeros(1500, 1, dtype=torch.float64)], 1)  # z = 0 in space
    assert torchsym.discover(flat, seed=72).group.name == "D4h"  # D4 times z -> -z


@pytest.mark.parametrize("scale", [1e-12, 1e-6, 1e6, 1e12])
def test_both_methods_are_scale_invariant(scale):
    pts = demo_points("rectangle", 1500, seed=73).double()
    base = torchsym.discover(pts, seed=73)
    assert torchsym.discover(pts * scale, seed=73).group.name == base.group.name == "D2"
    # the paper's epsilon is absolute: scaled along, the same answer
    paper = torchsym.discover(pts, method="paper", epsilon=0.1, seed=73).group.name
    assert torchsym.discover(pts * scale, method="paper", epsilon=0.1 * scale, seed=73).group.name == paper
