"""method="paper" reproduces the paper's candidate test and its numbers."""

import math

import pytest
import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.discovery.membership import scaled_nn_distance
from torchsym.transforms import rotation_2d


def test_paper_defaults_and_candidate_set_2d():
    report = torchsym.discover(demo_points("square", 500), method="paper")
    p = report.params
    assert (p["epsilon"], p["threshold"], p["num_tests"], p["angle_increment"]) == (0.1, 0.5, 100, 0.034)
    rotations = report.families[0]
    assert rotations.params.numel() == 185  # 0, 0.034, ... < 2 pi
    assert float(rotations.params[-1]) < 2 * math.pi <= float(rotations.params[-1]) + 0.034
    assert len(report.candidates) == 185 + 2


def test_paper_candidate_set_3d():
    report = torchsym.discover(demo_points("box", 500), method="paper")
    assert len(report.candidates) == 3 * 185 + 3
    kinds = [c.kind for c in report.candidates]
    assert kinds.count("reflection") == 3


def test_acceptance_is_strictly_greater_than_threshold():
    report = torchsym.discover(demo_points("square", 500), method="paper", threshold=0.5)
    for c in report.candidates:
        assert c.accepted == (c.confidence > 0.5)


def test_paper_confidence_matches_a_direct_evaluation():
    # every candidate's confidence is a fraction of num_tests: recompute a few directly
    pts = demo_points("triangle", 800, seed=2)
    report = torchsym.discover(pts, method="paper", num_tests=400, epsilon=0.05, seed=2)
    rot = report.families[0]
    for k in (0, 20, 60, 92):
        m = rotation_2d(rot.params[k : k + 1])[0].float()
        # a fresh random draw: equal up to binomial noise
        idx = torch.randint(800, (4000,), generator=torch.Generator().manual_seed(k))
        direct = (scaled_nn_distance(pts[idx] @ m.T, pts, 0.05) <= 1).float().mean()
        se = math.sqrt(max(float(direct) * (1 - float(direct)), 1e-3) / 400)
        assert abs(float(rot.confidence[k]) - float(direct)) < 4 * se + 1e-6


def test_45_degree_rotation_of_a_filled_square_passes_the_paper_test():
    # the paper's weakness (its Sec. IV-B): ~83 % of a filled square stays inside after 45 deg,
    # so the paper's test (Delta = 0.5) accepts it at every epsilon the issue names
    pts = demo_points("square", 4000, seed=0)
    octagon = 8 * math.tan(math.pi / 8) / 4  # area of square and rotated square in common / area
    for eps in (0.1, 0.05, 0.02):
        rep = torchsym.discover(pts, method="paper", epsilon=eps, num_tests=3000)
        rot = rep.families[0]
        k45 = int(torch.argmin((rot.params - math.pi / 4).abs()))
        k90 = int(torch.argmin((rot.params - math.pi / 2).abs()))
        # below the point spacing a moved point finds a buffer point within epsilon only with
        # some probability; the ratio to a true symmetry's confidence cancels it
        ratio = float(rot.confidence[k45]) / float(rot.confidence[k90])
        assert octagon - 0.03 < ratio < octagon + 2 * eps + 0.03
        assert bool(rot.accepted[k45])  # wrongly accepted, as in the paper


def test_half_range_bound():
    # Sec. III-B: a set spanning 180 degrees keeps at most (range - angle) / range under rotation
    g = torch.Generator().manual_seed(0)
    r = torch.sqrt(torch.rand(6000, generator=g))
    a = torch.rand(6000, generator=g) * math.pi
    half_disk = torch.stack([r * torch.cos(a), r * torch.sin(a)], 1)
    rep = torchsym.discover(half_disk, method="paper", epsilon=0.03, num_tests=3000)
    rot = rep.families[0]
    for k in (10, 30, 46, 70):
        angle = float(rot.params[k])
        bound = (math.pi - angle) / math.pi
        assert abs(float(rot.confidence[k]) - bound) < 0.05


def test_paper_mode_on_the_pendulum_band():
    band = demo_points("band", 1000)
    rep = torchsym.discover(band, method="paper")
    names = {f.name: bool(f.accepted.any()) for f in rep.families}
    assert names["reflection over the y-axis (x -> -x)"] and not names["reflection over the x-axis (y -> -y)"]
    assert rep.group.name == "D1"
    # with the paper's 20-fold tolerance everything passes (its Sec. IV-B)
    assert torchsym.discover(band, method="paper", epsilon=2.0).group.name == "O(2)"


@pytest.mark.parametrize("method", ["paper", "calibrated"])
def test_same_seed_same_report(method):
    pts = demo_points("triangle", 600, seed=5)
    a = torchsym.discover(pts, method=method, seed=7).to_dict()
    b = torchsym.discover(pts, method=method, seed=7).to_dict()
    a.pop("timings"), b.pop("timings")
    assert a == b


def test_group_assembly_tests_each_element_once_with_the_same_answer():
    # the assembly verifies a group's elements and the report then describes them: the second
    # look must come from the first (same confidences), and only unseen matrices reach the test
    from torchsym.discovery.assemble import remembering

    buf = demo_points("square", 400).double()
    queries = buf[:100]
    seen = []

    def test(mats):
        seen.append(mats.shape[0])
        moved = torch.einsum("kij,tj->kti", mats, queries)
        return (scaled_nn_distance(moved, buf, 0.05) <= 1).double().mean(dim=1)

    once = remembering(test)
    mats = rotation_2d(torch.tensor([0.3, math.pi / 2, math.pi]), dtype=torch.float64)
    first = once(mats[:2])
    again = once(mats)  # two seen, one new
    assert seen == [2, 1]
    assert torch.equal(again[:2], first)
    assert torch.equal(again, test(mats))
    assert len(set(again.tolist())) == 3  # three different answers, each in its place


@pytest.mark.parametrize("layout", ["block", "gap"])
def test_grid_families_equal_brute_force_whichever_families_need_the_sweep(layout):
    # the lookup settles every image of a family whose tests lie far from the buffer: with such
    # a family between two others ("gap") the swept families are not one block of rows
    from torchsym.discovery.candidates import Family, grid_count
    from torchsym.discovery.grid import BallGrid
    from torchsym.discovery.scoring import grid_families

    buf = demo_points("dome", 1500, seed=3) * 0.5
    eye = torch.eye(3, dtype=torch.float64)
    fams = [Family(f"rotation about {a}", "rotation", eye["xyz".index(a)], eye) for a in "xzy"]
    g = torch.Generator().manual_seed(4)
    tests = torch.stack([buf[torch.randint(1500, (60,), generator=g)] for _ in fams])
    if layout == "gap":
        tests[1] += torch.tensor([0.0, 0.0, 5.0])  # circles about z far above the buffer: all misses
    inc = 0.034
    count = grid_count(inc)
    results = grid_families(fams, tests, buf, BallGrid(buf, 0.1), inc, count)
    for fam, res, t in zip(fams, results, tests):
        images = torch.einsum("kij,tj->tki", fam.matrices(res.params).float(), t)  # (T, count, 3)
        truth = (scaled_nn_distance(images.reshape(-1, 3), buf, 0.1) <= 1).reshape(60, count)
        assert torch.equal(res.confidence, truth.double().mean(0))
    assert 0 < float(results[0].confidence.min()) < 1  # a tilting axis: partly inside
    assert (float(results[1].confidence.max()) == 0) == (layout == "gap")


@pytest.mark.parametrize("method", ["paper", "calibrated"])
def test_a_report_holds_no_inference_tensors(method):
    # the paper test runs under torch.inference_mode; what it returns must be ordinary tensors
    # (a user may take a candidate as the start of a gradient search, or hand it to a layer)
    pts = demo_points("dome", 1500, seed=5) * 0.5
    report = torchsym.discover(pts, method=method, seed=5)
    tensors = [t for fam in report.families for t in (fam.params, fam.matrices, fam.confidence, fam.accepted)]
    tensors += [report.points, report.group.coset_representatives if not report.group.is_finite
                else report.group.elements]
    assert tensors and not any(t.is_inference() for t in tensors)
    m = report.families[0].matrices[:2].requires_grad_()  # in place on a report tensor, outside inference mode
    (m.sum() * 2).backward()
    # and the scratch tensors the sweep reused inside inference mode serve a plain call afterwards
    again = torchsym.discover(pts, method=method, seed=5)
    assert torch.equal(again.families[0].confidence, report.families[0].confidence)
