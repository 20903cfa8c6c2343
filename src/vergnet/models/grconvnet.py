"""GR-ConvNet (Kumra, Joshi & Sahin, "Antipodal Robotic Grasping using Generative Residual
Convolutional Neural Network", IROS 2020): the generative residual baseline.

    conv 9x9 s1 + BN + ReLU          in -> c        H
    conv 4x4 s2 + BN + ReLU          c  -> 2c       H/2
    conv 4x4 s2 + BN + ReLU          2c -> 4c       H/4
    5 x residual block               4c -> 4c       H/4   (conv3x3-BN-ReLU-conv3x3-BN + skip)
    convT 4x4 s2 p1 op1 + BN + ReLU  4c -> 2c       H/2 + 1
    convT 4x4 s2 p2 op1 + BN + ReLU  2c -> c        H + 1
    convT 9x9 s1 p4 (no BN/ReLU)     c  -> c        H + 1
    4 heads: conv 2x2 (optionally after dropout)   c -> 1   H

The two transposed convs overshoot by one pixel and the 2x2 heads (no padding) take it back,
so the output is exactly the input resolution for H, W divisible by 4. With c = 32 and RGB-D
input the network has 1,900,900 parameters, the published count. Convolution weights are
Xavier-uniform initialised, as in the authors' release.
"""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn

from vergnet.models.blocks import MAP_KEYS, check_input


class ResidualBlock(nn.Module):
    """x + BN(conv3x3(ReLU(BN(conv3x3(x))))): Tensor[B, C, H, W] in and out (no ReLU after the sum,
    as published)."""

    def __init__(self, channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: Tensor) -> Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return x + self.bn2(self.conv2(y))


class GRConvNet(nn.Module):
    """GR-ConvNet v1.

    forward(x: Tensor[B, in_channels, H, W], rgb_dark=None) -> {"quality", "cos", "sin",
    "opening"}: each Tensor[B, 1, H, W]. ``rgb_dark`` is accepted for a uniform interface and
    ignored. H and W must be divisible by 4. ``dropout`` is applied to the features before each of
    the four heads (0 disables it: v1's published setting).
    """

    head = "maps"  # vergnet.heads: what the outputs are and how they become grasps
    enhancement_modules: tuple[str, ...] = ()

    def __init__(self, in_channels: int = 4, channels: int = 32, dropout: float = 0.0):
        super().__init__()
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.in_channels = in_channels
        c = channels
        self.conv1 = nn.Conv2d(in_channels, c, kernel_size=9, stride=1, padding=4)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, 2 * c, kernel_size=4, stride=2, padding=1)
        self.bn2 = nn.BatchNorm2d(2 * c)
        self.conv3 = nn.Conv2d(2 * c, 4 * c, kernel_size=4, stride=2, padding=1)
        self.bn3 = nn.BatchNorm2d(4 * c)
        self.res = nn.Sequential(*[ResidualBlock(4 * c) for _ in range(5)])
        self.conv4 = nn.ConvTranspose2d(
            4 * c, 2 * c, kernel_size=4, stride=2, padding=1, output_padding=1
        )
        self.bn4 = nn.BatchNorm2d(2 * c)
        self.conv5 = nn.ConvTranspose2d(
            2 * c, c, kernel_size=4, stride=2, padding=2, output_padding=1
        )
        self.bn5 = nn.BatchNorm2d(c)
        self.conv6 = nn.ConvTranspose2d(c, c, kernel_size=9, stride=1, padding=4)
        self.dropout = nn.Dropout(p=dropout)  # a fresh mask on each of the 4 calls below
        self.heads = nn.ModuleDict({key: nn.Conv2d(c, 1, kernel_size=2) for key in MAP_KEYS})

        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.xavier_uniform_(m.weight, gain=1.0)

    def features(self, x: Tensor) -> Tensor:
        """Tensor[B, in_channels, H, W] -> decoder output Tensor[B, c, H + 1, W + 1]."""
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.res(x)
        x = F.relu(self.bn4(self.conv4(x)))
        x = F.relu(self.bn5(self.conv5(x)))
        return self.conv6(x)

    def forward(self, x: Tensor, rgb_dark: Tensor | None = None) -> dict[str, Tensor]:
        check_input(x, self.in_channels, multiple=4)
        y = self.features(x)
        return {key: head(self.dropout(y)) for key, head in self.heads.items()}
