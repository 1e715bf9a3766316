"""Online discovery: symmetries confirmed while the points arrive, with an anytime-valid guarantee.

:class:`OnlineDiscovery` takes end-effector points in batches, as an agent produces them, and
keeps two things apart:

* **Proposals** (what to test). At ``first_proposal`` points, then every time the stream has
  doubled, and again whenever every open hypothesis has been decided, the batch test
  (:func:`torchsym.discover`, calibrated, centre ``"auto"``) runs on a sample of the points seen so
  far (at most ``max_proposal``). A non-trivial group it finds becomes a *hypothesis*: its
  elements, as affine maps about its centre, to be tested on the points that arrive **after** it
  was proposed. The data that chose a hypothesis never tests it.
* **Confirmation** (the sequential test). Each arriving point ``x`` is tested against a
  reference (a uniform reservoir of at most ``max_reference`` earlier points, ``lag`` points
  behind the stream: a point's own trajectory is not its reference). The tolerance is scale-free:
  ``x`` is *hit* when its nearest reference point is within ``scale`` times its ``k``-th nearest
  (``k = 8``), a ratio whose distribution does not depend on the density, so the resolution
  follows the reference as it fills without recomputing anything. ``scale`` is set once, at the
  first proposal, so that the identity hits 98 % of fresh points. For each element ``g`` the
  paired difference ``d = miss(g x) - miss(x)`` is the evidence that ``g`` loses points the
  identity keeps; its running mean has a :class:`~torchsym.discovery.sequential.ConfidenceSequence`.
  An element is *accepted* the first time the sequence's upper bound falls below the margin
  ``delta`` (0.06, the batch test's), *rejected* the first time its lower bound rises above
  ``delta / 2`` (between the two an indifference zone: either may come first, so every
  hypothesis is decided in finite time), and never reconsidered. A hypothesis is *confirmed* when all of its elements are accepted,
  rejected as soon as one is.
* **Refutation by a proposal.** The sequential test bounds the share of points an element loses;
  the batch test also asks that it keep the sparse parts of the shape (its support veto). A
  near-symmetry inside the margin can pass the first and fail the second (a pinwheel's mirrors
  lose the tips of its arms). So a pending or confirmed hypothesis about the proposal's centre
  with an element the proposal's batch test *rejected* (outside its group, every tested
  candidate near it rejected, on more points than chose the hypothesis) is rejected or revoked,
  and no undecided candidate raises its group again. An element the batch test left undecided,
  or never tested, refutes nothing. A proposal whose group holds a hypothesis's elements,
  refined and snapped on more points, hands it those matrices (the maps stay chosen by the past).

**Guarantee.** Hypothesis ``k`` is tested at level ``alpha_k = alpha / (k (k + 1))``, which sums to
``alpha`` over every hypothesis the stream will ever raise. The sequences are valid at all times,
so however often :meth:`OnlineDiscovery.report` is read: with probability at least ``1 - alpha``
no group with an element whose excess miss rate exceeds ``delta`` is ever confirmed, and no
hypothesis whose elements are all within ``delta / 2`` (a symmetry's is 0) is ever rejected or
revoked by its sequences. The excess is the running average
of each point's conditional excess given the past, which is what a trajectory stream allows.
A refutation by a proposal adds the batch test's error, at most ``1e-3`` per element and
proposal (:mod:`torchsym.discovery.calibration`), and proposals are raised ``O(log N)`` times.

**Decided** means nothing is pending and the latest proposal, on everything seen so far, holds
every element of the confirmed group (the batch test accepts what the stream confirmed), raised
nothing new and refuted nothing: the stream has shown what it can.
:attr:`OnlineDiscovery.confirmed_group` is the largest confirmed group (of equal orders, the one
whose worst element has lost the fewest points since its confirmation); a proposal whose group
is smaller than it, or one already under test, is not raised again.

**Cost.** A batch of ``B`` points costs ``B`` times the open elements nearest-neighbour queries
against the capped reference (a k-d tree on CPU, a chunked scan on CUDA), and the proposals, on
at most ``max_proposal`` points each, are raised ``O(log N)`` times: nothing grows with the
whole stream.
"""

from __future__ import annotations

import torch

from .._checks import as_points, check_int, resolve_device
from ..groups import Group
from .calibrated import calibrated_discover
from .calibration import COVERAGE, MARGIN
from .candidates import ANGLE_INCREMENT
from .centre import check_centre, moved_directions
from .hypotheses import Hypothesis, OnlineReport, group_size
from .proposals import (CENTRE_TOL, MATRIX_TOL, batch_decisions, batch_rejects, check_elements, holds,
                        proposal_centre, proposed_groups)
from .sequential import ConfidenceSequence

__all__ = ["OnlineDiscovery", "OnlineReport", "Hypothesis"]

KNN = 8  # the k of the scale-free tolerance: nearest over k-th nearest reference point
ALPHA = 1e-3  # the default probability of ever confirming a false group (or rejecting a true one)
DELTA = MARGIN * COVERAGE  # the margin on the excess miss rate, as in the batch test (0.06)
# Rejected (or revoked) once the excess is shown above half the margin: between the two, either
# decision may come first (an indifference zone), and so every hypothesis is decided in finite
# time. Rejecting only above DELTA would leave a near-symmetry whose excess is about DELTA (a
# mirror a degree off on InvertedPendulum's thin band) pending for ever, and the stream undecided.
REJECT = DELTA / 2
_MAX_SCALE = 0.95  # at 1 every point would hit (its nearest is never farther than its k-th)
_REPROPOSE = 1.25  # a proposal after a decision waits until the stream has grown this much
SPLITS = ("random", "blocks")


class OnlineDiscovery:
    """Confirm an effector's symmetries while its points arrive (see the module for the method).

    Args:
        dim: 2 or 3, the points' dimension.
        alpha: probability of ever confirming a false group, over the whole stream (default 1e-3).
        seed: seed of every random draw (reservoir, proposals).
        split: how proposals split their sample, as :func:`torchsym.discover`'s ``split``:
            ``"random"`` for independent points, ``"blocks"`` for a stream along trajectories.
        lag: points a point waits before it joins the reference: at least an episode's length
            for a stream along trajectories, so a test point's own trajectory is not what it is
            compared against (default 0: independent points).
        max_reference: the reference reservoir's size (a uniform sample of the stream).
        max_proposal: at most this many points per proposal.
        first_proposal: points before the first proposal.
        centre: the proposals' ``centre`` (``"auto"``, ``None`` for the origin, or a point).
        thin: ``thin(points, k) -> (m, dim)``, how a proposal picks its sample from the points seen
            (``(n, dim)``, in stream order; ``k = min(n, max_proposal)``). Default: ``k`` at random.
            For a raw exploration stream, dense near the reset pose, a subsample with wide
            coverage (:func:`torchsym.envs.coverage_subsample`) is what the batch test needs.
        device: where the tests run (default CPU).

    Example:
        >>> import torch
        >>> tracker = OnlineDiscovery(2, seed=0)
        >>> square = torch.rand(20_000, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
        >>> for batch in square.split(1000):
        ...     _ = tracker.update(batch)
        >>> tracker.confirmed_group.name, tracker.decided
        ('D4', True)
    """

    def __init__(self, dim: int, *, alpha: float = ALPHA, seed: int = 0, split: str = "random", lag: int = 0,
                 max_reference: int = 8192, max_proposal: int = 4096, first_proposal: int = 500,
                 centre="auto", thin=None, device=None):
        if isinstance(dim, bool) or dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0 < alpha < 1:
            raise ValueError(f"alpha must be a number in (0, 1), got {alpha!r}")
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        self.dim, self.alpha, self.split = dim, float(alpha), split
        self.seed = check_int(seed, "seed", minimum=0, allow_none=False)
        self.lag = check_int(lag, "lag", minimum=0, allow_none=False)
        self.max_reference = check_int(max_reference, "max_reference", minimum=2 * KNN, allow_none=False)
        self.max_proposal = check_int(max_proposal, "max_proposal", minimum=64, allow_none=False)
        self.first_proposal = check_int(first_proposal, "first_proposal", minimum=64, allow_none=False)
        self.centre = check_centre(centre, dim)
        if thin is not None and not callable(thin):
            raise TypeError(f"thin must be None or a callable (points, k) -> points, got {type(thin).__name__}")
        self.thin = thin
        self.device = resolve_device(device)
        self.hypotheses: list[Hypothesis] = []
        self.events: list[dict] = []
        self.num_points = 0
        self.scale: float | None = None
        self.spread: float | None = None  # the latest proposal sample's RMS radius about its mean
        self.decided_at: int | None = None
        self._gen = torch.Generator().manual_seed(self.seed)
        self._ref = torch.zeros(0, dim, dtype=torch.float64, device=self.device)
        self._ref_arrival = torch.zeros(0, dtype=torch.long)
        self._entered = 0  # points that ever entered the reservoir
        self._queue = torch.zeros(0, dim, dtype=torch.float64, device=self.device)  # waiting out the lag
        self._next_proposal = self.first_proposal
        self._last_proposal: int | None = None
        self._last_raised = 0  # hypotheses the latest proposal raised
        self._last_contested = False  # the latest proposal lacks an element of the confirmed group
        self._last_refuted = 0  # hypotheses the latest proposal refuted
        self._resolved_since = False

    # --- the stream --------------------------------------------------------------------------
    def update(self, points) -> list[dict]:
        """Take a batch of ``(B, dim)`` points (in stream order); return the events it caused."""
        pts = as_points(points, device=self.device, min_points=1).to(torch.float64)
        if pts.shape[1] != self.dim:
            raise ValueError(f"points must have {self.dim} columns (this tracker's dim), got {pts.shape[1]}")
        start = len(self.events)
        self._test(pts)
        self._enqueue(pts)
        self.num_points += pts.shape[0]
        n = self.num_points
        due = n >= self._next_proposal
        again = (self._resolved_since and not self._open() and self._last_proposal is not None
                 and n >= _REPROPOSE * self._last_proposal)
        if due or again:
            self._propose()
        return self.events[start:]

    @property
    def confirmed_group(self) -> Group:
        """The largest confirmed group (trivial until one is confirmed)."""
        best = self._best()
        return Group.trivial(self.dim) if best is None else best.group

    @property
    def confirmed_centre(self) -> torch.Tensor | None:
        """``(d,)`` the point the confirmed group's elements fix (``None`` until one is confirmed)."""
        best = self._best()
        return None if best is None else best.centre.clone()

    @property
    def undecided(self) -> list[Hypothesis]:
        """The hypotheses still under test."""
        return self._open()

    @property
    def decided(self) -> bool:
        """Nothing pending, and the latest proposal held the confirmed group, raised nothing new and
        refuted nothing."""
        return (self._last_proposal is not None and not self._last_contested and not self._last_raised
                and not self._last_refuted and not self._open())

    def report(self) -> OnlineReport:
        """A snapshot of what is decided now."""
        return OnlineReport(
            dim=self.dim, num_points=self.num_points, group=self.confirmed_group,
            centre=self.confirmed_centre, decided=self.decided, decided_at=self.decided_at,
            hypotheses=[h.to_dict() for h in self.hypotheses], events=[dict(e) for e in self.events],
            params={"alpha": self.alpha, "delta": DELTA, "scale": self.scale, "knn": KNN, "lag": self.lag,
                    "max_reference": self.max_reference, "max_proposal": self.max_proposal,
                    "first_proposal": self.first_proposal, "split": self.split, "seed": self.seed})

    # --- internals ---------------------------------------------------------------------------
    def _open(self) -> list[Hypothesis]:
        return [h for h in self.hypotheses if h.status == "pending"]

    def _best(self) -> Hypothesis | None:
        done = [h for h in self.hypotheses if h.status == "confirmed"]
        # the largest; of equal order, the one whose worst element loses the fewest points since
        # its confirmation (a thin buffer confirms near-symmetries within the margin beside the
        # symmetry: the symmetry's excess tends to 0, theirs does not)
        return max(done, key=lambda h: (group_size(h.group), -h.worst_excess, h.index)) if done else None

    def _event(self, event: str, hyp: Hypothesis | None, group: str, at: int | None = None,
               by: str = "sequence") -> None:
        self.events.append({"points": self.num_points if at is None else at, "event": event, "group": group,
                            "hypothesis": None if hyp is None else hyp.index, "by": by})

    def _test(self, pts: torch.Tensor) -> None:
        """Feed each open hypothesis's sequences with the batch's paired misses, in stream order."""
        open_ = [h for h in self.hypotheses if h.status in ("pending", "confirmed")]
        if not open_ or self.scale is None or self._ref.shape[0] < KNN:
            return
        mats = torch.cat([h.matrices for h in open_]).to(pts)
        offs = torch.cat([h.offsets for h in open_]).to(pts)
        images = torch.einsum("kij,bj->bki", mats, pts) + offs[None]  # (B, K, d)
        ratio = knn_ratio(torch.cat([pts, images.reshape(-1, self.dim)]), self._ref)
        miss = ratio > self.scale
        b = pts.shape[0]
        diff = (miss[b:].reshape(b, -1).double() - miss[:b, None].double())  # (B, K)
        col = 0
        for h in open_:
            k = h.matrices.shape[0]
            self._advance(h, diff[:, col : col + k])
            col += k

    def _advance(self, h: Hypothesis, diff: torch.Tensor) -> None:
        lower, upper = h.sequence.update(diff)
        lower, upper = lower.cpu(), upper.cpu()
        h.excess = torch.stack([lower[-1], upper[-1]], dim=1)
        base = self.num_points + 1  # the batch's first point is the stream's (num_points + 1)-th
        t = diff.shape[0]
        idx = torch.arange(t)[:, None]
        first_rej = torch.where(lower > REJECT, idx, t + 1).amin(0)  # (K,)
        if h.status == "confirmed":  # watched: a confirmation the growing resolution refutes is revoked
            if bool((first_rej <= t).any()):
                h.status, h.revoked_at = "revoked", base + int(first_rej.min())
                self._event("revoked", h, h.group.name, h.revoked_at)
                self._resolved_since = True  # what is confirmed changed: the next proposal may decide
            return
        first_acc = torch.where(upper < DELTA, idx, t + 1).amin(0)
        open_el = h.state == 0
        acc = open_el & (first_acc < first_rej)
        rej = open_el & (first_rej < first_acc)
        if not (acc | rej).any():
            return
        h.state = torch.where(acc, torch.ones_like(h.state), torch.where(rej, -torch.ones_like(h.state), h.state))
        if rej.any():
            h.status, h.decided_at = "rejected", base + int(first_rej[rej].min())
        elif (h.state == 1).all():
            h.status, h.decided_at = "confirmed", base + int(first_acc[acc].max())
            # watched from here on by a fresh sequence at the same level: a true symmetry is
            # revoked with probability at most alpha_k, a near-symmetry outside the margin
            # once the reference resolves it
            h.sequence = ConfidenceSequence(h.state.numel(), h.alpha, low=-1.0, high=1.0, device=self.device)
        else:
            return
        self._event(h.status, h, h.group.name, h.decided_at)
        self._resolved_since = True

    def _enqueue(self, pts: torch.Tensor) -> None:
        """Queue the batch; points ``lag`` behind the stream join the reservoir."""
        queue = torch.cat([self._queue, pts])
        cut = max(queue.shape[0] - self.lag, 0)
        self._queue = queue[cut:]
        release = queue[:cut]
        if release.shape[0] == 0:
            return
        arrival = torch.arange(self.num_points + pts.shape[0] - queue.shape[0],
                               self.num_points + pts.shape[0] - queue.shape[0] + cut)
        free = max(self.max_reference - self._ref.shape[0], 0)
        head, tail = release[:free], release[free:]
        self._ref = torch.cat([self._ref, head])
        self._ref_arrival = torch.cat([self._ref_arrival, arrival[:free]])
        if tail.shape[0]:  # reservoir sampling: the i-th point to enter replaces a slot w.p. cap / i
            i = torch.arange(self._entered + free + 1, self._entered + release.shape[0] + 1, dtype=torch.float64)
            keep = torch.rand(i.shape[0], generator=self._gen, dtype=torch.float64) < self.max_reference / i
            slots = torch.randint(self.max_reference, (i.shape[0],), generator=self._gen)
            rows = keep.nonzero().flatten()  # into tail
            last = torch.full((self.max_reference,), -1, dtype=torch.long).scatter_reduce(
                0, slots[rows], rows, "amax")  # several draws on one slot: the latest point keeps it
            taken = (last >= 0).nonzero().flatten()
            src = last[taken]
            self._ref[taken.to(self.device)] = tail[src.to(self.device)]
            self._ref_arrival[taken] = arrival[free:][src]
        self._entered += release.shape[0]

    def _sample(self) -> torch.Tensor:
        """At most ``max_proposal`` of the points seen (reservoir and queue), in stream order."""
        pts = torch.cat([self._ref, self._queue])
        arrival = torch.cat([self._ref_arrival, torch.arange(self.num_points - self._queue.shape[0], self.num_points)])
        pts = pts[torch.argsort(arrival).to(self.device)]
        k = min(pts.shape[0], self.max_proposal)
        if self.thin is not None:
            return as_points(self.thin(pts, k), name="thin(points, k)", device=self.device).to(torch.float64)
        if pts.shape[0] > k:  # k at random, kept in stream order
            pick = torch.randperm(pts.shape[0], generator=self._gen)[:k].sort().values
            pts = pts[pick.to(self.device)]
        return pts

    def _calibrate(self) -> None:
        """``scale``: the identity hits 98 % of fresh points (the later half of the reservoir, in
        stream order, against the earlier half)."""
        order = torch.argsort(self._ref_arrival).to(self.device)
        ref = self._ref[order]
        half = ref.shape[0] // 2
        ratio = knn_ratio(ref[half:], ref[:half])
        self.scale = min(float(torch.quantile(ratio, COVERAGE)), _MAX_SCALE)

    def _propose(self) -> None:
        n = self.num_points
        if self.scale is None:
            if self._ref.shape[0] < 4 * KNN:
                self._next_proposal = 2 * n
                return
            self._calibrate()
        self._last_proposal, self._resolved_since = n, False
        self._next_proposal = max(2 * n, self._next_proposal)
        sample = self._sample()
        seed = self.seed + len(self.hypotheses) + 1
        # the batch test as discover(sample, split=..., centre=...) runs it (not through the front
        # door, which hands discover(online=True) to this module): its defaults, no warning
        found = calibrated_discover(sample, None, None, None, ANGLE_INCREMENT, torch.Generator().manual_seed(seed),
                                    seed, self.split, self.centre)
        centre = proposal_centre(found)
        if found.centre is not None:
            self._recentre(centre)
        self.spread = float((sample - sample.mean(0)).pow(2).sum(1).mean().sqrt())
        self._realign(found.group)
        self._last_refuted = self._refute(found, centre, CENTRE_TOL * self.spread)
        best = self._best()
        self._last_contested = best is not None and not holds(found.group, best.group)
        raised = 0
        for group, undecided in proposed_groups(found):
            if not self._covered(group, centre, CENTRE_TOL * self.spread, undecided):
                self._raise(group, centre)
                raised += 1
        if not raised:
            self._event("proposed", None, found.group.name, by="proposal")
        self._last_raised = raised
        if self.decided and self.decided_at is None:
            self.decided_at = n
            self._event("decided", self._best(), self.confirmed_group.name, by="proposal")

    def _recentre(self, centre: torch.Tensor) -> None:
        """Move every open or watched hypothesis's centre, in the directions its elements move, to
        the latest proposal's estimate (from more points than its own). The maps stay fixed by the
        past, so the sequences stay valid; a right group about a centre that its first, smaller
        sample put a little off is not refuted for that once the reference resolves it."""
        for h in self.hypotheses:
            if h.status not in ("pending", "confirmed"):
                continue
            basis = moved_directions(h.matrices.cpu())
            c = h.centre + basis @ (basis.T @ (centre - h.centre))
            h.centre = c
            h.offsets = (c[None] - h.matrices.cpu() @ c).to(self.device)

    def _realign(self, group: Group) -> None:
        """A pending or confirmed finite hypothesis of the same order as the proposal's ``group``,
        each of whose elements is near one of ``group``'s, takes those elements: refined (and
        snapped) on more points than its own proposal had. A mirror its first sample tilted by
        a degree becomes the exact one a spec can lift."""
        if group.order == 1 or not group.is_finite:
            return
        new = group.elements.to(torch.float64)
        for h in self.hypotheses:
            if h.status not in ("pending", "confirmed") or not h.group.is_finite or h.group.order != group.order:
                continue
            mats = h.matrices.cpu()
            gap = (mats[:, None] - new[None]).flatten(2).abs().amax(2)  # (K, |G|)
            near, pick = gap.min(1)
            if float(near.max()) > MATRIX_TOL or float(near.max()) == 0.0:
                continue
            h.group = group
            h.matrices = new[pick].to(self.device)
            h.offsets = (h.centre[None] - new[pick] @ h.centre).to(self.device)

    def _refute(self, found, centre: torch.Tensor, tol: float) -> int:
        """Reject (pending) or revoke (confirmed) each hypothesis about the proposal's centre with
        an element the proposal's batch test rejected; return how many."""
        tested, kept = batch_decisions(found)
        refuted = 0
        for h in self.hypotheses:
            if h.status not in ("pending", "confirmed") or float((h.centre - centre.cpu()).norm()) > tol:
                continue
            mats = h.matrices.cpu()
            if tested.shape[0] == 0 or not bool(batch_rejects(mats, found.group, tested, kept).any()):
                continue
            if h.status == "pending":
                h.status, h.decided_at = "rejected", self.num_points
            else:
                h.status, h.revoked_at = "revoked", self.num_points
            h.refuted = True
            self._event(h.status, h, h.group.name, by="proposal")
            self._resolved_since = True
            refuted += 1
        return refuted

    def _covered(self, group: Group, centre: torch.Tensor, tol: float, undecided: bool = False) -> bool:
        """Tested already: a hypothesis about nearly the same centre that holds every generator of
        ``group`` (of the same order, or confirmed and larger). A rejected or revoked one counts
        until the stream has doubled since it was proposed: the same elements are not raised again
        from about the same data, but are from twice as much (their matrices and centre then come
        from a finer estimate). One that a proposal refuted counts for ever against a group raised
        from ``undecided`` candidates (only a proposal that accepts it raises it again)."""
        for h in self.hypotheses:
            larger = group_size(h.group) > group_size(group) and h.status == "confirmed"
            if not (larger or h.group.name == group.name):
                continue
            stale = h.status in ("rejected", "revoked") and self.num_points >= 2 * h.proposed_at
            if stale and not (h.refuted and undecided):
                continue
            if float((h.centre - centre.cpu()).norm()) > tol:
                continue
            if holds(h.group, group):
                return True
        return False

    def _raise(self, group: Group, centre: torch.Tensor) -> None:
        k = len(self.hypotheses) + 1
        mats = check_elements(group, torch.Generator().manual_seed(self.seed * 1009 + k))
        d = self.dim
        eye = torch.eye(d, dtype=torch.float64)
        mats = mats[(mats - eye).flatten(1).abs().amax(1) > 1e-9]  # the identity is the baseline
        c = centre.to(torch.float64).cpu()
        offs = c[None] - mats @ c  # x -> g (x - c) + c
        alpha = self.alpha / (k * (k + 1))
        kk = mats.shape[0]
        h = Hypothesis(index=k, group=group, centre=c, alpha=alpha, proposed_at=self.num_points,
                       matrices=mats.to(self.device), offsets=offs.to(self.device),
                       sequence=ConfidenceSequence(kk, alpha, low=-1.0, high=1.0, device=self.device),
                       state=torch.zeros(kk, dtype=torch.int8), excess=torch.zeros(kk, 2, dtype=torch.float64))
        self.hypotheses.append(h)
        self._event("proposed", h, group.name, by="proposal")


def knn_ratio(queries: torch.Tensor, reference: torch.Tensor, k: int = KNN) -> torch.Tensor:
    """``(M, d) -> (M,)``: each query's nearest reference point's distance over its ``k``-th's.

    On CPU by a k-d tree (scipy), elsewhere by a chunked scan on the tensors' device. A query on
    ``k`` or more copies of one point has ratio 0 (it is there)."""
    k = min(k, reference.shape[0])
    if queries.shape[0] == 0:
        return queries.new_zeros(0)
    if queries.device.type == "cpu":
        from scipy.spatial import cKDTree  # noqa: PLC0415 - scipy.spatial's import is slow; see frame.py

        dist, _ = cKDTree(reference.double().numpy()).query(queries.double().numpy(), k=[1, k])
        dist = torch.from_numpy(dist).to(queries.dtype)
    else:
        chunk = max(1, (1 << 22) // reference.shape[0])
        dist = torch.cat([torch.cdist(queries[i : i + chunk], reference).topk(k, dim=1, largest=False).values[:, [0, -1]]
                          for i in range(0, queries.shape[0], chunk)])
    near, kth = dist[:, 0], dist[:, 1]
    return torch.where(kth > 0, near / kth.clamp_min(torch.finfo(dist.dtype).tiny), torch.zeros_like(near))
