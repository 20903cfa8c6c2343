"""Pixel-wise grasp maps: grasp rows -> training targets, and network maps -> ranked grasp rows.

The network predicts, at every pixel, a quality ``Q`` in [0, 1], the angle as ``cos 2θ`` and ``sin 2θ``
(so that θ and θ + π, the same grasp, share one encoding) and the opening divided by ONE constant,
``opening_scale`` (pixels), used both here in encoding and in decoding. GR-ConvNet encodes with
output_size / 2 and decodes with 150, so its openings come out 1.34x too large at 224 px; one
constant removes that class of bug.

Encoding (Morrison et al.): ``Q = 1`` inside the middle third (along the opening axis, full jaw size)
of every positive rectangle. Where rectangles overlap, a pixel takes the angle and opening of the
rectangle it lies most centrally in (smallest normalised distance to that rectangle's centre), a
deterministic rule that does not depend on file order.

Decoding: Gaussian-smooth Q (and the angle and opening), take local maxima of Q that are at least
``min_distance`` pixels apart (Chebyshev), above ``threshold`` and at least ``border`` pixels from the
image edge, rank them by Q and keep the ``top_k`` best. The jaw size is not predicted; it follows a
rule (``jaw_rule``): a fraction of the opening (GR-ConvNet uses one half) or a fixed pixel size.
Every parameter lives in :class:`DecodeConfig` (``vergnet.decode_config``, re-exported here), which
is configuration and is recorded with results; ``vergnet.numpy_decode`` is the same decoder in numpy.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from vergnet.decode_config import OPENING_SCALE, DecodeConfig, kernel_radius
from vergnet.grasp import check_grasps

MAP_KEYS = ("quality", "cos", "sin", "opening")


def encode_grasp_maps(
    grasps: Tensor,
    size: tuple[int, int],
    opening_scale: float = OPENING_SCALE,
    quality_fraction: float = 1 / 3,
) -> dict[str, Tensor]:
    """Grasp rows ``Tensor[N, 5]`` -> target maps, each ``Tensor[1, H, W]`` float32.

    ``size`` is (height, width) in pixels; the rows must already be in that pixel frame.
    Returns "quality" (1 inside the middle ``quality_fraction`` of each rectangle along its opening,
    else 0), "cos" / "sin" (cos 2θ, sin 2θ; 0 outside), "opening" (opening / opening_scale, clipped
    to [0, 1]; 0 outside).
    """
    check_grasps(grasps)
    if opening_scale <= 0:
        raise ValueError(f"opening_scale must be > 0, got {opening_scale}")
    height, width = size
    device = grasps.device
    maps = {key: torch.zeros(1, height, width, device=device) for key in MAP_KEYS}
    if grasps.shape[0] == 0:
        return maps
    g = grasps.to(torch.float32)
    ys = torch.arange(height, device=device, dtype=torch.float32).view(1, height, 1)
    xs = torch.arange(width, device=device, dtype=torch.float32).view(1, 1, width)
    x, y, a, opening, jaw = (g[:, i].view(-1, 1, 1) for i in range(5))
    dx, dy = xs - x, ys - y
    # Coordinates in each rectangle's frame: u along the opening (cos a, -sin a), v across it.
    u = dx * torch.cos(a) - dy * torch.sin(a)
    v = dx * torch.sin(a) + dy * torch.cos(a)
    half_u = (opening * quality_fraction / 2).clamp_min(0.5)  # at least the pixel under the centre
    half_v = (jaw / 2).clamp_min(0.5)
    dist = torch.maximum(u.abs() / half_u, v.abs() / half_v)  # <= 1 inside, [N, H, W]
    best_dist, best = dist.min(dim=0)
    inside = best_dist <= 1.0
    angle = a.view(-1)[best]
    maps["quality"][0] = inside.float()
    maps["cos"][0] = torch.where(inside, torch.cos(2 * angle), 0.0)
    maps["sin"][0] = torch.where(inside, torch.sin(2 * angle), 0.0)
    opening_norm = (opening.view(-1)[best] / opening_scale).clamp(0.0, 1.0)
    maps["opening"][0] = torch.where(inside, opening_norm, 0.0)
    return maps


def _kernel(sigma: float, radius: int, device, dtype) -> Tensor:
    """Normalised 1-D Gaussian taps ``Tensor[2 radius + 1]``."""
    t = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    kernel = torch.exp(-0.5 * (t / sigma) ** 2)
    return kernel / kernel.sum()


def _pad_mode(edge: str) -> str:
    return {"reflect": "reflect", "nearest": "replicate"}[edge]


def gaussian_blur(
    maps: Tensor, sigma: float, edge: str = "reflect", truncate: float = 3.0
) -> Tensor:
    """Separable Gaussian smoothing of ``Tensor[B, C, H, W]`` (sigma in px); edges padded by
    ``edge`` ("reflect" | "nearest"), kernel radius ``ceil(truncate * sigma)`` (DecodeConfig)."""
    if sigma <= 0:
        return maps
    radius = kernel_radius(sigma, truncate, maps.shape[-2:], edge)
    kernel = _kernel(sigma, radius, maps.device, maps.dtype)
    c, mode = maps.shape[1], _pad_mode(edge)
    kx = kernel.view(1, 1, 1, -1).expand(c, 1, 1, -1)
    ky = kernel.view(1, 1, -1, 1).expand(c, 1, -1, 1)
    out = F.conv2d(F.pad(maps, (radius, radius, 0, 0), mode=mode), kx, groups=c)
    return F.conv2d(F.pad(out, (0, 0, radius, radius), mode=mode), ky, groups=c)


def blurred_at(
    maps: Tensor, sigma: float, idx: Tensor, edge: str = "reflect", truncate: float = 3.0
) -> Tensor:
    """``gaussian_blur(maps, sigma, edge, truncate)`` of ``Tensor[B, 1, H, W]``, only at flat
    pixel indices ``idx`` ``Tensor[B, K]`` -> ``Tensor[B, K]``: a (2r+1)^2 window per point
    instead of a full blur (the decoder needs angle and opening at a handful of peaks)."""
    b, _, h, w = maps.shape
    if sigma <= 0:
        return torch.gather(maps.reshape(b, -1), 1, idx)
    r = kernel_radius(sigma, truncate, (h, w), edge)
    kernel = _kernel(sigma, r, maps.device, maps.dtype)
    padded = F.pad(maps, (r, r, r, r), mode=_pad_mode(edge))[:, 0]  # [B, H + 2r, W + 2r]
    offsets = torch.arange(2 * r + 1, device=maps.device)
    rows = (idx // w)[..., None, None] + offsets[:, None]  # [B, K, 2r+1, 1] in padded coords
    cols = (idx % w)[..., None, None] + offsets[None, :]  # [B, K, 1, 2r+1]
    batch = torch.arange(b, device=maps.device)[:, None, None, None]
    window = padded[batch, rows, cols]  # [B, K, 2r+1, 2r+1]
    return (window * (kernel[:, None] * kernel[None, :])).sum(dim=(-1, -2))


def window_max(maps: Tensor, d: int) -> Tensor:
    """Max over the (2d+1) x (2d+1) window around every pixel of ``Tensor[B, C, H, W]``.

    Equal to ``max_pool2d(maps, 2d+1, stride=1, padding=d)``, but O(log d) element-wise maxima
    per axis (running maxima over doubling spans; a square window is separable) instead of
    (2d+1)^2 comparisons per pixel: about 10x faster on a CPU at d = 20.
    """
    out = maps
    for dim in (-1, -2):
        n = out.shape[dim]
        pad = [0, 0, 0, 0]
        pad[0 if dim == -1 else 2] = d
        pad[1 if dim == -1 else 3] = d
        x = F.pad(out, pad, value=float("-inf"))  # length n + 2d along dim
        span, spans = 1, x
        while 2 * span <= 2 * d + 1:  # spans[i] = max(x[i : i + 2 * span])
            m = spans.shape[dim] - span
            spans = torch.maximum(spans.narrow(dim, 0, m), spans.narrow(dim, span, m))
            span *= 2
        # a window of 2d+1 is the union of two spans: [i, i + span) and [i + 2d + 1 - span, ...)
        out = torch.maximum(spans.narrow(dim, 0, n), spans.narrow(dim, 2 * d + 1 - span, n))
    return out


def _as_bchw(t: Tensor, name: str) -> Tensor:
    if t.ndim == 3:
        t = t.unsqueeze(1)
    if t.ndim != 4 or t.shape[1] != 1:
        raise ValueError(
            f"{name} map must be Tensor[B, 1, H, W] or [B, H, W], got {tuple(t.shape)}"
        )
    return t


@torch.no_grad()
def decode_grasp_maps(
    quality: Tensor,
    cos: Tensor,
    sin: Tensor,
    opening: Tensor,
    config: DecodeConfig | None = None,
    valid: Tensor | None = None,
) -> tuple[list[Tensor], list[Tensor]]:
    """Network maps (each ``Tensor[B, 1, H, W]``) -> per image ranked grasps and their quality.

    ``valid``: optional ``Tensor[B, 1, H, W]`` (or ``[B, H, W]``) bool, the pixels a peak may lie
    on (the robot path excludes pixels whose frame position lies outside the camera frame).
    Returns ``(grasps, scores)``: lists of length B with ``Tensor[K_i, 5]`` grasp rows in map pixels,
    best first, ``K_i <= config.top_k``, and ``Tensor[K_i]`` smoothed quality at each peak. An image
    without any peak above the threshold gets zero rows (it then counts as a failure).
    """
    cfg = config or DecodeConfig()
    q, c, s, w = (_as_bchw(t, n) for t, n in zip((quality, cos, sin, opening), MAP_KEYS))
    b, _, h, wd = q.shape
    blur = {"edge": cfg.blur_edge, "truncate": cfg.blur_truncate}
    q = gaussian_blur(q.float(), cfg.quality_sigma, **blur)

    # Local maxima: equal to the max over a (2d+1)^2 window, above threshold, away from the border.
    d = cfg.min_distance
    pooled = window_max(q, d) if d > 0 else q
    peaks = (q >= pooled) & (q > cfg.threshold)
    if cfg.border > 0:
        inner = torch.zeros_like(peaks)
        inner[..., cfg.border : h - cfg.border, cfg.border : wd - cfg.border] = True
        peaks &= inner
    if valid is not None:
        peaks &= _as_bchw(valid, "valid").to(device=peaks.device, dtype=torch.bool)
    # Greedy selection, batched: take the best remaining peak, suppress its (2d+1)^2 window, repeat.
    # This also resolves plateaus, where several neighbouring pixels are all local maxima.
    scores = torch.where(peaks, q, torch.full_like(q, -1.0)).view(b, h * wd)
    ys = torch.arange(h, device=q.device).view(h, 1).expand(h, wd).reshape(-1)
    xs = torch.arange(wd, device=q.device).view(1, wd).expand(h, wd).reshape(-1)
    picked_idx, picked_score = [], []
    for _ in range(cfg.top_k):
        best_score, best = scores.max(dim=1)  # [B]
        picked_idx.append(best)
        picked_score.append(best_score)
        near = ((ys[None] - ys[best][:, None]).abs() <= d) & (
            (xs[None] - xs[best][:, None]).abs() <= d
        )
        scores = scores.masked_fill(near, -1.0)
    idx = torch.stack(picked_idx, dim=1)  # [B, top_k]
    score = torch.stack(picked_score, dim=1)
    ang = _angle_at(c.float(), s.float(), idx, cfg)
    ang = torch.where(ang >= math.pi / 2, ang - math.pi, ang)  # [-pi/2, pi/2]: pi/2 is -pi/2
    # Openings of at least one pixel (an untrained net predicts negative values; a zero-size
    # rectangle would lose its angle in any geometric transform).
    op = (blurred_at(w.float(), cfg.opening_sigma, idx, **blur) * cfg.opening_scale).clamp_min(1.0)
    jaw = op * cfg.jaw_ratio if cfg.jaw_rule == "ratio" else torch.full_like(op, cfg.jaw_px)
    rows = torch.stack(((idx % wd).float(), (idx // wd).float(), ang, op, jaw), dim=-1)
    valid_pick = score > -1.0  # picks past the last real peak are placeholders
    grasps_out = [rows[i][valid_pick[i]] for i in range(b)]
    scores_out = [score[i][valid_pick[i]] for i in range(b)]
    return grasps_out, scores_out


def _angle_at(cos: Tensor, sin: Tensor, idx: Tensor, cfg: DecodeConfig) -> Tensor:
    """The grasp angle (rad) at flat pixel indices ``idx`` ``Tensor[B, K]`` -> ``Tensor[B, K]``.

    "cos_sin": atan2 of the smoothed cos 2θ / sin 2θ (no wrap-around). "angle" (GR-ConvNet):
    the angle map 0.5 atan2(sin, cos) is computed first and then smoothed itself.
    """
    blur = {"edge": cfg.blur_edge, "truncate": cfg.blur_truncate}
    if cfg.angle_smoothing == "angle":
        return blurred_at(0.5 * torch.atan2(sin, cos), cfg.angle_sigma, idx, **blur)
    return 0.5 * torch.atan2(
        blurred_at(sin, cfg.angle_sigma, idx, **blur), blurred_at(cos, cfg.angle_sigma, idx, **blur)
    )


def decode_outputs(
    outputs: dict[str, Tensor], config: DecodeConfig | None = None, valid: Tensor | None = None
):
    """Decode a model output dict with keys "quality", "cos", "sin", "opening"."""
    return decode_grasp_maps(*(outputs[k] for k in MAP_KEYS), config=config, valid=valid)
