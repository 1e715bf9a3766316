"""Closure of matrices under products, and the checks that a set of matrices is a group.

Elements closer than :data:`MERGE_TOL` (max-abs) are one element. :func:`close` is the whole of
:meth:`Group.from_matrices <torchsym.groups.Group.from_matrices>` after validation: snap, close,
and retry without the axis snapping when it broke exactness.
"""

from __future__ import annotations

import torch

from torchsym.groups.matrices import DTYPE, clean
from torchsym.groups.snapping import snap_angle, snap_matrix
from torchsym.transforms import describe_matrix

MERGE_TOL = 1e-6  # two elements closer than this (Frobenius) are the same element
EXACT_TOL = 1e-10  # a closure whose products match its elements this well is exact


def match(queries: torch.Tensor, elements: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Nearest element for each query: ``(index (Q,), max-abs distance (Q,))``."""
    q = queries.reshape(queries.shape[0], -1)
    e = elements.reshape(elements.shape[0], -1)
    e_sq = (e * e).sum(1)
    idx = torch.empty(q.shape[0], dtype=torch.long)
    step = max(1, 4_000_000 // max(1, e.shape[0]))
    for s in range(0, q.shape[0], step):
        qs = q[s : s + step]
        d2 = (qs * qs).sum(1, keepdim=True) + e_sq[None] - 2 * qs @ e.T
        idx[s : s + step] = torch.argmin(d2, dim=1)
    dist = (
        (queries - elements[idx]).abs().amax((1, 2)) if q.shape[0] else torch.zeros(0, dtype=DTYPE)
    )
    return idx, dist


def new_elements(cand: torch.Tensor, known: torch.Tensor) -> torch.Tensor:
    """The candidates not within MERGE_TOL of ``known`` nor of an earlier candidate."""
    if cand.shape[0] == 0:
        return cand
    _, dist = match(cand, known)
    cand = cand[dist > MERGE_TOL]
    if cand.shape[0] <= 1:
        return cand
    flat = cand.reshape(cand.shape[0], -1)
    close = torch.cdist(flat, flat) <= MERGE_TOL
    earlier = torch.tril(close, diagonal=-1).any(1)
    return cand[~earlier]


def generate(gens: torch.Tensor, dim: int, max_size: int) -> tuple[torch.Tensor, bool]:
    """Closure of ``gens`` under products (identity first, then the generators in order).

    Returns ``(elements, complete)``; ``complete`` is False when more than ``max_size``
    elements were found (the partial closure is returned).
    """
    elements = torch.eye(dim, dtype=DTYPE)[None]
    frontier = new_elements(gens, elements)
    gens = torch.cat([elements, frontier]) if frontier.shape[0] else elements
    chunk = 2048
    while frontier.shape[0]:
        elements = torch.cat([elements, frontier])
        if elements.shape[0] > max_size:
            return elements, False
        products = (frontier[:, None] @ gens[None]).reshape(-1, dim, dim)
        fresh = []
        for s in range(0, products.shape[0], chunk):
            known = torch.cat([elements, *fresh]) if fresh else elements
            new = new_elements(products[s : s + chunk], known)
            if new.shape[0]:
                fresh.append(new)
            if elements.shape[0] + sum(f.shape[0] for f in fresh) > max_size:
                return torch.cat([elements, *fresh]), False
        frontier = torch.cat(fresh) if fresh else products[:0]
    return elements, True


def _keys(mats: torch.Tensor) -> list[bytes]:
    """Hashable keys of group elements: entries on a 1e-7 grid. A product whose entry lies at a
    cell's edge can miss its element's key; :func:`is_group` then matches it by distance."""
    grid = torch.round(mats * 1e7).to(torch.int64)
    return [bytes(m.numpy().tobytes()) for m in grid.reshape(mats.shape[0], -1)]


def is_group(elements: torch.Tensor) -> bool:
    """Whether the distinct ``elements`` (identity first) are closed under products, in
    ``O(K log K)`` products instead of the ``K^2`` of a full table.

    Generators are picked greedily, each an element the ones before do not reach; the set is a
    group iff left-multiplying it by every generator stays in it (then the generated group lies
    in the set) and the walk from the identity by the generators reaches every element (the set
    lies in the generated group). Each generator at least doubles the reached subgroup, so there
    are at most ``log2 K`` of them.
    """
    keys = _keys(elements)
    index = {k: i for i, k in enumerate(keys)}
    if len(index) != len(keys):
        return False  # duplicates
    k = elements.shape[0]
    reached = torch.zeros(k, dtype=torch.bool)
    reached[0] = True
    gens: list[int] = []
    for i in range(k):
        if reached[i]:
            continue
        gens.append(i)
        frontier = reached.nonzero().flatten()
        while frontier.numel():  # close the reached set under the generators so far
            prod = (elements[gens][:, None] @ elements[frontier][None]).reshape(-1, *elements.shape[1:])
            hit = [index.get(key) for key in _keys(prod)]
            miss = [i for i, h in enumerate(hit) if h is None]
            if miss:  # off the grid by rounding (an entry at a cell's edge), or outside the set
                idx, dist = match(prod[miss], elements)
                if float(dist.max()) > 1e-6:
                    return False  # a product outside the set
                for i, j in zip(miss, idx.tolist()):
                    hit[i] = j
            new = torch.tensor(sorted(set(hit)), dtype=torch.long)
            new = new[~reached[new]]
            reached[new] = True
            frontier = new
    return bool(reached.all())


def closure_residual(elements: torch.Tensor, gens: torch.Tensor) -> float:
    """Largest distance from a product ``element @ generator`` to the nearest element."""
    if gens.shape[0] == 0:
        return 0.0
    d = elements.shape[-1]
    _, dist = match((elements[:, None] @ gens[None]).reshape(-1, d, d), elements)
    return float(dist.max())


def closure_message(
    infos, partial: torch.Tensor, atol: float, max_order: int, max_size: int
) -> str:
    head = f"the closure of mats did not terminate: it exceeded max_size={max_size} elements"
    tail = f"is not 2*pi*k/n for any n <= max_order={max_order} within atol={atol:g}"
    for i, info in enumerate(infos):
        if info["angle"] is not None and not info["angle_snapped"]:
            return f"{head}; mats[{i}] is a {info['kind']} by {info['angle']:.6f} rad, which {tail}"
    for g in partial:
        info = describe_matrix(g)
        irrational = (
            info["kind"] in ("rotation", "rotoreflection")
            and not snap_angle(info["angle"], atol, max_order)[1]
        )
        if irrational:
            where = (
                "" if info["axis"] is None else f" about axis {[round(x, 6) for x in info['axis']]}"
            )
            return (
                f"{head}; a product of mats is a {info['kind']} by {info['angle']:.6f} rad{where}, "
                f"which {tail} (the axes or mirrors of mats are not at commensurate angles)"
            )
    return (
        f"{head}; every angle is within atol of some 2*pi*k/n, so the axes or mirrors of mats are "
        f"slightly inconsistent (noisy matrices in a generic orientation: only axes near "
        f"coordinate, diagonal or icosahedral directions are snapped); align them, reduce the "
        f"noise, or raise max_size if the group really is that large"
    )


def cayley_table(elements: torch.Tensor) -> torch.Tensor:
    n, d = elements.shape[0], elements.shape[-1]
    table = torch.empty(n, n, dtype=torch.long)
    rows = max(1, 2_000_000 // (n * n))
    for s in range(0, n, rows):
        prods = (elements[s : s + rows, None] @ elements[None]).reshape(-1, d, d)
        idx, dist = match(prods, elements)
        if bool((dist > 1e-6).any()):
            raise RuntimeError("group elements are not closed under products (internal error)")
        table[s : s + rows] = idx.reshape(-1, n)
    return table


def closure_indices(table: torch.Tensor, gens: list[int]) -> torch.Tensor:
    member = torch.zeros(table.shape[0], dtype=torch.bool)
    member[0] = True
    frontier = torch.tensor([0])
    g = torch.tensor(gens)
    while frontier.numel():
        nxt = torch.unique(table[frontier][:, g].flatten())
        nxt = nxt[~member[nxt]]
        member[nxt] = True
        frontier = nxt
    return member


def close(m: torch.Tensor, atol: float, max_order: int, max_size: int) -> torch.Tensor:
    """The elements of the finite group generated by the orthogonal ``(K, d, d)`` matrices ``m``,
    each snapped first (:func:`~torchsym.groups.snapping.snap_matrix`): identity first, then the
    distinct snapped inputs, then the other products. ``ValueError`` saying why when the closure
    exceeds ``max_size``."""
    d = m.shape[-1]
    infos: list[dict] = []
    partial = torch.eye(d, dtype=DTYPE)[None]
    best: tuple[float, torch.Tensor] | None = None
    for snap_axes in (True, False) if d == 3 else (False,):
        snapped = [snap_matrix(x, atol, max_order, snap_axes) for x in m]
        infos = [info for _, info in snapped]
        gens = clean(torch.stack([x for x, _ in snapped])) if snapped else m
        partial, complete = generate(gens, d, max_size)
        if complete:
            # Snapping only some of the axes of a group in a generic orientation closes
            # within the merge tolerance but not exactly: then retry with the axes as given.
            residual = closure_residual(partial, gens)
            if best is None or residual < best[0]:
                best = (residual, partial)
            if residual <= EXACT_TOL:
                break
        if not any(info["axis_snapped"] for info in infos):
            break
    if best is not None:
        return best[1]
    raise ValueError(closure_message(infos, partial, atol, max_order, max_size))
