"""Online discovery: the confidence sequence, the tracker on streams of random shapes, envs."""

import json
import math

import pytest
import torch

import torchsym
from torchsym import Group
from torchsym.discovery.online import DELTA, OnlineDiscovery, OnlineReport, knn_ratio
from torchsym.discovery.sequential import ConfidenceSequence

SEED = 771100  # draws of this module: not the seeds the method was developed on


def _rotation(theta: float) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def _polygon(n_sides: int, n: int, gen: torch.Generator, aspect: float = 1.0) -> torch.Tensor:
    """Uniform points in a regular polygon (``aspect`` stretches y), in random order."""
    angles = torch.arange(n_sides, dtype=torch.float64) * 2 * math.pi / n_sides + math.pi / 2
    verts = torch.stack([angles.cos(), angles.sin() * aspect], 1)
    out = []
    while sum(o.shape[0] for o in out) < n:
        p = torch.rand(4 * n, 2, generator=gen, dtype=torch.float64) * 2 - 1
        inside = torch.ones(p.shape[0], dtype=torch.bool)
        for i in range(n_sides):
            a, b = verts[i], verts[(i + 1) % n_sides]
            normal = torch.stack([b[1] - a[1], a[0] - b[0]])
            inside &= (p - a) @ normal <= 0
        out.append(p[inside])
    return torch.cat(out)[:n]


def _placed(points: torch.Tensor, gen: torch.Generator):
    """Points turned by a random angle and moved to a random offset; the offset."""
    theta = float(torch.rand(1, generator=gen)) * 2 * math.pi
    offset = torch.randn(2, generator=gen, dtype=torch.float64) * 3
    return points @ _rotation(theta).T + offset, offset, theta


def _run(tracker: OnlineDiscovery, points: torch.Tensor, batch: int = 500) -> OnlineReport:
    for chunk in points.split(batch):
        tracker.update(chunk)
        if tracker.decided:
            break
    return tracker.report()


# --- the confidence sequence ---------------------------------------------------------------------

def test_sequence_covers_at_all_times_and_gains_power():
    """Paired misses at the margin: an upper bound below it, at any time of 8000, is rare (alpha);
    a true symmetry's (excess 0) falls below it within a few hundred points."""
    gen = torch.Generator().manual_seed(SEED)
    k, alpha, m0 = 1000, 0.02, 0.02
    for excess, check in ((DELTA, "validity"), (0.0, "power")):
        cs = ConfidenceSequence(k, alpha, low=-1.0, high=1.0)
        ever = torch.zeros(k, dtype=torch.bool)
        for _ in range(16):
            g = (torch.rand(500, k, generator=gen) < m0 + excess).double()
            z = (torch.rand(500, k, generator=gen) < m0).double()
            _, upper = cs.update(g - z)
            ever |= (upper < DELTA).any(0)
        rate = float(ever.double().mean())
        if check == "validity":
            assert rate <= alpha  # one side of a two-sided alpha: expected <= alpha / 2
        else:
            assert rate == 1.0


def test_sequence_does_not_depend_on_how_the_stream_is_batched():
    gen = torch.Generator().manual_seed(SEED + 1)
    x = (torch.rand(700, 3, generator=gen) < 0.3).double() - (torch.rand(700, 3, generator=gen) < 0.1).double()
    one = ConfidenceSequence(3, 1e-3, low=-1, high=1)
    lo1, hi1 = one.update(x)
    many = ConfidenceSequence(3, 1e-3, low=-1, high=1)
    parts = [many.update(part) for part in x.split([1, 99, 250, 350])]
    torch.testing.assert_close(torch.cat([p[0] for p in parts]), lo1)
    torch.testing.assert_close(torch.cat([p[1] for p in parts]), hi1)
    assert hi1[-1].sub(lo1[-1]).max() < hi1[10].sub(lo1[10]).min()  # it narrows


@pytest.mark.parametrize("kwargs", [{"alpha": 0}, {"alpha": 1.5}, {"low": 1, "high": 1}])
def test_sequence_refuses_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        ConfidenceSequence(2, **({"alpha": 0.1} | kwargs))


# --- the tracker ---------------------------------------------------------------------------------

@pytest.mark.parametrize("shape, n_sides, aspect, expected", [
    ("square", 4, 1.0, "D4"), ("triangle", 3, 1.0, "D3"), ("rectangle", 4, 0.6, "D2")])
@pytest.mark.parametrize("draw", range(2))
def test_confirms_the_symmetry_of_a_placed_shape(shape, n_sides, aspect, expected, draw):
    gen = torch.Generator().manual_seed(SEED + 10 * draw + n_sides + int(10 * aspect))
    if shape == "rectangle":  # a square's vertices at 45 degrees: stretch y of the square
        pts = _polygon(4, 20_000, gen) @ _rotation(math.pi / 4).T * torch.tensor([1.0, aspect], dtype=torch.float64)
    else:
        pts = _polygon(n_sides, 20_000, gen)
    placed, offset, _ = _placed(pts, gen)
    report = _run(OnlineDiscovery(2, seed=draw), placed)
    assert report.decided and report.group.name == expected, str(report)
    assert report.decided_at <= 8000
    spacing = math.sqrt(4.0 / report.decided_at)
    assert float((report.centre - offset).norm()) < 0.5 * spacing
    # every element maps the shape onto itself: the confirmed group is the symmetry, not a guess
    true_mirrors = Group.dihedral(n_sides if shape != "rectangle" else 2)
    assert report.group.order == true_mirrors.order


def test_an_asymmetric_shape_confirms_nothing():
    """A 30-60-90 triangle, far from isosceles (its best mirror loses a fifth of it): no group over
    20 000 points. (A nearly isosceles one, within the margin, is confirmed D1: that is the margin.)"""
    gen = torch.Generator().manual_seed(SEED + 99)
    a, b, c = (torch.tensor(v, dtype=torch.float64) for v in ((0.0, 0.0), (2.0, 0.0), (0.0, 2 / math.sqrt(3))))
    u, v = torch.rand(20_000, generator=gen, dtype=torch.float64), torch.rand(20_000, generator=gen, dtype=torch.float64)
    flip = u + v > 1
    u, v = torch.where(flip, 1 - u, u), torch.where(flip, 1 - v, v)
    pts = a + u[:, None] * (b - a) + v[:, None] * (c - a)
    placed, _, _ = _placed(pts, gen)
    tracker = OnlineDiscovery(2, seed=3)
    report = _run(tracker, placed, batch=1000)
    assert report.group.order == 1, str(report)
    assert all(h["status"] != "confirmed" for h in report.hypotheses)


def test_confirmations_do_not_flicker_and_the_reference_stays_capped():
    gen = torch.Generator().manual_seed(SEED + 7)
    placed, _, _ = _placed(_polygon(6, 30_000, gen), gen)
    tracker = OnlineDiscovery(2, seed=5, max_reference=4096)
    confirmed_seen: set[int] = set()
    for chunk in placed.split(1000):
        events = tracker.update(chunk)
        now = {h.index for h in tracker.hypotheses if h.status == "confirmed"}
        assert confirmed_seen <= now  # once confirmed, still confirmed
        confirmed_seen = now
        assert all(e["points"] <= tracker.num_points for e in events)
        assert tracker._ref.shape[0] <= 4096
    assert tracker.confirmed_group.name == "D6"
    assert not any(h.status == "revoked" for h in tracker.hypotheses)
    # the reservoir is a uniform sample of what entered: its mean arrival is the stream's middle
    entered = tracker.num_points - tracker._queue.shape[0]
    mean_arrival = float(tracker._ref_arrival.double().mean())
    assert abs(mean_arrival - entered / 2) < 4 * entered / math.sqrt(12 * 4096)


def test_a_near_symmetry_outside_the_margin_is_rejected_or_revoked():
    """A 1 x 0.85 rectangle: its quarter turn loses 15 % of the points, more than the margin."""
    gen = torch.Generator().manual_seed(SEED + 21)
    pts = (torch.rand(40_000, 2, generator=gen, dtype=torch.float64) * 2 - 1) * torch.tensor([1.0, 0.85])
    placed, _, _ = _placed(pts, gen)
    tracker = OnlineDiscovery(2, seed=2)
    for chunk in placed.split(1000):
        tracker.update(chunk)
    assert tracker.confirmed_group.name == "D2"
    assert all(h.status in ("rejected", "revoked") for h in tracker.hypotheses if h.group.order == 8)


def test_a_proposal_refutes_a_near_symmetry_its_batch_test_rejects():
    """A pinwheel (C4, chiral) with a D4 hypothesis raised on its nearest mirrors: they lose a few
    per cent of the points, inside the sequential test's margin, so the sequences may confirm
    them; the batch test's support veto rejects them. Every draw ends with C4 decided and D4
    rejected or revoked, and a proposal's refutation is an event of its own."""
    from torchsym.datasets import demo_points

    turn = _rotation(math.pi / 6)  # D4's mirror normals at 30, 75, 120, 165 degrees: the pinwheel's nearest
    d4 = Group.from_matrices(turn @ Group.dihedral(4).elements.double() @ turn.T)
    refuted = []
    for draw in range(3):
        pts = demo_points("pinwheel", 20_000, seed=SEED + 71 + draw).double()
        tracker = OnlineDiscovery(2, seed=draw)
        tracker.update(pts[:1000])
        tracker._raise(d4, torch.zeros(2, dtype=torch.float64))
        report = _run(tracker, pts[1000:])
        assert report.decided and report.group.name == "C4", str(report)
        eights = [h for h in tracker.hypotheses if h.group.order == 8]
        assert eights and all(h.status in ("rejected", "revoked") for h in eights)
        for h in eights:
            by = [e["by"] for e in report.events if e["hypothesis"] == h.index and e["event"] in ("rejected", "revoked")]
            assert by == ["proposal" if h.refuted else "sequence"]
        refuted += [h.refuted for h in eights]
        assert ("by a proposal" in str(report)) == any(h.refuted for h in eights)
        # a refuted group is not raised again from undecided candidates: no flicker
        first = min((h.decided_at if h.status == "rejected" else h.revoked_at for h in eights if h.refuted), default=None)
        if first is not None:
            assert not [e for e in report.events if e["event"] == "proposed" and e["group"] == "D4" and e["points"] > first]
    assert any(refuted)


def test_of_two_confirmed_continuous_groups_the_larger_is_reported():
    """A ring: SO(2) and O(2) both confirmed (SO(2) raised by hand beside the proposals'); the
    report is O(2), both being infinite (its mirrors are a second coset of the turns)."""
    from torchsym.datasets import demo_points

    for draw in range(3):
        pts = demo_points("reacher", 12_000, seed=SEED + 81 + draw).double()
        tracker = OnlineDiscovery(2, seed=draw)
        tracker._raise(Group.so2(), torch.zeros(2, dtype=torch.float64))
        for chunk in pts.split(500):
            tracker.update(chunk)
        confirmed = {h.group.name for h in tracker.hypotheses if h.status == "confirmed"}
        assert {"SO(2)", "O(2)"} <= confirmed, confirmed
        assert tracker.confirmed_group.name == "O(2)" and tracker.report().group.name == "O(2)"


def test_three_dimensional_box():
    gen = torch.Generator().manual_seed(SEED + 31)
    pts = (torch.rand(12_000, 3, generator=gen, dtype=torch.float64) * 2 - 1) * torch.tensor([1.0, 0.7, 0.45])
    offset = torch.randn(3, generator=gen, dtype=torch.float64)
    report = _run(OnlineDiscovery(3, seed=1), pts + offset, batch=1000)
    assert report.group.name == "D2h" and report.decided, str(report)
    assert float((report.centre - offset).norm()) < 0.05


def test_knn_ratio_is_scale_free_and_handles_duplicates():
    gen = torch.Generator().manual_seed(SEED + 41)
    ref = torch.rand(3000, 2, generator=gen, dtype=torch.float64)
    q = torch.rand(500, 2, generator=gen, dtype=torch.float64)
    torch.testing.assert_close(knn_ratio(q * 7.5, ref * 7.5), knn_ratio(q, ref))
    copies = torch.zeros(10, 2, dtype=torch.float64)
    assert float(knn_ratio(torch.zeros(1, 2, dtype=torch.float64), copies)[0]) == 0.0


@pytest.mark.parametrize("bad, error", [
    ({"dim": 4}, ValueError), ({"dim": 2, "alpha": 0.0}, ValueError), ({"dim": 2, "split": "rows"}, ValueError),
    ({"dim": 2, "lag": -1}, ValueError), ({"dim": 2, "thin": 3}, TypeError), ({"dim": 2, "centre": "middle"}, ValueError)])
def test_tracker_refuses_bad_arguments(bad, error):
    dim = bad.pop("dim")
    with pytest.raises(error):
        OnlineDiscovery(dim, **bad)


def test_update_refuses_bad_points():
    tracker = OnlineDiscovery(2)
    with pytest.raises(ValueError, match="3 columns|2 columns"):
        tracker.update(torch.zeros(5, 3))
    with pytest.raises(ValueError, match="NaN"):
        tracker.update(torch.tensor([[0.0, float("nan")]]))
    assert tracker.num_points == 0  # nothing half-taken


# --- the public door, reports, envs ---------------------------------------------------------------

def test_discover_online_on_a_buffer_and_the_report_files(tmp_path):
    gen = torch.Generator().manual_seed(SEED + 51)
    placed, offset, _ = _placed(_polygon(5, 20_000, gen), gen)
    report = torchsym.discover(placed, online=True, seed=4)
    assert isinstance(report, OnlineReport) and report.group.name == "D5" and report.conclusive
    text = str(report)
    assert "D5" in text and "decided at" in text
    saved = json.loads(report.save(tmp_path / "online.json").read_text())
    assert saved["group"] == "D5" and saved["decided_at"] == report.decided_at
    assert [e["event"] for e in saved["events"]][-1] == "decided"
    png = report.plot(tmp_path / "online.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=".png"):
        report.plot(tmp_path / "online.jpg")


@pytest.mark.parametrize("kwargs", [{"method": "paper"}, {"epsilon": 0.1}, {"threshold": 0.5}, {"num_tests": 50}])
def test_discover_online_refuses_batch_only_parameters(kwargs):
    with pytest.raises(ValueError, match="online=True"):
        torchsym.discover(torch.rand(100, 2), online=True, **kwargs)


def test_discover_online_type_checks_the_flag():
    with pytest.raises(TypeError, match="online"):
        torchsym.discover(torch.rand(100, 2), online="yes")


def test_explore_online_stops_the_reacher_when_decided():
    from torchsym.discovery import explore_online

    report = explore_online("Reacher-v5", seed=11, progress=False, max_points=12_000)
    assert report.decided and report.group.name == "O(2)", str(report)
    assert report.steps is not None and report.steps <= report.num_points <= 12_000
    assert report.num_points == report.decided_at  # it stopped at the decision
    assert float(report.centre.norm()) < 0.01


def test_explore_online_cap_and_arguments():
    from torchsym.discovery import explore_online

    report = explore_online("InvertedPendulum-v5", seed=12, progress=False, max_points=600, batch=200)
    assert report.num_points == 600 and report.steps <= 600
    with pytest.raises(ValueError, match="max_points"):
        explore_online("InvertedPendulum-v5", max_points=0)
    with pytest.raises(TypeError, match="tracker"):
        explore_online("InvertedPendulum-v5", tracker="mine")
    with pytest.raises(ValueError, match="dim"):
        explore_online("InvertedPendulum-v5", tracker=OnlineDiscovery(3))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_tracker_runs_on_cuda():
    gen = torch.Generator().manual_seed(SEED + 61)
    placed, _, _ = _placed(_polygon(4, 10_000, gen), gen)
    report = _run(OnlineDiscovery(2, seed=1, device="cuda"), placed.cuda())
    assert report.group.name == "D4"


# --- training with the group found on the agent's own stream -------------------------------------

@pytest.mark.parametrize("agent", ["augment", "canonical"])
def test_train_takes_up_the_group_confirmed_on_its_own_stream(agent, tmp_path):
    """No update (learning starts after the run): what is tested is the stream, the tracker and
    the take-up. Reacher's random-action stream confirms O(2): the augmenter takes D8, the frame
    O(2) itself; every event has its step and is in config.json."""
    from torchsym.rl import train

    result = train("Reacher-v5", agent, group="online", steps=8000, seed=SEED % 89, progress=False,
                   eval_every=8000, eval_episodes=1, learning_starts=8000, out=tmp_path / "run")
    taken = [e for e in result.group_events if e["event"] == "taken up"]
    assert taken and 0 < taken[0]["step"] <= 8000, result.group_events
    assert [e["step"] for e in result.group_events] == sorted(e["step"] for e in result.group_events)
    assert result.config["group"] == "online" and result.config["group_final"] == "O(2)"
    if agent == "augment":
        assert taken[-1]["group"] == "D8" and result.agent.augmenter.order == 16
    else:
        assert taken[-1]["group"] == "O(2)" and result.agent.frame.mirror  # the planar frame of O(2)
        frames = [m.frame for net in result.agent.networks().values() for m in net.modules() if hasattr(m, "frame")]
        assert frames and all(f is result.agent.frame for f in frames)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["group_events"] == result.group_events and saved["status"] == "complete"


def test_train_online_takes_up_the_pendulums_mirror(tmp_path):
    """InvertedPendulum's thin band: the first confirmed mirror may be a degree off, or its centre
    a few millimetres off the spec's origin, and is refused; a later proposal refines both and
    the mirror x -> -x is taken up. No group is refused twice about the same centre."""
    from torchsym.rl import train

    result = train("InvertedPendulum-v5", "augment", group="online", steps=8000, seed=SEED % 97, progress=False,
                   eval_every=8000, eval_episodes=1, learning_starts=8000, out=tmp_path / "run")
    taken = [e for e in result.group_events if e["event"] == "taken up"]
    assert taken and taken[-1]["group"] == "D1", result.group_events
    assert result.agent.augmenter.order == 2 and result.config["group_final"] == "D1"
    refused = [(e["group"], e["why"]) for e in result.group_events if e["event"] == "refused"]
    assert len(refused) == len(set(refused))


def test_train_online_refuses_the_weight_sharing_agent():
    from torchsym.rl import train

    with pytest.raises(ValueError, match="group='online'.*augment"):
        train("InvertedPendulum-v5", "equivariant", group="online", steps=10, progress=False)
    with pytest.raises(ValueError, match="group must be"):
        train("InvertedPendulum-v5", "augment", group="sometimes", steps=10, progress=False)
