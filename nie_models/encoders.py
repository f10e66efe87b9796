"""Visual encoders: the paper's RGB and depth CNNs fused to one 512-d feature.

Each stream is the Nature-DQN-style CNN the paper and its public code use
(conv 8/4 -> 4/2 -> 3/1 with 32-64-32 channels, then a linear layer to 512);
a linear layer fuses the two. The policy can share this module with the NIE
or hold its own copy.
"""

from __future__ import annotations

import torch
from torch import nn

from cli import UsageError

DEPTH_SCALE_M = 5.0  # depth is divided by this so inputs are of order 1


def _cnn(in_channels: int, resolution: int, out_dim: int) -> nn.Sequential:
    convs = nn.Sequential(
        nn.Conv2d(in_channels, 32, 8, stride=4),
        nn.ReLU(),
        nn.Conv2d(32, 64, 4, stride=2),
        nn.ReLU(),
        nn.Conv2d(64, 32, 3, stride=1),
        nn.ReLU(),
        nn.Flatten(),
    )
    with torch.no_grad():
        flat = convs(torch.zeros(1, in_channels, resolution, resolution)).shape[1]
    return nn.Sequential(convs, nn.Linear(flat, out_dim), nn.ReLU())


class VisualEncoder(nn.Module):
    """(rgb uint8 Bx3xHxW, depth float Bx1xHxW metres) -> B x 512."""

    def __init__(self, resolution: int, dim: int = 512):
        super().__init__()
        if resolution < 36:
            raise UsageError(f"resolution {resolution} is too small for the CNN (needs 36 px or more)")
        self.rgb = _cnn(3, resolution, dim)
        self.depth = _cnn(1, resolution, dim)
        self.fuse = nn.Sequential(nn.Linear(2 * dim, dim), nn.ReLU())
        self.dim = dim

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        rgb = rgb.float() / 255.0
        depth = depth.float() / DEPTH_SCALE_M
        return self.fuse(torch.cat([self.rgb(rgb), self.depth(depth)], dim=-1))
