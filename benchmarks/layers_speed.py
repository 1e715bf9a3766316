"""Speed of EquivariantMLP against a plain MLP of the same widths (one process).

    .venv/bin/python benchmarks/layers_speed.py [--quick]

Groups D4 (2-D, order 8) and the full octahedral group Oh (3-D, order 48, from a 90 degree turn
about z, a 120 degree turn about (1, 1, 1) and -I); standard representation in, trivial out,
hidden layers of regular channels (widths rounded up to a multiple of |G|); batch 256; float32
on the CPU. Measured: forward in train mode, forward in eval mode (under torch.no_grad), one
training step (forward, MSE loss, backward, Adam step), parameter counts, and the construction
time of an EquivariantLinear with 32 regular channels of Oh in and out (basis cache cleared).
Then the hidden block alone (32 regular channels in and out, Linear -> ReLU -> Linear) for
torchsym, escnn (``nn.Linear`` on ``gspaces.no_base_space``, the group from ``Group.to_escnn``,
inputs wrapped as a GeometricTensor each call, as a user would) and plain torch.
Each figure is the median of several runs; ratios are against plain torch in this process.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch import nn

from torchsym.groups import Group
from torchsym.groups import representations as reps
from torchsym.nn import EquivariantLinear, EquivariantMLP, clear_basis_cache


def plain_like(mlp: EquivariantMLP) -> nn.Sequential:
    layers = []
    for m in mlp.net:
        layers.append(nn.Linear(m.in_features, m.out_features) if hasattr(m, "export") else nn.ReLU())
    return nn.Sequential(*layers)


def median_time(fn, iters: int, runs: int) -> float:
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(iters):
            fn()
        times.append((time.perf_counter() - t0) / iters)
    return statistics.median(times)


def bench(model: nn.Module, x, y, iters: int, runs: int) -> dict:
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def step():
        opt.zero_grad(set_to_none=True)
        nn.functional.mse_loss(model(x), y).backward()
        opt.step()

    model.train()
    out = {"train_step": median_time(step, iters, runs)}
    with torch.no_grad():
        out["forward_train"] = median_time(lambda: model(x), iters, runs)
        model.eval()
        out["forward_eval"] = median_time(lambda: model(x), iters, runs)
    model.train()
    out["params"] = sum(p.numel() for p in model.parameters())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    iters, runs = (10, 3) if args.quick else (30, 7)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch 256, float32, CPU")
    print(f"medians of {runs} runs of {iters} calls\n")
    header = f"{'case':<26}{'':>10}{'equivariant':>14}{'plain':>12}{'ratio':>8}"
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
        e, p = bench(mlp, x, y, iters, runs), bench(plain, x, y, iters, runs)
        case = f"{gname} hidden {widths}"
        for key in ("forward_train", "forward_eval", "train_step"):
            print(f"{case:<26}{key:>14}{e[key] * 1e3:>10.3f} ms{p[key] * 1e3:>9.3f} ms"
                  f"{e[key] / p[key]:>7.2f}x")
        print(f"{case:<26}{'params':>14}{e['params']:>13d}{p['params']:>12d}"
              f"{e['params'] / p['params']:>7.3f}x")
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


class _EscnnBlock(nn.Module):
    """Linear -> ReLU -> Linear on regular fields, with tensors in and out."""

    def __init__(self, group: Group, channels: int):
        super().__init__()
        from escnn import gspaces
        from escnn import nn as enn

        G, _ = group.to_escnn()
        self.ftype = enn.FieldType(gspaces.no_base_space(G), [G.regular_representation] * channels)
        self.net = enn.SequentialModule(enn.Linear(self.ftype, self.ftype), enn.ReLU(self.ftype),
                                        enn.Linear(self.ftype, self.ftype))
        self._wrap = enn.GeometricTensor

    def forward(self, x):
        return self.net(self._wrap(x, self.ftype)).tensor


def hidden_blocks(iters: int, runs: int) -> None:
    print("\nhidden block, 32 regular channels in and out (Linear -> ReLU -> Linear), batch 256")
    header = f"{'group':<6}{'':>14}{'torchsym':>12}{'escnn':>12}{'plain':>12}{'ts/plain':>10}{'escnn/plain':>13}"
    print(header)
    print("-" * len(header))
    for gname, group in (("D4", Group.dihedral(4)), ("Oh", Group.octahedral())):
        reg = reps.regular(group)
        width = 32 * group.order
        ours = nn.Sequential(EquivariantLinear(group, (reg, 32), (reg, 32)), nn.ReLU(),
                             EquivariantLinear(group, (reg, 32), (reg, 32)))
        plain = nn.Sequential(nn.Linear(width, width), nn.ReLU(), nn.Linear(width, width))
        try:
            theirs = _EscnnBlock(group, 32)
        except ImportError as exc:
            print(f"escnn unavailable: {exc}")
            return
        x, y = torch.randn(256, width), torch.randn(256, width)
        res = [bench(m, x, y, iters, runs) for m in (ours, theirs, plain)]
        for key in ("forward_train", "forward_eval", "train_step"):
            t, e, p = (r[key] for r in res)
            print(f"{gname:<6}{key:>14}{t * 1e3:>9.3f} ms{e * 1e3:>9.3f} ms{p * 1e3:>9.3f} ms"
                  f"{t / p:>9.2f}x{e / p:>12.2f}x")


if __name__ == "__main__":
    main()
