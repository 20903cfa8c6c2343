"""Unsupervised enhancement losses and the total loss (paper Sec. III-B-2/3, Eq. 11-16).

The four no-reference losses of Zero-DCE (Guo et al., CVPR 2020), implemented as the VERGNet
paper writes them. Zero-DCE's public code differs in places; each function's docstring says
where. Throughout, "grey" is the mean over the three RGB channels, and a region mean is an
average over a non-overlapping square (avg_pool2d with stride = size; rows / columns left over
at the bottom / right when H or W is not a multiple of the size are ignored, as pooling does).
Every function returns a scalar tensor averaged over the batch; shapes are checked and nothing
is tied to a device (everything follows the input tensors).

    L_enhance = L_sc + alpha L_ce + beta L_ccd + gamma L_als      alpha, beta, gamma = 10, 5, 1600
    L_total   = lambda L_grasp + mu L_enhance                     lambda, mu = 1, 0.9
"""

import torch.nn.functional as F
from torch import Tensor

ENHANCEMENT_TERMS = ("spatial", "exposure", "color", "smoothness")


def _check_rgb(name: str, img: Tensor) -> None:
    if not isinstance(img, Tensor) or img.ndim != 4 or img.shape[1] != 3:
        shape = tuple(img.shape) if isinstance(img, Tensor) else type(img).__name__
        raise ValueError(f"{name} must be a Tensor[B, 3, H, W], got {shape}")
    if not img.is_floating_point():
        raise ValueError(f"{name} must be a floating-point tensor, got {img.dtype}")


def _check_size(name: str, img: Tensor, size: int, what: str) -> None:
    if not isinstance(size, int) or size < 1:
        raise ValueError(f"{what} must be a positive int, got {size!r}")
    h, w = img.shape[-2:]
    if h < size or w < size:
        raise ValueError(f"{name} is {h}x{w}, smaller than one {size}x{size} {what}")


def _check_curves(curve_map: Tensor) -> None:
    if not isinstance(curve_map, Tensor) or curve_map.ndim != 4:
        shape = (
            tuple(curve_map.shape) if isinstance(curve_map, Tensor) else type(curve_map).__name__
        )
        raise ValueError(f"curve_map must be a Tensor[B, 3M, H, W], got {shape}")
    channels = curve_map.shape[1]
    if channels == 0 or channels % 3:
        raise ValueError(f"curve_map must have 3M channels (M >= 1), got {channels}")
    if not curve_map.is_floating_point():
        raise ValueError(f"curve_map must be a floating-point tensor, got {curve_map.dtype}")
    if curve_map.shape[-2] < 2 or curve_map.shape[-1] < 2:
        raise ValueError(
            f"curve_map is {curve_map.shape[-2]}x{curve_map.shape[-1]}; gradients need >= 2x2"
        )


def _region_means(img: Tensor, size: int) -> Tensor:
    """Tensor[B,3,H,W] -> Tensor[B,1,H//size,W//size]: grey mean of each size x size square."""
    return F.avg_pool2d(img.mean(dim=1, keepdim=True), kernel_size=size, stride=size)


def spatial_consistency_loss(enhanced: Tensor, original: Tensor, region: int = 4) -> Tensor:
    """Spatial consistency L_sc (Eq. 11).

        L_sc = 1/F sum_p sum_{q in omega(p)} (|H_p - H_q| - |Z_p - Z_q|)^2

    H_p / Z_p are the grey means of region p (region x region, non-overlapping) in the enhanced
    image and in the original (low-light) input; omega(p) are p's left, right, upper and lower
    neighbour regions; F is the number of regions; the result is averaged over the batch.

    Border: a region on the image border only uses the neighbours that exist (a corner has 2,
    an edge region 3). Zero-DCE's code instead zero-pads the pooled maps (so a border region is
    compared against a fictitious 0) and uses squared differences (H_p - H_q)^2 in place of
    |H_p - H_q|; here both follow Eq. 11.

    Each neighbouring pair (p, q) appears twice in the double sum (q in omega(p) and p in
    omega(q)) with the same value, so it is computed once per pair and doubled.

    Args:
        enhanced: Tensor[B,3,H,W], the enhanced image.
        original: Tensor[B,3,H,W], the input it was enhanced from.
        region: side of the square regions in pixels (paper / Zero-DCE: 4).

    Returns:
        scalar tensor (intensity units squared).
    """
    _check_rgb("enhanced", enhanced)
    _check_rgb("original", original)
    if enhanced.shape != original.shape:
        raise ValueError(
            f"enhanced {tuple(enhanced.shape)} and original {tuple(original.shape)} differ"
        )
    _check_size("enhanced", enhanced, region, "region")
    h, z = _region_means(enhanced, region), _region_means(original, region)
    n_regions = h.shape[-2] * h.shape[-1]  # F

    def pair_terms(dim: int) -> Tensor:
        dh = h.diff(dim=dim).abs()
        dz = z.diff(dim=dim).abs()
        return (dh - dz).pow(2).sum(dim=(1, 2, 3))  # [B], one term per neighbouring pair

    per_image = 2.0 * (pair_terms(-1) + pair_terms(-2)) / n_regions
    return per_image.mean()


def exposure_loss(enhanced: Tensor, level: float | Tensor = 0.6, patch: int = 16) -> Tensor:
    """Exposure control L_ce (Eq. 12).

        L_ce = 1/C sum_e |H_e - E|

    H_e is the grey mean of the non-overlapping patch e (patch x patch), C the number of
    patches, E the well-exposed level (Zero-DCE: 0.6); averaged over the batch. Eq. 12 takes
    the absolute value; Zero-DCE's code squares the difference instead.

    Args:
        enhanced: Tensor[B,3,H,W], the enhanced image in [0, 1].
        level: E, the target grey level: a number (Zero-DCE: 0.6), or Tensor[B] with one level per
            image (the paper's "average gray value of the normal-light image": each image's own
            clean mean grey level, ``enhancement.exposure_level=clean_mean``).
        patch: side of the square patches in pixels (paper / Zero-DCE: 16).

    Returns:
        scalar tensor (intensity units).
    """
    _check_rgb("enhanced", enhanced)
    _check_size("enhanced", enhanced, patch, "patch")
    if isinstance(level, Tensor):
        if level.shape != (enhanced.shape[0],):
            raise ValueError(
                f"level must be a number or Tensor[B={enhanced.shape[0]}], got {tuple(level.shape)}"
            )
        level = level.to(enhanced).view(-1, 1, 1, 1)
    # Every image has the same number of patches, so one mean covers 1/C and the batch.
    return (_region_means(enhanced, patch) - level).abs().mean()


def color_constancy_loss(enhanced: Tensor) -> Tensor:
    """Colour constancy L_ccd (Eq. 13).

        L_ccd = sum_{(i,j) in {(R,G), (R,B), (G,B)}} (A^i - A^j)^2

    A^i is the mean of channel i over the whole image; averaged over the batch. Zero-DCE's code
    returns sqrt(sum (A^i - A^j)^4) (fourth powers and a square root) instead.

    Args:
        enhanced: Tensor[B,3,H,W], channels in R, G, B order.

    Returns:
        scalar tensor (intensity units squared).
    """
    _check_rgb("enhanced", enhanced)
    r, g, b = enhanced.mean(dim=(2, 3)).unbind(dim=1)  # each [B]
    return ((r - g).pow(2) + (r - b).pow(2) + (g - b).pow(2)).mean()


def illumination_smoothness_loss(curve_map: Tensor) -> Tensor:
    """Illumination smoothness L_als (Eq. 14).

        L_als = 1/M sum_m sum_{c in R,G,B} (|grad_x A_m^c| + |grad_y A_m^c|)^2

    Reading: the equation writes no spatial sum, so the squared per-pixel term is AVERAGED over
    pixels (then summed over the 3 channels, summed over the M iterations and divided by M,
    and averaged over the batch). grad_x / grad_y are forward differences taken on the common
    (H-1) x (W-1) grid: at pixel (i, j), A[i, j+1] - A[i, j] and A[i+1, j] - A[i, j].

    The curve map holds M = channels / 3 per-iteration RGB maps (Zero-DCE: 24 channels, M = 8);
    a single shared 3-channel map (Zero-DCE++) gives M = 1, which equals averaging the same
    map over its 8 uses. The channel order does not matter: all 3M channels are summed.

    Zero-DCE's code differs: it uses squared differences in x and in y separately,
    2 (mean grad_x^2 + mean grad_y^2), each on its own grid, summed over all channels with no
    1/M; (|a| + |b|)^2 here has the extra cross term 2|a||b|.

    Args:
        curve_map: Tensor[B, 3M, H, W], the curve parameters A (in [-1, 1] after tanh).

    Returns:
        scalar tensor.
    """
    _check_curves(curve_map)
    channels = curve_map.shape[1]
    iterations = channels // 3  # M
    corner = curve_map[..., :-1, :-1]
    grad_x = curve_map[..., :-1, 1:] - corner
    grad_y = curve_map[..., 1:, :-1] - corner
    per_pixel = (grad_x.abs() + grad_y.abs()).pow(2)  # [B, 3M, H-1, W-1]
    return per_pixel.mean(dim=(0, 2, 3)).sum() / iterations


def enhancement_loss(
    enhanced: Tensor,
    original: Tensor,
    curve_map: Tensor,
    alpha: float = 10.0,
    beta: float = 5.0,
    gamma: float = 1600.0,
    exposure_level: float | Tensor = 0.6,
    region: int = 4,
    patch: int = 16,
) -> dict[str, Tensor]:
    """L_enhance = L_sc + alpha L_ce + beta L_ccd + gamma L_als (Eq. 15).

    Args:
        enhanced: Tensor[B,3,H,W], the enhanced image.
        original: Tensor[B,3,H,W], the low-light input it came from.
        curve_map: Tensor[B,3M,H',W'], the curve parameters (same batch size).
        alpha, beta, gamma: weights of exposure, colour, smoothness (paper: 10, 5, 1600).
        exposure_level: E of Eq. 12 (a number or Tensor[B], see exposure_loss). region: side for Eq. 11. patch: side for Eq. 12.

    Returns:
        dict of scalar tensors: the UNWEIGHTED terms "spatial", "exposure", "color",
        "smoothness" and the weighted sum "total".
    """
    _check_rgb("enhanced", enhanced)
    _check_curves(curve_map)
    if curve_map.shape[0] != enhanced.shape[0]:
        raise ValueError(
            f"curve_map batch {curve_map.shape[0]} != enhanced batch {enhanced.shape[0]}"
        )
    terms = {
        "spatial": spatial_consistency_loss(enhanced, original, region=region),
        "exposure": exposure_loss(enhanced, level=exposure_level, patch=patch),
        "color": color_constancy_loss(enhanced),
        "smoothness": illumination_smoothness_loss(curve_map),
    }
    terms["total"] = (
        terms["spatial"]
        + alpha * terms["exposure"]
        + beta * terms["color"]
        + gamma * terms["smoothness"]
    )
    return terms


def total_loss(
    grasp_total: Tensor,
    enhance_total: Tensor | None = None,
    lam: float = 1.0,
    mu: float = 0.9,
) -> Tensor:
    """L_total = lambda L_grasp + mu L_enhance (Eq. 16; paper: lambda = 1, mu = 0.9).

    Without an enhancement term (a model with no enhancement branch, or the branch switched
    off) this is lambda L_grasp.

    Args:
        grasp_total: scalar tensor, grasp_loss(...)["total"].
        enhance_total: scalar tensor, enhancement_loss(...)["total"], or None.
    """
    if enhance_total is None:
        return lam * grasp_total
    return lam * grasp_total + mu * enhance_total
