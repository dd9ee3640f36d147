"""A GR-ConvNet-style grasp network (Kumra et al., 2020), sized for one CPU thread.

Residual encoder–decoder: three convolutions down (the first on the 2× average-
pooled RGB-D image), residual blocks at 1/8 of the input, two transposed
convolutions up, one 3×3 head and a bilinear ×2 back to the input size.
GR-ConvNet's published network (32/64/128 channels, 5 blocks, 1.9 M
parameters) needs about 10 GMAC at 240×320; this one (16/32/48, 4 blocks)
needs about 0.4 GMAC so that it runs in under 10 ms on one CPU thread beside
Adj-Net.

I/O contract (checked by `duqim-perception` at load):
  input  `rgbd`  f32 [B, 4, 240, 320]: R, G, B in 0–255, depth in metres (0 = no reading)
  output `maps`  f32 [B, 4, 240, 320]: quality in [0, 1], cos 2θ, sin 2θ in [-1, 1],
                                       opening / 0.1 m in [0, 1]
Normalisation is inside the graph.
"""

from __future__ import annotations

import torch
from torch import nn
import torch.nn.functional as F

INPUT_H, INPUT_W = 240, 320
WIDTH_SCALE = 0.1  # m; duqim_shared::grasp::WIDTH_SCALE


def conv_bn(cin: int, cout: int, k: int, s: int, p: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, s, p, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class ResBlock(nn.Module):
    def __init__(self, ch: int):
        super().__init__()
        self.a = nn.Sequential(nn.Conv2d(ch, ch, 3, 1, 1, bias=False), nn.BatchNorm2d(ch), nn.ReLU(inplace=True))
        self.b = nn.Sequential(nn.Conv2d(ch, ch, 3, 1, 1, bias=False), nn.BatchNorm2d(ch))

    def forward(self, x):
        return F.relu(x + self.b(self.a(x)))


class GraspNet(nn.Module):
    def __init__(self, channels: tuple[int, int, int] = (16, 32, 48), blocks: int = 4):
        super().__init__()
        c0, c1, c2 = channels
        self.config = {"channels": tuple(channels), "blocks": blocks}
        self.down = nn.Sequential(conv_bn(4, c0, 5, 1, 2), conv_bn(c0, c1, 4, 2, 1), conv_bn(c1, c2, 4, 2, 1))
        self.res = nn.Sequential(*[ResBlock(c2) for _ in range(blocks)])
        self.up = nn.Sequential(
            nn.ConvTranspose2d(c2, c1, 4, 2, 1, bias=False), nn.BatchNorm2d(c1), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(c1, c0, 4, 2, 1, bias=False), nn.BatchNorm2d(c0), nn.ReLU(inplace=True),
        )
        self.head = nn.Conv2d(c0, 4, 3, 1, 1)

    @staticmethod
    def normalise(rgbd: torch.Tensor) -> torch.Tensor:
        """RGB to about [-0.5, 0.5]; depth relative to its mean over valid pixels, in decimetres."""
        rgb = rgbd[:, :3] / 255.0 - 0.5
        d = rgbd[:, 3:4]
        valid = (d > 0).float()
        mean = (d * valid).sum(dim=(2, 3), keepdim=True) / valid.sum(dim=(2, 3), keepdim=True).clamp(min=1.0)
        depth = (d - mean) * 10.0 * valid
        return torch.cat([rgb, depth.clamp(-3.0, 3.0), ], 1)

    def raw(self, rgbd: torch.Tensor) -> torch.Tensor:
        """Pre-activation maps at the input size."""
        x = F.avg_pool2d(self.normalise(rgbd), 2)
        x = self.up(self.res(self.down(x)))
        x = self.head(x)
        return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)

    def forward(self, rgbd: torch.Tensor) -> torch.Tensor:
        x = self.raw(rgbd)
        return torch.cat([torch.sigmoid(x[:, 0:1]), torch.tanh(x[:, 1:3]), torch.sigmoid(x[:, 3:4])], 1)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
