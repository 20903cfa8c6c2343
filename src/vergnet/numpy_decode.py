"""The grasp decoder in numpy: maps (or AlexNet's 6-vector) -> ranked grasps, no torch.

The ONNX backend's decoder. It computes what ``vergnet.grasp_maps.decode_grasp_maps`` and
``vergnet.models.alexnet.decode_regression`` compute, step for step and in float32 like them
(tests/test_robot_path.py compares the two on random and trained maps): Gaussian smoothing
(separable, ``DecodeConfig.blur_edge`` padding, radius ``ceil(blur_truncate * sigma)``), local
maxima of Q over a (2 min_distance + 1)^2 window above ``threshold`` and away from ``border``,
greedy best-first picking with each pick's window suppressed, the angle ("cos_sin" or "angle"
smoothing) and the opening at the peaks, and the jaw rule. Every parameter is a
``DecodeConfig`` field.
"""

from __future__ import annotations

import numpy as np

from vergnet.decode_config import OPENING_SCALE, DecodeConfig, kernel_radius
from vergnet.inference.detections import wrap_angle

MAP_KEYS = ("quality", "cos", "sin", "opening")
_PAD = {"reflect": "reflect", "nearest": "edge"}  # np.pad's names for DecodeConfig.blur_edge


def _kernel(sigma: float, radius: int) -> np.ndarray:
    t = np.arange(-radius, radius + 1, dtype=np.float32)
    kernel = np.exp(np.float32(-0.5) * (t / np.float32(sigma)) ** 2)
    return (kernel / kernel.sum()).astype(np.float32)


def gaussian_blur(maps: np.ndarray, sigma: float, edge: str = "reflect", truncate: float = 3.0):
    """Separable Gaussian smoothing of (B, H, W) float32 maps (sigma px; 0 = unchanged)."""
    if sigma <= 0:
        return maps
    r = kernel_radius(sigma, truncate, maps.shape[-2:], edge)
    kernel = _kernel(sigma, r)
    padded = np.pad(maps, ((0, 0), (0, 0), (r, r)), mode=_PAD[edge])
    w = maps.shape[-1]
    out = sum(kernel[i] * padded[..., i : i + w] for i in range(2 * r + 1))
    padded = np.pad(out, ((0, 0), (r, r), (0, 0)), mode=_PAD[edge])
    h = maps.shape[-2]
    return sum(kernel[i] * padded[:, i : i + h, :] for i in range(2 * r + 1)).astype(np.float32)


def blurred_at(
    maps: np.ndarray, sigma: float, idx: np.ndarray, edge: str = "reflect", truncate: float = 3.0
) -> np.ndarray:
    """``gaussian_blur(maps)`` of (B, H, W) at flat pixel indices ``idx`` (B, K) -> (B, K)."""
    b, h, w = maps.shape
    if sigma <= 0:
        return np.take_along_axis(maps.reshape(b, -1), idx, axis=1)
    r = kernel_radius(sigma, truncate, (h, w), edge)
    kernel = _kernel(sigma, r)
    padded = np.pad(maps, ((0, 0), (r, r), (r, r)), mode=_PAD[edge])
    offsets = np.arange(2 * r + 1)
    rows = (idx // w)[..., None, None] + offsets[:, None]  # (B, K, 2r+1, 1)
    cols = (idx % w)[..., None, None] + offsets[None, :]  # (B, K, 1, 2r+1)
    window = padded[np.arange(b)[:, None, None, None], rows, cols]  # (B, K, 2r+1, 2r+1)
    return (window * (kernel[:, None] * kernel[None, :])).sum(axis=(-1, -2), dtype=np.float32)


def window_max(maps: np.ndarray, d: int) -> np.ndarray:
    """Max over the (2d+1) x (2d+1) window around every pixel of (B, H, W) maps (edges: only the
    pixels that exist), by running maxima over doubling spans along each axis."""
    out = maps
    for axis in (-1, -2):
        n = out.shape[axis]
        pad = [(0, 0)] * out.ndim
        pad[axis] = (d, d)
        spans = np.pad(out, pad, constant_values=-np.inf)
        span = 1
        while 2 * span <= 2 * d + 1:  # spans[i] = max(x[i : i + 2 * span])
            m = spans.shape[axis] - span
            spans = np.maximum(_take(spans, 0, m, axis), _take(spans, span, m, axis))
            span *= 2
        out = np.maximum(_take(spans, 0, n, axis), _take(spans, 2 * d + 1 - span, n, axis))
    return out


def _take(a: np.ndarray, start: int, length: int, axis: int) -> np.ndarray:
    index = [slice(None)] * a.ndim
    index[axis] = slice(start, start + length)
    return a[tuple(index)]


def _bhw(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim == 4 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 3:
        raise ValueError(f"{name} map must be (B, 1, H, W) or (B, H, W), got {a.shape}")
    return a


def decode_grasp_maps(
    quality: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    opening: np.ndarray,
    config: DecodeConfig | None = None,
    valid: np.ndarray | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Maps, each (B, 1, H, W) -> per image ranked grasp rows (K_i, 5) float32 in map pixels and
    their smoothed quality (K_i,) float32, ``K_i <= config.top_k``; ``valid`` (B, [1,] H, W) bool
    limits where peaks may lie. As ``vergnet.grasp_maps.decode_grasp_maps``."""
    cfg = config or DecodeConfig()
    q, c, s, w = (
        _bhw(m, n).astype(np.float32) for m, n in zip((quality, cos, sin, opening), MAP_KEYS)
    )
    b, h, wd = q.shape
    blur = {"edge": cfg.blur_edge, "truncate": cfg.blur_truncate}
    q = gaussian_blur(q, cfg.quality_sigma, **blur)
    d = cfg.min_distance
    pooled = window_max(q, d) if d > 0 else q
    peaks = (q >= pooled) & (q > cfg.threshold)
    if cfg.border > 0:
        inner = np.zeros_like(peaks)
        inner[:, cfg.border : h - cfg.border, cfg.border : wd - cfg.border] = True
        peaks &= inner
    if valid is not None:
        peaks &= _bhw(valid, "valid").astype(bool)
    scores = np.where(peaks, q, np.float32(-1.0)).reshape(b, h * wd)
    ys, xs = np.divmod(np.arange(h * wd), wd)
    picked_idx, picked_score = [], []
    for _ in range(cfg.top_k):
        best = scores.argmax(axis=1)  # the first of equal maxima, as torch on the CPU
        picked_idx.append(best)
        picked_score.append(scores[np.arange(b), best])
        near = (np.abs(ys[None] - ys[best][:, None]) <= d) & (
            np.abs(xs[None] - xs[best][:, None]) <= d
        )
        scores = np.where(near, np.float32(-1.0), scores)
    idx = np.stack(picked_idx, axis=1)  # (B, top_k)
    score = np.stack(picked_score, axis=1)
    if cfg.angle_smoothing == "angle":
        angle = blurred_at(0.5 * np.arctan2(s, c), cfg.angle_sigma, idx, **blur)
    else:
        angle = 0.5 * np.arctan2(
            blurred_at(s, cfg.angle_sigma, idx, **blur), blurred_at(c, cfg.angle_sigma, idx, **blur)
        )
    angle = np.where(angle >= np.pi / 2, angle - np.pi, angle).astype(np.float32)
    op = np.maximum(blurred_at(w, cfg.opening_sigma, idx, **blur) * cfg.opening_scale, 1.0)
    op = op.astype(np.float32)
    jaw = (
        op * np.float32(cfg.jaw_ratio) if cfg.jaw_rule == "ratio" else np.full_like(op, cfg.jaw_px)
    )
    rows = np.stack(((idx % wd), (idx // wd), angle, op, jaw), axis=-1).astype(np.float32)
    keep = score > -1.0
    return [rows[i][keep[i]] for i in range(b)], [score[i][keep[i]] for i in range(b)]


def decode_regression(
    out: np.ndarray, height: int, width: int, opening_scale: float = OPENING_SCALE
) -> list[np.ndarray]:
    """AlexNet's (B, 6) output -> per image one grasp row (1, 5) float32, as
    ``vergnet.models.alexnet.decode_regression``."""
    out = np.asarray(out, np.float32)
    if out.ndim != 2 or out.shape[1] != 6:
        raise ValueError(f"out must be (B, 6), got {out.shape}")
    fx, fy, c, s, fo, fj = out.T
    angle = wrap_angle(np.arctan2(s, c) / 2).astype(np.float32)
    rows = np.stack([fx * width, fy * height, angle, fo * opening_scale, fj * opening_scale], 1)
    return [r[None].astype(np.float32) for r in rows]
