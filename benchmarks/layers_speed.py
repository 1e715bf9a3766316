"""Speed of EquivariantMLP against a plain MLP of the same widths (one process).

    .venv/bin/python benchmarks/layers_speed.py [--quick] [--only internals]

Groups D4 (2-D, order 8) and the full octahedral group Oh (3-D, order 48, from a 90 degree turn
about z, a 120 degree turn about (1, 1, 1) and -I); standard representation in, trivial out,
hidden layers of regular channels (widths rounded up to a multiple of |G|); batch 256; float32
on the CPU. Measured: forward in train mode, forward in eval mode (under torch.no_grad), one
training step (forward, MSE loss, backward, Adam step), parameter counts, and the construction
time of an EquivariantLinear with 32 regular channels of Oh in and out (basis cache cleared).
Then the hidden block alone (32 regular channels in and out, Linear -> ReLU -> Linear) for
torchsym (``algorithm="auto"``, and ``"dense"`` forced), escnn (``nn.Linear`` on
``gspaces.no_base_space``, the group from ``torchsym.groups.to_escnn``, inputs wrapped as a GeometricTensor
each call, as a user would) and plain torch. Last, the two expansions of a small weight block
(``"kron"``: one matmul against a Kronecker-expanded basis; ``"dense"``: a matmul and a
transpose-copy; ``KRON_MAX_BASIS`` and ``KRON_MAX_MACS`` of ``torchsym.nn.linear`` pick), in the same hidden block at the
widths of small RL networks. Last, the gain of ``torchsym.nn.internals`` (the private torch
attributes the layers read) against torch's public accessors, on an acting-size network.
The models of one comparison are timed in turn within each run; a time is the median over runs
and a ratio the median of the per-run ratios to plain torch, so a burst of load on the shared
machine moves numerator and denominator together.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import torch
from torch import nn

from torchsym.groups import Group, to_escnn
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear, EquivariantMLP, clear_basis_cache


def plain_like(mlp: EquivariantMLP) -> nn.Sequential:
    layers = []
    for m in mlp.net:
        layers.append(nn.Linear(m.in_features, m.out_features) if hasattr(m, "export") else nn.ReLU())
    return nn.Sequential(*layers)


MIN_RUN_S = 0.05


def paired_times(fns: dict, iters: int, runs: int) -> dict[str, list[float]]:
    """Seconds per call of each function, ``runs`` times, the functions interleaved in each run
    (so a burst of load on the shared machine hits all of them, not one); at least ``iters``
    calls a run, more where needed for a run of :data:`MIN_RUN_S`."""
    for fn in fns.values():
        fn()
    t0 = time.perf_counter()
    for fn in fns.values():
        fn()
    per_round = (time.perf_counter() - t0) / len(fns)
    iters = max(iters, math.ceil(MIN_RUN_S / max(per_round, 1e-9)))  # no run shorter than 50 ms
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(runs):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(iters):
                fn()
            times[name].append((time.perf_counter() - t0) / iters)
    return times


def compare(models: dict[str, nn.Module], x, y, iters: int, runs: int) -> dict:
    """``{metric: {name: (median seconds, median per-run ratio to models["plain"])}}`` and
    ``{"params": {name: count}}``; metrics: train_step (forward, MSE, backward, Adam step),
    forward_train and forward_eval (both under ``no_grad``)."""
    opts = {name: torch.optim.Adam(m.parameters(), lr=1e-3) for name, m in models.items()}

    def stepper(name):
        model, opt = models[name], opts[name]

        def step():
            opt.zero_grad(set_to_none=True)
            nn.functional.mse_loss(model(x), y).backward()
            opt.step()

        return step

    def summarise(times):
        base = times["plain"]
        return {name: (statistics.median(t), statistics.median(a / b for a, b in zip(t, base)))
                for name, t in times.items()}

    out = {}
    for m in models.values():
        m.train()
    out["train_step"] = summarise(paired_times({n: stepper(n) for n in models}, iters, runs))
    with torch.no_grad():
        forward = {n: (lambda m=m: m(x)) for n, m in models.items()}
        out["forward_train"] = summarise(paired_times(forward, iters, runs))
        for m in models.values():
            m.eval()
        out["forward_eval"] = summarise(paired_times(forward, iters, runs))
    for m in models.values():
        m.train()
    out["params"] = {n: sum(p.numel() for p in m.parameters()) for n, m in models.items()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--only", choices=("internals",), help="run one table only")
    args = parser.parse_args()
    iters, runs = (10, 3) if args.quick else (30, 11)
    torch.manual_seed(0)
    if args.only == "internals":
        print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, float32, CPU")
        torch_internals(iters, runs)
        return
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch 256, float32, CPU")
    print(f"medians of {runs} runs of >= {iters} calls (>= {MIN_RUN_S * 1e3:.0f} ms a run); "
          f"'control' is a second plain MLP against the first (the noise floor), 'escnn' an escnn MLP "
          f"of the same widths against plain\n")
    header = (f"{'case':<26}{'':>10}{'equivariant':>14}{'plain':>12}{'ratio':>8}"
              f"{'control':>10}{'escnn':>10}")
    print(header)
    print("-" * len(header))
    for gname, group, hidden in (
        ("D4", Group.dihedral(4), (256, 256)),
        ("Oh", Group.octahedral(), (256, 256)),
        ("Oh", Group.octahedral(), (1536, 1536)),
    ):
        mlp = EquivariantMLP(group, hidden=hidden)
        plain = plain_like(mlp)
        widths = [m.out_features for m in mlp.net if hasattr(m, "export")][:-1]
        x = torch.randn(256, group.dim)
        y = torch.randn(256, 1)
        control = plain_like(mlp)  # a second plain MLP: its ratio shows the noise floor
        models = {"equivariant": mlp, "control": control, "plain": plain}
        try:
            models["escnn"] = _EscnnMLP(group, gname, widths)
        except ImportError:
            pass
        res = compare(models, x, y, iters, runs)
        case = f"{gname} hidden {widths}"
        for key in ("forward_train", "forward_eval", "train_step"):
            (te, ratio), (tp, _) = res[key]["equivariant"], res[key]["plain"]
            noise = res[key]["control"][1]
            theirs = f"{res[key]['escnn'][1]:>9.2f}x" if "escnn" in res[key] else f"{'-':>10}"
            print(f"{case:<26}{key:>14}{te * 1e3:>10.3f} ms{tp * 1e3:>9.3f} ms{ratio:>7.2f}x"
                  f"{noise:>10.2f}x{theirs}")
        e, p = res["params"]["equivariant"], res["params"]["plain"]
        print(f"{case:<26}{'params':>14}{e:>13d}{p:>12d}{e / p:>7.3f}x")
    group = Group.octahedral()
    reg = reps.regular(group)
    times = []
    for _ in range(3 if args.quick else 5):
        clear_basis_cache()
        t0 = time.perf_counter()
        EquivariantLinear(group, (reg, 32), (reg, 32))
        times.append(time.perf_counter() - t0)
    print(f"\nEquivariantLinear(Oh, 32 x regular -> 32 x regular), basis cache cleared: "
          f"{statistics.median(times) * 1e3:.1f} ms (median of {len(times)})")
    clear_basis_cache()
    from torchsym.nn.basis import equivariant_basis

    t0 = time.perf_counter()
    equivariant_basis(reg, reg, method="reynolds")
    print(f"same 48 x 48 block by the generic Reynolds solver: "
          f"{(time.perf_counter() - t0) * 1e3:.1f} ms")
    hidden_blocks(iters, runs)
    expansion_forms(iters, runs)
    torch_internals(iters, runs)


def expansion_forms(iters: int, runs: int) -> None:
    import torchsym.nn.linear as lin

    print("\nexpansion of small blocks: the hidden block (Linear -> ReLU -> Linear) of regular channels,"
          "\nbatch 256; 'kron' and 'dense' forced for every block; ratios are medians of per-run ratios")
    header = (f"{'case':<16}{'kron MACs':>11}{'auto':>7}{'':>12}{'kron':>11}{'dense':>11}{'plain':>11}"
              f"{'kron/plain':>12}{'dense/plain':>13}")
    print(header)
    print("-" * len(header))
    saved = lin.KRON_MAX_MACS, lin.KRON_MAX_BASIS
    try:
        for gname, group, width in (("D1", Group.dihedral(1), 64), ("D1", Group.dihedral(1), 128),
                                    ("D1", Group.dihedral(1), 256), ("D4", Group.dihedral(4), 64),
                                    ("D4", Group.dihedral(4), 128), ("D8", Group.dihedral(8), 64),
                                    ("D8", Group.dihedral(8), 128)):
            reg, m = reps.regular(group), width // group.order

            def block(limits):
                lin.KRON_MAX_MACS, lin.KRON_MAX_BASIS = limits
                return nn.Sequential(EquivariantLinear(group, (reg, m), (reg, m), algorithm="dense"), nn.ReLU(),
                                     EquivariantLinear(group, (reg, m), (reg, m), algorithm="dense"))

            models = {"kron": block((2 ** 62, 2 ** 62)), "dense": block((-1, -1)),
                      "plain": nn.Sequential(nn.Linear(width, width), nn.ReLU(), nn.Linear(width, width))}
            auto = block(saved)[0]._plan[0][0][1]
            k = models["kron"][0].coeffs[0].shape[-1]
            macs = m * m * m * k * group.order ** 2
            x, y = torch.randn(256, width), torch.randn(256, width)
            row = compare(models, x, y, iters, runs)["train_step"]
            print(f"{gname + ' ' + str(width) + ' wide':<16}{macs / 1e6:>10.2f}M{auto:>7}{'train_step':>12}"
                  + "".join(f"{row[n][0] * 1e3:>8.3f} ms" for n in ("kron", "dense", "plain"))
                  + f"{row['kron'][1]:>11.2f}x{row['dense'][1]:>12.2f}x")
    finally:
        lin.KRON_MAX_MACS, lin.KRON_MAX_BASIS = saved


class _EscnnMLP(nn.Module):
    """escnn MLP of the same widths: an irreducible input field of the group's dimension (2 for
    D4, 3 for Oh; for speed only the sizes matter), regular hidden fields, one trivial output."""

    IN_IRREP = {"D4": "irrep_1,1", "Oh": "irrep_[(1,),(1,)](0)"}

    def __init__(self, group: Group, gname: str, widths: list[int]):
        super().__init__()
        from escnn import gspaces
        from escnn import nn as enn

        G, _ = to_escnn(group)
        space = gspaces.no_base_space(G)
        self.in_type = enn.FieldType(space, [G.representations[self.IN_IRREP[gname]]])
        assert self.in_type.size == group.dim
        types = [self.in_type] + [enn.FieldType(space, [G.regular_representation] * (w // group.order))
                                  for w in widths] + [enn.FieldType(space, [G.trivial_representation])]
        layers = []
        for i, (a, b) in enumerate(zip(types[:-1], types[1:])):
            layers.append(enn.Linear(a, b))
            if i < len(widths):
                layers.append(enn.ReLU(b))
        self.net = enn.SequentialModule(*layers)
        self._wrap = enn.GeometricTensor

    def forward(self, x):
        return self.net(self._wrap(x, self.in_type)).tensor


class _EscnnBlock(nn.Module):
    """Linear -> ReLU -> Linear on regular fields, with tensors in and out."""

    def __init__(self, group: Group, channels: int):
        super().__init__()
        from escnn import gspaces
        from escnn import nn as enn

        G, _ = to_escnn(group)
        self.ftype = enn.FieldType(gspaces.no_base_space(G), [G.regular_representation] * channels)
        self.net = enn.SequentialModule(enn.Linear(self.ftype, self.ftype), enn.ReLU(self.ftype),
                                        enn.Linear(self.ftype, self.ftype))
        self._wrap = enn.GeometricTensor

    def forward(self, x):
        return self.net(self._wrap(x, self.ftype)).tensor


def hidden_blocks(iters: int, runs: int) -> None:
    print("\nhidden block, 32 regular channels in and out (Linear -> ReLU -> Linear), batch 256;"
          "\nratios are medians of per-run ratios to plain; 'dense' forces algorithm='dense'")
    names = ("torchsym", "dense", "escnn", "plain")
    header = f"{'group':<6}{'':>14}" + "".join(f"{n:>11}" for n in names) + "".join(
        f"{n + '/plain':>15}" for n in names[:-1])
    print(header)
    print("-" * len(header))
    for gname, group in (("D4", Group.dihedral(4)), ("Oh", Group.octahedral())):
        reg = reps.regular(group)
        width = 32 * group.order

        def block(algorithm):
            return nn.Sequential(
                EquivariantLinear(group, (reg, 32), (reg, 32), algorithm=algorithm), nn.ReLU(),
                EquivariantLinear(group, (reg, 32), (reg, 32), algorithm=algorithm))

        models = {"torchsym": block("auto"), "dense": block("dense")}
        try:
            models["escnn"] = _EscnnBlock(group, 32)
        except ImportError as exc:
            print(f"escnn unavailable: {exc}")
            return
        models["plain"] = nn.Sequential(nn.Linear(width, width), nn.ReLU(), nn.Linear(width, width))
        algo = models["torchsym"][0].algorithm
        x, y = torch.randn(256, width), torch.randn(256, width)
        res = compare(models, x, y, iters, runs)
        for key in ("forward_train", "forward_eval", "train_step"):
            row = res[key]
            print(f"{gname:<6}{key:>14}" + "".join(f"{row[n][0] * 1e3:>8.3f} ms" for n in names)
                  + "".join(f"{row[n][1]:>14.2f}x" for n in names[:-1]))
        print(f"{gname:<6}{'':>14}torchsym 'auto' chose algorithm={algo!r}")


class _Attributes:
    """A module's buffers or submodules through torch's public accessors (``getattr`` /
    ``setattr``), behind the dictionary interface of :mod:`torchsym.nn.internals`."""

    def __init__(self, module):
        self.module = module

    def __getitem__(self, name):
        return getattr(self.module, name)

    def __setitem__(self, name, value):
        setattr(self.module, name, value)


PUBLIC_ACCESSORS = {"buffer_dict": _Attributes, "child_dict": _Attributes, "own_parameters": list}


def torch_internals(iters: int, runs: int) -> None:
    """The gain of :mod:`torchsym.nn.internals`: the same networks with its dictionary reads
    swapped for torch's public accessors, each against a plain MLP of the same widths."""
    from torchsym.nn import internals

    print("\ntorch internals (torchsym.nn.internals) against torch's public accessors: forward in eval "
          "mode under no_grad,\nand a training step; an acting-size EquivariantMLP (D4, hidden 64, 64); "
          "ratios are medians of per-run ratios to plain")
    header = f"{'batch':<7}{'':>14}{'internals':>12}{'public':>12}{'plain':>12}{'int/plain':>11}{'pub/plain':>11}"
    print(header)
    print("-" * len(header))
    fast = {name: getattr(internals, name) for name in PUBLIC_ACCESSORS}
    group = Group.dihedral(4)
    mlp = EquivariantMLP(group, hidden=(64, 64))
    plain = plain_like(mlp)
    inner = 20  # calls per timed call: the swap of accessors is outside the inner loop

    def using(accessors, fn):
        def run():
            for name, impl in accessors.items():
                setattr(internals, name, impl)
            try:
                for _ in range(inner):
                    fn()
            finally:
                for name, impl in fast.items():
                    setattr(internals, name, impl)
        return run

    for batch in (1, 256):
        x, y = torch.randn(batch, 2), torch.randn(batch, 1)
        opts = {"eq": torch.optim.Adam(mlp.parameters(), lr=1e-4), "plain": torch.optim.Adam(plain.parameters(), lr=1e-4)}

        def step(model, opt):
            def go():
                opt.zero_grad(set_to_none=True)
                nn.functional.mse_loss(model(x), y).backward()
                opt.step()
            return go

        for key in ("forward_eval", "train_step"):
            if key == "forward_eval":
                mlp.eval(), plain.eval()
                ctx = torch.no_grad()
                eq_fn, plain_fn = (lambda: mlp(x)), (lambda: plain(x))
            else:
                mlp.train(), plain.train()
                ctx = torch.enable_grad()
                eq_fn, plain_fn = step(mlp, opts["eq"]), step(plain, opts["plain"])
            with ctx:
                times = paired_times({"internals": using(fast, eq_fn), "public": using(PUBLIC_ACCESSORS, eq_fn),
                                      "plain": using(fast, plain_fn)}, max(1, iters // 4), runs)
            med = {n: statistics.median(t) / inner for n, t in times.items()}
            ratio = {n: statistics.median(a / b for a, b in zip(t, times["plain"])) for n, t in times.items()}
            print(f"{batch:<7}{key:>14}" + "".join(f"{med[n] * 1e6:>9.1f} us" for n in ("internals", "public", "plain"))
                  + f"{ratio['internals']:>10.2f}x{ratio['public']:>10.2f}x")


if __name__ == "__main__":
    main()
