"""``discover(points)``: the paper's test (``method="paper"``) and the calibrated default."""

from __future__ import annotations

import math
import warnings

import torch

from .._checks import as_points, check_int, check_positive, check_unit_interval, resolve_device
from .calibrated import calibrated_discover
from .calibration import SPLITS
from .candidates import ANGLE_INCREMENT
from .centre import centre_params, check_centre, locate_centre, taken_about
from .paper import paper_discover
from .report import InconclusiveWarning, SymmetryReport
from .scoring import point_sample
from .working import MAX_POINTS

__all__ = ["discover"]

METHODS = ("calibrated", "paper")
SOURCES = ("explore", "kinematics")
BACKENDS = ("local", "ray")  # where an env's exploration (discover) or a sweep's jobs (discover_envs) run
_DEFAULT = object()  # centre: "auto" in calibrated mode, the origin in paper mode


def _validate(method, epsilon, threshold, num_tests, angle_increment, seed):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    epsilon = check_positive(epsilon, "epsilon")
    threshold = check_unit_interval(threshold, "threshold")
    num_tests = check_int(num_tests, "num_tests", minimum=1)
    inc = check_positive(angle_increment, "angle_increment", allow_none=False)
    if inc >= 2 * math.pi:
        raise ValueError(f"angle_increment must be < 2*pi, got {angle_increment!r}")
    seed = check_int(seed, "seed", minimum=0, allow_none=False)
    if seed >= 2**63:
        raise ValueError(f"seed must be < 2**63, got {seed!r}")
    return epsilon, threshold, num_tests, inc, seed


def discover(points, *, method: str = "calibrated", epsilon: float | None = None,
             threshold: float | None = None, num_tests: int | None = None,
             angle_increment: float = ANGLE_INCREMENT, seed: int = 0, device=None, buffer_size: int | None = None,
             source: str = "explore", progress: bool = True, split: str | None = None,
             centre=_DEFAULT, online: bool = False, backend: str = "local", num_workers: int = 2,
             address: str | None = None, max_points=_DEFAULT):
    """Find the rotations and reflections (about the buffer's centre) that map a point buffer into itself.

    Args:
        points: ``(N, d)`` tensor or array, ``d`` = 2 or 3: the buffer (e.g. end-effector
            positions an agent visited). The transformations fix ``centre`` (estimated from the
            buffer by default). Or a gymnasium env id with a registered
            end-effector abstraction (``"Reacher-v5"``, ``"InvertedPendulum-v5"``,
            ``"FetchPush-v4"``, or one of yours: :func:`torchsym.envs.register_effector`): the
            buffer is then collected by the paper's exploration actor.
        method: ``"calibrated"`` (default, no parameter to tune) or ``"paper"`` (the paper's
            algorithm exactly: rotations at multiples of ``angle_increment`` about each
            coordinate axis and reflections over each coordinate axis/plane; confidence = the
            fraction of ``num_tests`` random buffer points whose image lies within ``epsilon``
            of a buffer point; accepted iff confidence > ``threshold``).
        epsilon: paper mode tolerance (default 0.1). In calibrated mode, if given, replaces the
            density-adaptive radius by this fixed one.
        threshold: paper mode Delta (default 0.5). In calibrated mode, if given, replaces the
            derived decision threshold.
        num_tests: test points per candidate (paper default 100; calibrated default: up to 2048
            held-out points).
        angle_increment: grid step in radians (the calibrated mode refines it further where the
            buffer's resolution asks for it).
        seed: seed of every random draw: the same seed gives the same report.
        device: where to compute (default: the tensor's own device, else CPU).
        buffer_size: with an env id, the number of buffer points to collect (default 1000).
        source: with an env id, ``"explore"`` (the exploration actor) or ``"kinematics"``
            (joint configurations sampled within their limits, end effector by batched forward
            kinematics from the env's MJCF: a noise-free buffer of the reachable workspace).
        progress: with an env id, show a progress bar while collecting.
        backend, num_workers, address: with an env id explored (``source="explore"``):
            ``backend="ray"`` collects the buffer with ``num_workers`` Ray actors, on a local
            runtime or the cluster at ``address`` (:func:`torchsym.envs.collect`).
        split: how the calibrated mode splits the buffer into reference and held-out halves:
            ``"random"`` (points drawn independently) or ``"blocks"`` (64 contiguous blocks of
            rows, half of them to each side: for a buffer in trajectory order, whose
            neighbouring rows are correlated). Default: ``"blocks"`` for an env id with
            ``source="explore"`` (the buffer keeps the exploration's stream order), else
            ``"random"``. Buffers of fewer than 128 rows are always split at random (the report's
            ``params["split"]`` says which was used). Not for ``method="paper"``.
        centre: the point the symmetries are about. ``"auto"`` (the calibrated default): the
            centroid of the buffer's convex hull, which every symmetry of the support fixes
            whatever the density; the origin is kept exactly when it lies within that
            estimate's error (:mod:`torchsym.discovery.centre`). ``None``: the origin (the paper
            mode's default, its test). A point (``d`` numbers): about that point. The report's
            :attr:`~SymmetryReport.centre` says where the elements are about, with its
            standard error in ``params["centre"]``; the group's matrices stay linear (element
            ``g`` maps ``x`` to ``g (x - c) + c``).
        online: discover while the points arrive (:class:`~torchsym.discovery.online.
            OnlineDiscovery`, an anytime-valid sequential test) and stop as soon as the group is
            decided: with an env id, the exploration stops there (``buffer_size`` is then the
            cap, default 20 000 points; :func:`torchsym.discovery.explore_online`); with a buffer,
            its rows are the stream, in batches of 500. Calibrated mode only.
        max_points: the calibrated test runs on the buffer's distinct rows, at most this many
            (default 100 000): past it, a uniform random subset of them, seeded by ``seed`` and
            kept in buffer order (:mod:`torchsym.discovery.working`; the report's
            ``params["working_points"]`` says how many). ``None``: all of them. The paper mode
            always uses the whole buffer (its test).

    Returns:
        A :class:`SymmetryReport`; ``report.group`` is the exact group found. With
        ``online=True``, an :class:`~torchsym.discovery.online.OnlineReport` (its ``group`` the
        confirmed group, ``decided_at`` the points it took).

    The calibrated decision is three-way (:mod:`torchsym.discovery.calibration`): a candidate is
    accepted only when the buffer shows it is as good as the identity within a margin, rejected
    when it shows it is worse, undecided otherwise; the group is built from accepted candidates
    only. A candidate that is not a symmetry (its image misses the buffer more than the margin
    more often than fresh points do) is accepted with probability at most 0.001 over all the
    candidates of a call. When something is left undecided, ``report.conclusive`` is ``False``,
    ``report.undecided`` lists it with the points that would decide it, and an
    :class:`InconclusiveWarning` is issued: the group is then what the buffer shows, possibly a
    subgroup of the symmetry.
    """
    epsilon, threshold, num_tests, inc, seed = _validate(method, epsilon, threshold, num_tests, angle_increment, seed)
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True or False, got {progress!r}")
    if not isinstance(points, str) and source != "explore":
        raise ValueError("source applies to an env id, not to a given point buffer")
    if split is not None and split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS} or None, got {split!r}")
    if split is not None and method == "paper":
        raise ValueError("split applies to method='calibrated' (the paper's test has no held-out half)")
    if max_points is _DEFAULT:
        max_points = MAX_POINTS
    else:
        max_points = check_int(max_points, "max_points", minimum=4)
        if method == "paper" or online:
            raise ValueError("max_points applies to method='calibrated' with online=False (the paper's test and "
                             "the online one use every point)")
    if not isinstance(online, bool):
        raise TypeError(f"online must be True or False, got {online!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "ray" and not (isinstance(points, str) and source == "explore" and not online):
        raise ValueError("backend='ray' explores an env id in parallel: it needs an env id, "
                         "source='explore' and online=False")
    if online:
        return _online(points, method, epsilon, threshold, num_tests, source, seed, device, buffer_size, progress,
                       split, centre)
    if split is None:
        split = "blocks" if isinstance(points, str) and source == "explore" else "random"
    dev = resolve_device(device, points.device if isinstance(points, torch.Tensor) else None)
    if isinstance(points, str):
        points = _collect(points, buffer_size, source, seed, progress, backend, num_workers, address)
    elif buffer_size is not None:
        raise ValueError("buffer_size applies to an env id, not to a given point buffer")
    pts = as_points(points, device=dev)
    centre = check_centre(("auto" if method == "calibrated" else None) if centre is _DEFAULT else centre, pts.shape[1])
    gen = torch.Generator().manual_seed(seed)  # every random draw goes through it
    if method == "paper":
        return _paper(pts, epsilon, threshold, num_tests, inc, gen, seed, centre)
    report = calibrated_discover(pts, epsilon, threshold, num_tests, inc, gen, seed, split, centre, max_points)
    if not report.conclusive:
        warnings.warn(report.warning, InconclusiveWarning, stacklevel=2)
    return report


def _online(points, method, epsilon, threshold, num_tests, source, seed, device, buffer_size, progress, split,
            centre):
    """``discover(..., online=True)``: an env explored until decided, or a buffer replayed as a stream."""
    given = [name for name, v in (("epsilon", epsilon), ("threshold", threshold), ("num_tests", num_tests)) if v is not None]
    if method != "calibrated" or given:
        raise ValueError("online=True runs the calibrated sequential test: it takes no method='paper', "
                         f"epsilon, threshold or num_tests (got method={method!r}{', ' if given else ''}{', '.join(given)})")
    if source != "explore":
        raise ValueError(f"online=True explores the env as it goes: source must be 'explore', got {source!r}")
    from .online import OnlineDiscovery  # noqa: PLC0415 - online imports this module

    if isinstance(points, str):
        if split is not None or centre is not _DEFAULT:
            raise ValueError("online=True with an env id splits in blocks about centre='auto'; pass a tracker to "
                             "torchsym.discovery.explore_online for other settings")
        try:
            from .streams import explore_online  # noqa: PLC0415
        except ImportError as exc:
            raise ImportError("discover(env_id) needs the environments: pip install 'torchsym[envs]'") from exc
        cap = 20_000 if buffer_size is None else check_int(buffer_size, "buffer_size", minimum=4)
        return explore_online(points, max_points=cap, seed=seed, progress=progress)
    if buffer_size is not None:
        raise ValueError("buffer_size applies to an env id, not to a given point buffer")
    pts = as_points(points, device=resolve_device(device, points.device if isinstance(points, torch.Tensor) else None))
    tracker = OnlineDiscovery(pts.shape[1], seed=seed, split=split or "random",
                              centre="auto" if centre is _DEFAULT else centre, device=pts.device)
    for batch in pts.split(_ONLINE_BATCH):
        tracker.update(batch)
        if tracker.decided:
            break
    return tracker.report()


_ONLINE_BATCH = 500  # rows per update when a buffer is replayed as a stream


def _paper(pts, epsilon, threshold, num_tests, inc, gen, seed, centre) -> SymmetryReport:
    """The paper's test about the origin, or about a given / estimated centre (opt-in)."""
    fit, origin = locate_centre(pts, centre, seed, "random")
    report = paper_discover(taken_about(pts, origin), epsilon, threshold, num_tests, inc, gen, seed)
    if origin is not None:  # the figures show the buffer as given
        report.points = point_sample(pts, torch.Generator().manual_seed(seed))
    report.params["centre"] = centre_params(centre, fit, origin, report.group)
    return report


def _collect(env_id: str, buffer_size, source: str, seed: int, progress: bool, backend: str = "local",
             num_workers: int = 2, address: str | None = None):
    buffer_size = check_int(buffer_size, "buffer_size", minimum=4)
    try:
        from ..envs import collect, sample_kinematics
    except ImportError as exc:
        raise ImportError("discover(env_id) needs the environments: pip install 'torchsym[envs]'") from exc
    n = 1000 if buffer_size is None else buffer_size
    if source == "kinematics":
        return sample_kinematics(env_id, n, seed=seed)
    if backend == "ray":
        return collect(env_id, n, seed=seed, progress=progress, backend="ray", num_workers=num_workers,
                       address=address)
    return collect(env_id, n, seed=seed, progress=progress)
