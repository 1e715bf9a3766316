import torch

from torchsym.transforms import rotation_2d, rotation_3d

# a fixed generic tilt for the "tilted" clouds
TILT_2D = rotation_2d(torch.tensor([0.3]))[0].float()
TILT_3D = rotation_3d(torch.tensor([1.0, 2.0, 0.5]), torch.tensor([0.7]))[0].float()
