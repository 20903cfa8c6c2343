"""VERGNet: the paper's grasp network with a low-light enhancement head (Sec. III-A, Fig. 2).

    x = [depth, R, G, B]  --stem: 3 x CBL-->  F_low (1/4 resolution, 4c channels)
    F_low --5 x CAResidualBlock--> TCBL --> TCBL --> Conv2d(c -> 4)  = quality, cos, sin, opening
    F_low --TCBL--> TCBL --> Conv2d(c -> 3n) --> tanh = curve maps A --> n curve iterations on the
          low-light RGB (Zero-DCE)                                    = enhanced RGB

The enhancement branch only feeds the enhancement losses: the grasp maps never depend on it, so
``forward(x)`` without ``rgb_dark`` does not run it at all (grasp inference pays nothing for it).
"""

from __future__ import annotations

from torch import Tensor, nn

from vergnet.models.blocks import CBL, TCBL, CAResidualBlock, check_input, split_maps


def apply_curves(
    rgb: Tensor, curves: Tensor, iterations: int, return_steps: bool = False
) -> Tensor | list[Tensor]:
    """Zero-DCE light-enhancement curve, paper Eq. 7-8.

    rgb: Tensor[B, 3, H, W] in [0, 1] (the low-light image, F_0).
    curves: Tensor[B, 3 * iterations, H, W] (one map A_n per iteration, Zero-DCE) or
        Tensor[B, 3, H, W] (one map shared by all iterations, Zero-DCE++); values in [-1, 1].
    Returns F_iterations: Tensor[B, 3, H, W], with F_n = F_{n-1} + A_n * F_{n-1} * (1 - F_{n-1});
    with ``return_steps`` the list [F_0, F_1, ..., F_iterations] (iterations + 1 tensors, F_0 the
    clamped input, the last one identical to the default output): the paper's Fig. 4.

    With |A| <= 1 each step maps [0, 1] into [0, 1] (it is a monotone quadratic fixing 0 and 1),
    but outside [0, 1] it diverges doubly exponentially, so ``rgb`` is clamped to [0, 1] first
    (additive noise in the low-light transform can push pixels slightly outside).
    """
    if curves.shape[1] not in (3, 3 * iterations):
        raise ValueError(
            f"curves must have 3 or 3 * iterations = {3 * iterations} channels, "
            f"got {curves.shape[1]}"
        )
    maps = curves.split(3, dim=1)
    enhanced = rgb.clamp(0.0, 1.0)
    steps = [enhanced]
    for n in range(iterations):
        a = maps[n] if len(maps) > 1 else maps[0]
        enhanced = enhanced + a * enhanced * (1.0 - enhanced)
        if return_steps:
            steps.append(enhanced)
    return steps if return_steps else enhanced


class VERGNet(nn.Module):
    """Visual-enhancement-guided grasp network.

    forward(x: Tensor[B, in_channels, H, W], rgb_dark: Tensor[B, 3, H, W] | None) -> dict with
    "quality", "cos", "sin", "opening": Tensor[B, 1, H, W] (raw, no output activation, as in
    GR-ConvNet); and, only when ``rgb_dark`` is given, "enhanced": Tensor[B, 3, H, W] and
    "curves": Tensor[B, 3 * curve_iterations (or 3 if shared_curve), H, W] in [-1, 1].
    H and W must be divisible by 4 (two stride-2 convs down, two exact x2 transposed convs up).

    Choices the paper leaves open, and what this implementation does:
    - Stem kernels: GR-ConvNet's (9x9 s1 p4 in->c, 4x4 s2 p1 c->2c, 4x4 s2 p1 2c->4c), so
      F_low is at 1/4 resolution with 4c channels and the two models are comparable.
    - Convolutions followed by BatchNorm carry no bias (the BN shift makes it redundant).
    - Residual-module CBLs are 3x3 s1 p1 at width 4c; coordinate attention uses Hou et al.'s
      defaults (reduction 32, mip = max(8, C // 32), h-swish).
    - TCBLs are 4x4 s2 p1 (exactly x2: 1/4 -> 1/2 -> 1), in both heads.
    - The final grasp conv is ``head_kernel`` x ``head_kernel`` (default 3, "same" padding), one
      conv producing all 4 maps (Eq. 5). GR-ConvNet's full-resolution 9x9 c->c transposed conv
      is deliberately absent: it is the most expensive layer of GR-ConvNet and the paper's Eq. 5
      has none. Measured on 2 CPU cores at 224x224, batch 1: the grasp path runs at about 0.8x
      GR-ConvNet's latency with 3x3 (5x5 costs a few percent more).
    - The two heads are separate decoders from F_low (Fig. 2); they share only the stem.
    - Curve conv: 3x3 (as Zero-DCE), c -> 3 * curve_iterations (one map per iteration, Zero-DCE)
      or 3 with ``shared_curve`` (Zero-DCE++), then tanh so |A| <= 1.
    - ``rgb_dark`` is clamped to [0, 1] before the curve (see ``apply_curves``).
    - Default PyTorch initialisation.
    """

    head = "maps"  # vergnet.heads: what the outputs are and how they become grasps
    enhancement_modules: tuple[str, ...] = ("enhance_head",)  # B_FE only: export drops it

    def __init__(
        self,
        in_channels: int = 4,
        channels: int = 32,
        num_res_blocks: int = 5,
        curve_iterations: int = 8,
        shared_curve: bool = False,
        head_kernel: int = 3,
        attention_reduction: int = 32,
    ):
        super().__init__()
        if head_kernel < 1 or head_kernel % 2 == 0:
            raise ValueError(f"head_kernel must be odd and >= 1 (same padding), got {head_kernel}")
        if curve_iterations < 1:
            raise ValueError(f"curve_iterations must be >= 1, got {curve_iterations}")
        self.in_channels = in_channels
        self.curve_iterations = curve_iterations
        c = channels

        self.stem = nn.Sequential(
            CBL(in_channels, c, kernel=9, stride=1, padding=4),
            CBL(c, 2 * c, kernel=4, stride=2, padding=1),
            CBL(2 * c, 4 * c, kernel=4, stride=2, padding=1),
        )
        self.grasp_head = nn.Sequential(
            *[CAResidualBlock(4 * c, attention_reduction) for _ in range(num_res_blocks)],
            TCBL(4 * c, 2 * c),
            TCBL(2 * c, c),
            nn.Conv2d(c, 4, kernel_size=head_kernel, padding=head_kernel // 2),
        )
        curve_channels = 3 if shared_curve else 3 * curve_iterations
        self.enhance_head = nn.Sequential(
            TCBL(4 * c, 2 * c),
            TCBL(2 * c, c),
            nn.Conv2d(c, curve_channels, kernel_size=3, padding=1),
            nn.Tanh(),
        )

    def forward(self, x: Tensor, rgb_dark: Tensor | None = None) -> dict[str, Tensor]:
        check_input(x, self.in_channels, multiple=4)
        features = self.stem(x)  # F_low: [B, 4c, H/4, W/4]
        out = split_maps(self.grasp_head(features))
        if rgb_dark is not None:
            b, _, h, w = x.shape
            if rgb_dark.ndim != 4 or tuple(rgb_dark.shape) != (b, 3, h, w):
                raise ValueError(
                    f"rgb_dark must be Tensor[{b}, 3, {h}, {w}] to match x, "
                    f"got {tuple(rgb_dark.shape)}"
                )
            curves = self.enhance_head(features)
            out["curves"] = curves
            out["enhanced"] = apply_curves(rgb_dark, curves, self.curve_iterations)
        return out
