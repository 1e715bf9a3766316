"""The calibrated test: a tolerance and a decision threshold derived from the buffer itself.

The paper fixes a tolerance ``epsilon`` and accepts a candidate when more than ``Delta = 0.5`` of
its transformed test points land within ``epsilon`` of the buffer. Both numbers depend on the
scale, the density and the shape of the buffer (its Sec. IV-B). Here:

1. **Split.** The buffer is split into two halves; each half in turn is the *reference* (what
   "in the buffer" means) and the other the *held-out* test points (two-fold cross-fitting, so
   every point is a test once). The identity is then a real test: a held-out point is not in the
   reference set and matches it only as well as sampling allows. ``split="random"`` splits the
   rows at random (points drawn independently); ``split="blocks"`` cuts the rows into
   ``BLOCKS`` contiguous blocks and gives half of the blocks, chosen at random, to each half. A
   buffer recorded along trajectories needs the latter: at random, a held-out point's neighbours
   on its own trajectory sit in the reference, so the identity looks better than a fresh run of
   the explorer would, and the tolerance comes out too tight (3-9x on short random walks in a
   disc: a true symmetry, which maps held-out points to where *another* run would go, fails).
2. **Density-adaptive scale.** Each reference point ``b`` gets the radius ``s * rho_k(b)``, its
   ``k``-th nearest-neighbour distance times one global factor ``s``, so sparse regions get wide
   balls and dense regions narrow ones. ``s`` is set so that the identity hits a fraction
   ``coverage`` of the held-out points: the tolerance is the one at which the buffer "contains"
   fresh samples of itself. The quantile of each half of the held-out points is evaluated on the
   other half, so the identity's baseline is an honest estimate for fresh points. No radius may
   exceed 3 times the 90th percentile of the k-NN distances: an isolated point must not become a
   catch-all ball for wrongly mapped points.
3. **Decision: three ways.** A true symmetry maps held-out points to points distributed like
   fresh samples (when the density is symmetric; the adaptive scale absorbs smooth asymmetry), so
   its miss rate should match the identity's. Each test ``t`` is paired,
   ``d_t = miss_g(t) - miss_0(t)``; their mean ``e`` is the candidate's *excess miss rate*, ``se``
   its standard error (each test its own cluster for ``split="random"``; the row blocks for
   ``split="blocks"``, whose tests miss together). With the margin
   ``delta = MARGIN * baseline`` (0.06 at the identity's 0.98) a candidate is

   - *accepted* when ``e + z se <= delta``: an equivalence test, the buffer shows the candidate
     is as good as the identity within the margin. A candidate whose true excess exceeds
     ``delta`` is accepted with probability at most ``ALPHA`` (one-sided, ``z = Z_EQ``);
   - *rejected* when ``e - z se > delta``: the buffer shows it is worse; a candidate within the
     margin is rejected with probability at most ``ALPHA``;
   - *undecided* otherwise: the buffer is too small to tell. Weak evidence therefore leaves
     candidates undecided instead of accepting them (the group is built from accepted ones
     only), and the report says how many points would decide them.

   ``se`` is never taken below that of independent misses at the margin (the candidate's at
   ``m0 + delta``, the identity's at ``m0``): a tiny buffer on which a candidate and the identity
   happen to hit alike is not evidence, and under about 140 tests nothing can be accepted (the
   best of thousands of swept angles would otherwise beat a noisy baseline by chance). Below an
   identity hit rate of ``MIN_BASELINE`` (a user's ``epsilon`` finer than the sampling) nothing
   is accepted either. A group is accepted when its generators and every element of its closure
   are (the closure's elements are checked; a continuous group's on 8 turns per coset,
   ``assemble._CHECK_ORDER_BOUNDS``).

   **The support veto.** The same paired excess weighted by the inverse of the buffer's density
   at each test (``w_t ~ rho_k(t)^d``, its k-NN distance to the reference to the power of the
   dimension, clipped like the radii) estimates the excess over the *shape*, each region counting
   by its area rather than by how often the explorer went there. A candidate whose weighted
   excess is significantly above zero (at ``Z_VETO``, per candidate) is not accepted (it loses
   the sparse parts of the shape: a square with 80 % of its points in a central disc otherwise
   accepted ``D13``), and one whose weighted excess is significantly above ``delta`` (at the
   same ``z``) is rejected. The weighted test only vetoes: as the decision itself its interval
   is too wide on exploration buffers, whose rarely visited ends hold a few heavy tests
   (InvertedPendulum's cart far out loses its mirror at 1000 points).

   The decision is expressed on the scale of confidences: ``confidence`` is the hit rate,
   ``lower``/``upper`` are ``confidence -/+ z se`` and ``threshold = baseline - delta``; accepted
   iff ``lower >= threshold``, rejected iff ``upper < threshold`` (a vetoed candidate's bound is
   set just below the threshold). A ``threshold`` given by the user replaces all of this by the
   plain rule ``confidence >= threshold``. The screening threshold (:func:`decision_threshold`)
   only orders the first look at 3-D axes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import torch

from .grid import RadiusGrid
from .membership import knn_distance, scaled_nn_distance

__all__ = ["Calibration", "Judgement", "calibrate", "decision_threshold"]

COVERAGE = 0.98  # the identity's target hit rate on held-out points
RADIUS_QUANTILE, RADIUS_CAP = 0.9, 3.0  # no k-NN radius above 3x the 90th percentile of them
KNN = 8  # neighbours for the local scale
BLOCKS = 64  # contiguous row blocks of split="blocks" (~ one episode each on a 1000-point buffer)
SPLITS = ("random", "blocks")
Z = 4.5  # one-sided z of the screening threshold (decision_threshold): a cheap first look only
# The margin, relative to the identity's hit rate: a symmetry's image may lose up to this share of
# the hits fresh points get (3 x the identity's own 2 % miss rate: 0.06 of a 0.98 baseline, a miss
# rate up to 4x the identity's). Relative, so that a fixed ``epsilon`` at which the identity hits
# little leaves a margin that small too, not one that every candidate meets.
MARGIN = 3.0 * (1 - COVERAGE) / COVERAGE
ALPHA = 1e-3  # error rate of each side of the three-way decision, per decision
# Below this identity hit rate the tolerance is finer than the buffer's sampling (a user's epsilon):
# hits are rare events, the best of thousands of candidates beats the identity by chance, and
# "as good as the identity" means nothing. Nothing is accepted then.
MIN_BASELINE = 0.5
POWER = 0.9  # the power at which tests_needed says a symmetry would be accepted
Z_EQ = 3.090232306167813  # the standard normal's 1 - ALPHA quantile (one candidate)
# The support veto's z: per candidate, not family-wise. It can only take an acceptance away, so
# its errors cannot add a false symmetry; a true one loses its acceptance with probability ALPHA.
Z_VETO = Z_EQ


@dataclass
class Fold:
    reference: torch.Tensor  # (Nr, d)
    tests: torch.Tensor  # (T, d)
    radius: torch.Tensor  # (Nr,) per-reference-point tolerance
    blocks: torch.Tensor | None = None  # (T,) block of each test (split="blocks"), CPU
    _index: RadiusGrid | None = field(default=None, repr=False, compare=False)

    def within(self, queries: torch.Tensor) -> torch.Tensor:
        """``(..., d) -> (...)`` bool: within its radius of some reference point (index built once)."""
        if self._index is None:
            self._index = RadiusGrid(self.reference, self.radius)
        return self._index.hits(queries)


@dataclass
class Judgement:
    """The three-way decision on ``K`` candidates (``(K,)`` tensors, float64, CPU).

    ``confidence`` is the weighted hit rate, ``lower``/``upper`` its bounds at ``z`` standard
    errors; ``accepted`` iff ``lower >= threshold``, ``rejected`` iff ``upper < threshold``.
    """

    confidence: torch.Tensor
    lower: torch.Tensor
    upper: torch.Tensor
    threshold: float

    @property
    def accepted(self) -> torch.Tensor:
        return self.lower >= self.threshold

    @property
    def rejected(self) -> torch.Tensor:
        return self.upper < self.threshold

    @property
    def undecided(self) -> torch.Tensor:
        return ~(self.accepted | self.rejected)


@dataclass
class Calibration:
    folds: list[Fold]
    scale: float  # s: radius = s * knn distance
    baseline: float  # the identity's confidence (hit rate) on the held-out tests
    threshold: float  # accept iff a candidate's lower bound >= threshold (baseline - margin)
    split: str = "random"  # how the halves were drawn (a small buffer is always split at random)
    deff: float = 1.0  # design effect: the identity's block-clustered miss variance / binomial
    miss0: torch.Tensor | None = None  # (T,) float64 0/1: the identity's miss on each test (cross-fitted)
    weights: torch.Tensor | None = None  # (T,) float64, mean 1: inverse density at each test (support test)
    clusters: torch.Tensor | None = None  # (T,) long: what misses together (the row block, or the test)
    margin: float = MARGIN * COVERAGE  # delta: the excess miss rate a symmetry may have (MARGIN * baseline)
    z: float = Z_EQ  # 0 for a user's fixed threshold (no interval)
    support_baseline: float = 1.0  # the identity's hit rate weighted by the inverse density

    @property
    def num_tests(self) -> int:
        return sum(f.tests.shape[0] for f in self.folds)

    @property
    def median_radius(self) -> float:
        return float(torch.cat([f.radius for f in self.folds]).median())

    @property
    def effective_tests(self) -> float:
        """``(sum w)^2 / sum w^2``: how many plain tests the support-weighted ones are worth."""
        w = self.weights
        return float(w.sum() ** 2 / w.pow(2).sum())

    def hits(self, matrices: torch.Tensor, offsets: torch.Tensor | None = None) -> torch.Tensor:
        """``(K, d, d)`` matrices -> ``(T, K)`` bool: each test's image within the tolerance.

        ``offsets`` (``(K, d)``): the affine maps ``x -> g x + t`` instead (an element about
        another centre ``c``: ``t = (I - g) c``)."""
        hits = []
        for f in self.folds:
            moved = torch.einsum("kij,tj->kti", matrices.to(f.tests.dtype), f.tests)
            if offsets is not None:
                moved = moved + offsets.to(moved)[:, None, :]
            hits.append(f.within(moved))
        return torch.cat(hits, dim=1).T

    def judge_hits(self, hits: torch.Tensor) -> Judgement:
        """The decision from ``(T, K)`` bool hits (tests in fold order).

        The equivalence test on the plain hit rates decides; the support-weighted excess can only
        take an acceptance away (significantly above zero: the candidate loses the sparse parts
        of the shape) or add a rejection (significantly above the margin). A candidate so
        stopped gets a lower bound just below the threshold, so that every consumer of the bounds
        sees the same decision.
        """
        # (T, K) once for both intervals; float32 counts and sums are exact to far below 1 / T
        h = hits.to(self.miss0.device).float()
        conf, lower, upper = self._interval(h, torch.ones_like(self.miss0), self.baseline, self.margin)
        if self.z == 0:
            return Judgement(conf.cpu(), conf.cpu(), conf.cpu(), self.threshold)
        conf_w, _, hi_w = self._interval(h, self.weights, self.support_baseline, self.margin)
        below = self.threshold - 1e-12
        if self.baseline < MIN_BASELINE:
            lower = torch.clamp_max(lower, below)
        se_w = (hi_w - conf_w) / self.z
        veto = (self.support_baseline - conf_w - Z_VETO * se_w) > 0  # support excess significantly > 0
        refute = (self.support_baseline - hi_w) > self.margin  # support excess - z se > delta
        lower = torch.where(veto, torch.clamp_max(lower, below), lower)
        upper = torch.where(refute, torch.clamp_max(upper, below), upper)
        return Judgement(conf.cpu(), lower.cpu(), upper.cpu(), self.threshold)

    def _interval(self, h, w, baseline: float, margin: float):
        """Hit rate weighted by ``w`` and its bounds at ``z`` standard errors, ``(K,)`` each.

        ``h``: ``(T, K)`` hits as floats. The paired differences are
        ``d_t = miss_g(t) - miss_0(t) = (1 - h_t) - m_t``; every sum over tests is a product of
        ``h`` with a vector (the sweep judges thousands of angles at once: no ``(T, K)``
        temporary beyond ``h``). The cluster-robust variance of the weighted mean ``e`` is
        ``G / (G - 1) sum_c (sum_{t in c} w_t (d_t - e))^2 / W^2``; with every test its own
        cluster, ``sum_t w_t^2 (d_t - e)^2`` expands in ``sum w^2 d^2``, ``sum w^2 d`` and
        ``sum w^2`` (``d^2 = |d| = (1 - m) - h (1 - 2 m)`` for 0/1 values). The standard error
        is never below that of independent misses at the margin: the candidate's at rate
        ``m0 + margin`` against the identity's at ``m0``.
        """
        m, w = self.miss0.to(h.dtype), w.to(h.dtype)
        total = float(w.sum())
        conf = ((w @ h) / total).double()  # (K,)
        excess = baseline - conf  # (K,) = sum w d / sum w
        if self.split_clusters is None:  # each test its own cluster
            g = h.shape[0]
            w2 = w * w
            s_d = float(w2 @ (1 - m)) - (w2 @ h).double()  # sum w^2 d
            s_dd = float(w2 @ (1 - m)) - ((w2 * (1 - 2 * m)) @ h).double()  # sum w^2 d^2
            ss = (s_dd - 2 * excess * s_d + excess.pow(2) * float(w2.sum())).clamp_min(0)
        else:  # per block: A_c = sum_{t in c} w_t d_t, B_c = sum_{t in c} w_t
            agg = self.split_clusters.to(h.dtype) * w[None]  # (G, T)
            a = ((agg @ (1 - m))[:, None] - agg @ h).double()  # (G, K)
            b = agg.sum(1, keepdim=True).double()  # (G, 1)
            g = agg.shape[0]
            ss = (a - b * excess[None]).pow(2).sum(0)
        var = g / max(g - 1, 1) * ss / total**2
        ess = total**2 / float(w.pow(2).sum())
        m0 = min(max(1.0 - baseline, 0.0), 1.0)
        m1 = min(m0 + margin, 1.0)
        floor = (m1 * (1 - m1) + m0 * (1 - m0)) * max(self.deff, 1.0) / ess
        se = var.clamp_min(floor).sqrt()
        return conf, conf - self.z * se, conf + self.z * se

    @property
    def split_clusters(self) -> torch.Tensor | None:
        """``(G, T)`` float64 membership of each test in its block, ``None`` when every test is its
        own cluster (a random split). Built once."""
        if not hasattr(self, "_membership"):
            c = self.clusters
            if c is None or int(torch.unique(c).numel()) == c.numel():
                self._membership = None
            else:
                ids, inv = torch.unique(c, return_inverse=True)
                mem = torch.zeros(ids.numel(), c.numel(), dtype=torch.float64, device=c.device)
                mem[inv, torch.arange(c.numel(), device=c.device)] = 1.0
                self._membership = mem
        return self._membership

    def judge(self, matrices: torch.Tensor, offsets: torch.Tensor | None = None) -> Judgement:
        """The three-way decision on ``(K, d, d)`` matrices (``offsets``: as :meth:`hits`)."""
        return self.judge_hits(self.hits(matrices, offsets))

    def confidence(self, matrices: torch.Tensor) -> torch.Tensor:
        """Hit rate of ``(K, d, d)`` matrices on the held-out tests, ``(K,)`` (CPU)."""
        return self.judge(matrices).confidence

    def tests_needed(self, judgement: Judgement, power: float = POWER) -> torch.Tensor:
        """``(K,)`` tests at which an undecided candidate, were it a symmetry (excess 0), would be
        accepted with probability ``power`` (0 for a decided one).

        The standard error shrinks as one over the root of the tests: acceptance needs
        ``(z + z_power) se' <= delta``, so ``T' = T ((z + z_power) se / delta)^2`` with ``se`` this
        buffer's. It does not use the candidate's own estimate, which on a small buffer is mostly
        noise (a true symmetry's is zero on average).
        """
        se = (judgement.upper - judgement.lower) / (2 * max(self.z, 1e-12))
        z_power = float(torch.special.ndtri(torch.tensor(power, dtype=torch.float64)))
        need = self.num_tests * ((self.z + z_power) * se / self.margin).pow(2)
        return torch.where(judgement.undecided, need.ceil(), torch.zeros_like(need))

    def with_fixed_radius(self, epsilon: float) -> "Calibration":
        folds = [Fold(f.reference, f.tests, torch.full_like(f.radius, epsilon), f.blocks) for f in self.folds]
        miss = torch.cat([scaled_nn_distance(f.tests, f.reference, epsilon) for f in folds]) > 1
        miss0 = miss.double().to(self.miss0.device)
        return _calibration(folds, 1.0, self.split, _design_effect(miss.cpu(), self.folds), miss0, self.weights,
                            self.clusters)

    def with_fixed_threshold(self, threshold: float) -> "Calibration":
        """The plain rule ``confidence >= threshold`` (a user's threshold): no interval, no veto."""
        return dataclasses.replace(self, threshold=threshold, z=0.0)


def _calibration(folds, scale, split, deff, miss0, weights, clusters) -> Calibration:
    """A :class:`Calibration` whose baselines, margin and threshold follow from the identity's misses."""
    baseline = 1.0 - float(miss0.mean())
    margin = MARGIN * baseline
    support = 1.0 - float(weights @ miss0) / float(weights.sum())
    return Calibration(folds, scale, baseline, baseline - margin, split, deff, miss0, weights, clusters, margin,
                       Z_EQ, support)


def decision_threshold(baseline: float, num_tests: int, z: float = Z, deff: float = 1.0) -> float:
    """Accept iff confidence >= this: ``1 - (m0 + max(m0 / 2, z * sigma))``.

    ``sigma`` is the standard error of the difference of two miss rates, the candidate's and the
    identity's baseline, each measured on ``num_tests`` points: binomial, times ``sqrt(deff)``
    for tests drawn in correlated blocks.
    """
    m0 = max(1.0 - baseline, 0.5 / num_tests)
    sigma = math.sqrt(2 * m0 * (1 - m0) * max(deff, 1.0) / num_tests)
    return 1.0 - (m0 + max(0.5 * m0, z * sigma))


def _design_effect(miss: torch.Tensor, folds: list[Fold]) -> float:
    """Block-clustered variance of the mean of ``miss`` (bool, the tests of ``folds`` in order)
    over its binomial variance; 1 without blocks.

    The cluster-robust estimate ``G/(G-1) sum_b (sum_{t in b} (x_t - mean))^2 / T^2`` over the
    ``G`` blocks that hold tests. Under 8 such blocks, or with no miss at all, there is nothing
    to estimate and the tests are taken as independent.
    """
    if any(f.blocks is None for f in folds):
        return 1.0
    blocks = torch.cat([f.blocks for f in folds])
    x = miss.double()
    t, m = x.numel(), float(x.mean())
    if m <= 0 or m >= 1:
        return 1.0
    sums = torch.bincount(blocks, weights=x - m)
    g = int((torch.bincount(blocks) > 0).sum())
    if g < 8:
        return 1.0
    clustered = g / (g - 1) * float(sums.pow(2).sum()) / t**2
    return max(1.0, clustered / (m * (1 - m) / t))


def _halves(points: torch.Tensor, split: str, generator: torch.Generator):
    """The two halves, each in random row order, the block of each of their rows (CPU; ``None``
    for a random split) and the split used (``"random"`` under 128 rows)."""
    n = points.shape[0]
    if split == "random" or n < 2 * BLOCKS:
        perm = torch.randperm(n, generator=generator).to(points.device)
        return [points[perm[: n // 2]], points[perm[n // 2 :]]], [None, None], "random"
    block = torch.arange(n) * BLOCKS // n  # (n,) block of each row, in row order
    first = torch.zeros(BLOCKS, dtype=torch.bool)
    first[torch.randperm(BLOCKS, generator=generator)[: BLOCKS // 2]] = True
    side = first[block]
    halves, labels = [], []
    for rows in (side.nonzero().flatten(), (~side).nonzero().flatten()):
        # each half in random row order, so that taking its first rows as tests is a random draw
        rows = rows[torch.randperm(rows.numel(), generator=generator)]
        halves.append(points[rows.to(points.device)])
        labels.append(block[rows])
    return halves, labels, "blocks"


def calibrate(points: torch.Tensor, *, num_tests: int | None, generator: torch.Generator,
              split: str = "random", max_reference: int = 8192, max_tests: int = 2048) -> Calibration:
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    n = points.shape[0]
    halves, labels, split = _halves(points, split, generator)
    total = min(n, num_tests if num_tests is not None else max_tests)
    if split == "random":
        per_fold = [total // 2 + (total % 2), total // 2]
    else:  # fold 0 draws its tests from halves[1]: in proportion, as the block halves differ a little
        first = min(halves[1].shape[0], max(total - halves[0].shape[0], round(total * halves[1].shape[0] / n)))
        per_fold = [first, total - first]
    raw, test_blocks = [], []
    for i, (ref, pool, pool_blocks) in enumerate([(halves[0], halves[1], labels[1]),
                                                  (halves[1], halves[0], labels[0])]):
        ref = ref[:max_reference]
        tests = pool[: per_fold[i]]
        test_blocks.append(None if pool_blocks is None else pool_blocks[: per_fold[i]])
        rho = knn_distance(ref, KNN)
        positive = rho[rho > 0]
        floor = float(positive.median()) * 1e-3 if positive.numel() else 1e-12
        rho = rho.clamp_min(max(floor, 1e-12))
        # An isolated point's k-NN distance can be a large fraction of the buffer: its ball would
        # then "contain" whatever a wrong candidate maps near it (InvertedPendulum's band, seed
        # 0: a few cart positions far out made 20 degree rotations pass with 99 % confidence).
        lo, hi = max(floor, 1e-12), float(torch.quantile(rho.double(), RADIUS_QUANTILE)) * RADIUS_CAP
        rho = rho.clamp_max(hi)
        # each test's own k-NN distance to the reference (it is not in it): the inverse density
        # there, to the power of the dimension, is the test's weight in the decision
        own = _knn_to(tests, ref, KNN).double().clamp(lo, max(hi, lo))
        raw.append((ref, tests, rho, scaled_nn_distance(tests, ref, rho), own.pow(points.shape[1])))
    # A quantile taken on the very points it is then evaluated on would flatter the identity. So
    # the held-out points are split in two, each half's quantile is evaluated on the other half
    # (two honest estimates of the coverage of fresh points), and the scale is their mean.
    q = torch.cat([r[3] for r in raw]).double()
    even, odd = q[::2], q[1::2]
    if odd.numel() == 0:
        odd = even
    s_even = float(torch.quantile(even, COVERAGE))
    s_odd = float(torch.quantile(odd, COVERAGE))
    scale = max(0.5 * (s_even + s_odd), 1e-9)
    # the identity's misses, each test judged by the quantile of the other parity: their weighted
    # rate is the baseline, their clustering over blocks the design effect
    miss_even, miss_odd = even > s_odd, odd > s_even
    miss = torch.empty(q.numel(), dtype=torch.bool, device=q.device)
    miss[::2], miss[1::2] = miss_even, miss_odd[: q.numel() // 2]
    folds = [Fold(ref, tests, rho * scale, blk) for (ref, tests, rho, *_), blk in zip(raw, test_blocks)]
    deff = _design_effect(miss.cpu(), folds)
    weights = torch.cat([r[4] for r in raw])
    weights = weights / weights.mean()
    if split == "blocks":
        clusters = torch.cat(test_blocks).to(weights.device)
    else:
        clusters = torch.arange(weights.numel(), device=weights.device)
    return _calibration(folds, scale, split, deff, miss.double().to(weights.device), weights, clusters)


def _knn_to(queries: torch.Tensor, reference: torch.Tensor, k: int) -> torch.Tensor:
    """Distance from each query to its ``k``-th nearest reference point, ``(M,)``."""
    k = min(k, reference.shape[0])
    chunk = max(1, (1 << 22) // max(1, reference.shape[0]))
    return torch.cat([torch.cdist(queries[i : i + chunk], reference).topk(k, dim=1, largest=False).values[:, -1]
                      for i in range(0, queries.shape[0], chunk)]) if queries.shape[0] else queries.new_zeros(0)
