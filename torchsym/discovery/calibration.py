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
3. **Decision.** A true symmetry maps held-out points to points distributed like fresh samples
   (when the density is symmetric; the adaptive scale absorbs smooth asymmetry), so its miss rate
   ``m_g`` should match the identity's ``m_0 = 1 - coverage``. A candidate is accepted when
   ``m_g <= m_0 + max(m_0 / 2, z * sigma)``, with ``sigma`` the standard error of the difference
   of two miss rates on ``T`` tests: the miss rate must be neither significantly nor
   substantially (more than 1.5 times) worse than the identity's. For independent tests
   (``split="random"``) ``sigma`` is binomial. With ``split="blocks"`` the tests of one block come
   from a few trajectories and miss together (a walk into a region no other walk reached misses
   with all its points), so the binomial error is too narrow (1.4-2.5x on FetchPush exploration
   buffers). There ``sigma`` is the cluster-robust (block) standard error of the identity's miss
   rate, times sqrt 2: under the null hypothesis a symmetry maps a held-out block to where a fresh
   block would lie, so the candidate's miss rate has the identity's sampling variance, and the
   difference of the two at most twice that (they are positively correlated). The ratio of the
   two variances is the design effect ``deff`` (never below 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from .grid import RadiusGrid
from .membership import knn_distance, scaled_nn_distance

__all__ = ["Calibration", "calibrate", "decision_threshold"]

COVERAGE = 0.98  # the identity's target hit rate on held-out points
RADIUS_QUANTILE, RADIUS_CAP = 0.9, 3.0  # no k-NN radius above 3x the 90th percentile of them
KNN = 8  # neighbours for the local scale
BLOCKS = 64  # contiguous row blocks of split="blocks" (~ one episode each on a 1000-point buffer)
SPLITS = ("random", "blocks")
Z = 4.5  # one-sided z: many candidates (and every closure element) are tested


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
class Calibration:
    folds: list[Fold]
    scale: float  # s: radius = s * knn distance
    baseline: float  # the identity's confidence on the held-out tests
    threshold: float  # accept iff confidence >= threshold
    split: str = "random"  # how the halves were drawn (a small buffer is always split at random)
    deff: float = 1.0  # design effect: the identity's block-clustered miss variance / binomial

    @property
    def num_tests(self) -> int:
        return sum(f.tests.shape[0] for f in self.folds)

    @property
    def median_radius(self) -> float:
        return float(torch.cat([f.radius for f in self.folds]).median())

    def confidence(self, matrices: torch.Tensor) -> torch.Tensor:
        """Hard calibrated confidence of ``(K, d, d)`` matrices, ``(K,)``."""
        hits = []
        for f in self.folds:
            moved = torch.einsum("kij,tj->kti", matrices.to(f.tests.dtype), f.tests)
            hits.append(f.within(moved))
        return torch.cat(hits, dim=1).float().mean(dim=1)

    def with_fixed_radius(self, epsilon: float) -> "Calibration":
        folds = [Fold(f.reference, f.tests, torch.full_like(f.radius, epsilon), f.blocks) for f in self.folds]
        miss = torch.cat([scaled_nn_distance(f.tests, f.reference, epsilon) for f in folds]).cpu() > 1
        base = 1.0 - float(miss.double().mean())
        deff = _design_effect(miss, self.folds)
        return Calibration(folds, 1.0, base, decision_threshold(base, miss.numel(), deff=deff), self.split, deff)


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
        rho = rho.clamp_max(float(torch.quantile(rho.double(), RADIUS_QUANTILE)) * RADIUS_CAP)
        raw.append((ref, tests, rho, scaled_nn_distance(tests, ref, rho)))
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
    # the identity's misses, each test judged by the quantile of the other parity: their rate is
    # the baseline, their clustering over blocks the design effect
    miss_even, miss_odd = even > s_odd, odd > s_even
    baseline = 1.0 - 0.5 * (float(miss_odd.double().mean()) + float(miss_even.double().mean()))
    miss = torch.empty(q.numel(), dtype=torch.bool, device=q.device)
    miss[::2], miss[1::2] = miss_even, miss_odd[: q.numel() // 2]
    folds = [Fold(ref, tests, rho * scale, blk) for (ref, tests, rho, _), blk in zip(raw, test_blocks)]
    deff = _design_effect(miss.cpu(), folds)
    return Calibration(folds, scale, baseline, decision_threshold(baseline, q.numel(), deff=deff), split, deff)
