"""AlexNet direct grasp regression (Redmon & Angelova, "Real-Time Grasp Detection Using
Convolutional Neural Networks", ICRA 2015): one grasp per image, no maps.

An AlexNet-style network - five convolutions (with local response normalisation and max-pooling
after the first two and max-pooling after the fifth) and three fully connected layers - regresses
six numbers for the single grasp of the image:

    (x / W, y / H, cos 2θ, sin 2θ, opening / opening_scale, jaw / opening_scale)

(the paper regresses x, y, sin 2θ, cos 2θ, height, width; the normalisations here make all six
targets O(1), and 2θ makes the angle target continuous under the half-turn symmetry of a
rectangle). ``encode_regression`` builds these targets from grasp rows and
``decode_regression`` turns predictions back into grasp rows.

Choices: the conv widths are Krizhevsky's (96, 256, 384, 384, 256) without the two-GPU channel
groups, conv1 is padded by 2 (so 224 input gives 55x55), and an adaptive average pool to 6x6
before the FC layers lets any input of at least 63x63 pixels work. ``width`` scales the 4096-wide
FC layers; dropout follows the first two FC layers, as in AlexNet.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vergnet.decode_config import OPENING_SCALE
from vergnet.grasp import check_grasps, wrap_angle
from vergnet.models.blocks import check_input

MIN_SIZE = 63  # smallest input side for which the final 3x3/2 max-pool still has a 1x1 output


def encode_regression(
    grasps: Tensor, height: int, width: int, opening_scale: float = OPENING_SCALE
) -> Tensor:
    """Grasp rows Tensor[B, 5] (x, y, angle, opening, jaw; pixels, radians) -> regression targets
    Tensor[B, 6] = (x / width, y / height, cos 2a, sin 2a, opening / s, jaw / s), s = opening_scale.
    """
    check_grasps(grasps)
    if grasps.ndim != 2:
        raise ValueError(f"grasps must be Tensor[B, 5] (one per image), got {tuple(grasps.shape)}")
    x, y, angle, opening, jaw = grasps.unbind(dim=1)
    return torch.stack(
        [
            x / width,
            y / height,
            torch.cos(2 * angle),
            torch.sin(2 * angle),
            opening / opening_scale,
            jaw / opening_scale,
        ],
        dim=1,
    )


def decode_regression(
    out: Tensor, height: int, width: int, opening_scale: float = OPENING_SCALE
) -> Tensor:
    """Regression output Tensor[B, 6] -> grasp rows Tensor[B, 1, 5] (one grasp per image, in the
    ``Tensor[N, 5]`` per-image layout the metrics take), angle = atan2(sin, cos) / 2 wrapped into
    [-pi/2, pi/2)."""
    if out.ndim != 2 or out.shape[1] != 6:
        raise ValueError(f"out must be Tensor[B, 6], got {tuple(out.shape)}")
    fx, fy, c, s, fo, fj = out.unbind(dim=1)
    angle = wrap_angle(torch.atan2(s, c) / 2)
    grasps = torch.stack(
        [fx * width, fy * height, angle, fo * opening_scale, fj * opening_scale], dim=1
    )
    return grasps.unsqueeze(1)


class AlexNetGrasp(nn.Module):
    """forward(x: Tensor[B, in_channels, H, W], rgb_dark=None) -> {"grasp": Tensor[B, 6]}
    (see ``encode_regression`` for the six numbers); H, W >= 63; ``rgb_dark`` is ignored."""

    head = "regression"  # vergnet.heads: what the outputs are and how they become grasps
    enhancement_modules: tuple[str, ...] = ()

    def __init__(self, in_channels: int = 4, width: float = 1.0, dropout: float = 0.5):
        super().__init__()
        if width <= 0:
            raise ValueError(f"width must be > 0, got {width}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.in_channels = in_channels
        hidden = max(1, round(4096 * width))
        lrn = dict(size=5, alpha=1e-4, beta=0.75, k=2.0)  # AlexNet's normalisation constants
        self.features = nn.Sequential(
            nn.Conv2d(in_channels, 96, kernel_size=11, stride=4, padding=2),
            nn.ReLU(inplace=True),
            nn.LocalResponseNorm(**lrn),
            nn.MaxPool2d(kernel_size=3, stride=2),
            nn.Conv2d(96, 256, kernel_size=5, padding=2),
            nn.ReLU(inplace=True),
            nn.LocalResponseNorm(**lrn),
            nn.MaxPool2d(kernel_size=3, stride=2),
            nn.Conv2d(256, 384, kernel_size=3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(384, 384, kernel_size=3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(384, 256, kernel_size=3, padding=1),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(kernel_size=3, stride=2),
            nn.AdaptiveAvgPool2d((6, 6)),
        )
        self.regressor = nn.Sequential(
            nn.Flatten(),
            nn.Linear(256 * 6 * 6, hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Linear(hidden, hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Linear(hidden, 6),
        )

    def forward(self, x: Tensor, rgb_dark: Tensor | None = None) -> dict[str, Tensor]:
        check_input(x, self.in_channels)
        if min(x.shape[-2:]) < MIN_SIZE:
            raise ValueError(f"x must be at least {MIN_SIZE}x{MIN_SIZE}, got {tuple(x.shape[-2:])}")
        return {"grasp": self.regressor(self.features(x))}
