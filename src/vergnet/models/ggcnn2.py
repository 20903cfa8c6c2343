"""GG-CNN2 (Morrison, Corke & Leitner, "Learning robust, real-time, reactive robotic grasping",
IJRR 2019): the small generative grasping CNN with dilated convolutions.

With filter sizes (f0, f1, f2, f3) = (16, 16, 32, 16):

    conv 11x11 + ReLU, conv 5x5 + ReLU          in -> f0 -> f0      H
    max-pool 2                                                      H/2
    conv 5x5 + ReLU, conv 5x5 + ReLU            f0 -> f1 -> f1      H/2
    max-pool 2                                                      H/4
    conv 5x5 dilation 2 + ReLU                  f1 -> f2            H/4
    conv 5x5 dilation 4 + ReLU                  f2 -> f2            H/4
    bilinear upsample x2, conv 3x3 + ReLU       f2 -> f3            H/2
    bilinear upsample x2, conv 3x3 + ReLU       f3 -> f3            H
    4 heads: conv 1x1                           f3 -> 1             H

All convolutions are "same" padded and have biases; weights are Xavier-uniform initialised.
Depth input (1 channel): 66,676 parameters (the published "66 k"). The upsampling is bilinear
with aligned corners (the original ``UpsamplingBilinear2d``); the second upsampling targets the
input size itself so that inputs not divisible by 4 still give maps at input resolution (for
sizes divisible by 4 this is exactly x2).
"""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn

from vergnet.models.blocks import MAP_KEYS, check_input


def _conv(in_ch: int, out_ch: int, kernel: int, dilation: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_ch, out_ch, kernel, padding=(kernel // 2) * dilation, dilation=dilation)


class GGCNN2(nn.Module):
    """GG-CNN2.

    forward(x: Tensor[B, in_channels, H, W], rgb_dark=None) -> {"quality", "cos", "sin",
    "opening"}: each Tensor[B, 1, H, W]; ``rgb_dark`` is ignored.
    """

    head = "maps"  # vergnet.heads: what the outputs are and how they become grasps
    enhancement_modules: tuple[str, ...] = ()

    def __init__(
        self,
        in_channels: int = 1,
        filter_sizes: tuple[int, int, int, int] | list[int] = (16, 16, 32, 16),
        l3_kernel: int = 5,
        dilations: tuple[int, int] | list[int] = (2, 4),
    ):
        super().__init__()
        if len(filter_sizes) != 4 or len(dilations) != 2:
            raise ValueError(
                f"filter_sizes needs 4 values and dilations 2, got {filter_sizes} and {dilations}"
            )
        if l3_kernel % 2 == 0:
            raise ValueError(f"l3_kernel must be odd (same padding), got {l3_kernel}")
        self.in_channels = in_channels
        f0, f1, f2, f3 = filter_sizes
        self.encoder = nn.Sequential(
            _conv(in_channels, f0, 11),
            nn.ReLU(inplace=True),
            _conv(f0, f0, 5),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(2, 2),
            _conv(f0, f1, 5),
            nn.ReLU(inplace=True),
            _conv(f1, f1, 5),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(2, 2),
            _conv(f1, f2, l3_kernel, dilation=dilations[0]),
            nn.ReLU(inplace=True),
            _conv(f2, f2, l3_kernel, dilation=dilations[1]),
            nn.ReLU(inplace=True),
        )
        self.up1 = _conv(f2, f3, 3)
        self.up2 = _conv(f3, f3, 3)
        self.heads = nn.ModuleDict({key: nn.Conv2d(f3, 1, kernel_size=1) for key in MAP_KEYS})

        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.xavier_uniform_(m.weight, gain=1.0)

    def forward(self, x: Tensor, rgb_dark: Tensor | None = None) -> dict[str, Tensor]:
        check_input(x, self.in_channels)
        if min(x.shape[-2:]) < 4:
            raise ValueError(
                f"x must be at least 4x4 (two 2x max-pools), got {tuple(x.shape[-2:])}"
            )
        y = self.encoder(x)  # [B, f2, H/4, W/4]
        y = F.interpolate(y, scale_factor=2.0, mode="bilinear", align_corners=True)
        y = F.relu(self.up1(y))
        y = F.interpolate(y, size=x.shape[-2:], mode="bilinear", align_corners=True)
        y = F.relu(self.up2(y))
        return {key: head(y) for key, head in self.heads.items()}
