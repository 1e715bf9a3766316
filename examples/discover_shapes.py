"""Discover the symmetry group of a few point clouds, with both methods.

    .venv/bin/python examples/discover_shapes.py

Shows the paper's fixed-epsilon test getting a filled square wrong (a 45-degree rotation
keeps ~83 % of the square inside, above the paper's Delta = 0.5) and the calibrated default
getting it right, then a 3-D cloud in a generic orientation.
"""

import torch

import torchsym
from torchsym.datasets import demo_points
from torchsym.transforms import rotation_3d

square = demo_points("square", 2000)
for eps in (0.1, 0.05):
    paper = torchsym.discover(square, method="paper", epsilon=eps)
    print(f"paper mode, epsilon {eps}: {paper.group.name}")
report = torchsym.discover(square)
print(report)

tilt = rotation_3d(torch.tensor([1.0, 2.0, 0.5]), torch.tensor([0.7]))[0]
box = demo_points("box", 2000) @ tilt.T
group = torchsym.discover(box).group
print(f"\ntilted box: {group.name}, {group.order} elements")
for e in group.describe()[1:]:
    print(f"  {e['kind']:<15} axis {[round(x, 3) for x in e['axis'] or []]}  angle {e['angle']:.3f}")
