"""Grasp networks: VERGNet and its baselines, all with ``forward(x, rgb_dark=None) -> dict``.

Map models (``head == "maps"``, see vergnet.heads) return "quality", "cos", "sin", "opening", each
Tensor[B, 1, H, W]; VERGNet (``enhancement_modules``) adds "enhanced" and "curves" when given
``rgb_dark``. AlexNetGrasp (``head == "regression"``) returns {"grasp": Tensor[B, 6]}.
"""

from __future__ import annotations

from torch import nn

from vergnet.models.alexnet import AlexNetGrasp, decode_regression, encode_regression
from vergnet.models.ggcnn2 import GGCNN2
from vergnet.models.grconvnet import GRConvNet
from vergnet.models.grconvnet2 import GRConvNet2
from vergnet.models.vergnet import VERGNet

# Config name (conf/model/<name>.yaml) -> class.
MODELS: dict[str, type[nn.Module]] = {
    "vergnet": VERGNet,
    "grconvnet": GRConvNet,
    "grconvnet2": GRConvNet2,
    "ggcnn2": GGCNN2,
    "alexnet": AlexNetGrasp,
}
MODEL_NAMES = tuple(MODELS)


def count_parameters(module: nn.Module, trainable_only: bool = False) -> int:
    """Number of parameters (BatchNorm running statistics are buffers and are not counted)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)


__all__ = [
    "MODELS",
    "MODEL_NAMES",
    "AlexNetGrasp",
    "GGCNN2",
    "GRConvNet",
    "GRConvNet2",
    "VERGNet",
    "count_parameters",
    "decode_regression",
    "encode_regression",
]
