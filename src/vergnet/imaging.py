"""Pixel operations shared by the data pipeline and the robot: numpy and OpenCV, no torch.

One home for what a frame goes through on its way to the network, whoever prepares it
(``vergnet.data`` for training and evaluation, ``vergnet.inference`` on the robot): depth holes
and their inpainting, the table-plane foreground, the label-free crop centres, the affine warp
and the channel normalisation. OpenCV is imported when first needed, so that composing a config
(``vergnet.config`` reads ``MODALITY_CHANNELS``) stays light.
"""

from __future__ import annotations

import numpy as np

# channels per modality; rgd = R, G and depth in place of blue (Redmon & Angelova)
MODALITY_CHANNELS = {"depth": 1, "rgb": 3, "rgbd": 4, "rgd": 3}
LABEL_FREE_CROPS = ("image_center", "mask_center")
MASK_MIN_PIXELS = 20  # mask_center: fewer foreground pixels -> the image centre


# --- depth ------------------------------------------------------------------------------------


def invalid_depth(depth: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: pixels without a depth reading (zero, negative, NaN or infinite)."""
    return ~np.isfinite(depth) | (depth <= 0)


def inpaint_depth(depth: np.ndarray, invalid: np.ndarray | None = None) -> np.ndarray:
    """Fill the holes (``invalid_depth``, plus ``invalid`` when given) of an (H, W) depth map in
    metres -> float32: ``cv2.inpaint`` (Navier-Stokes, radius 1) on a copy scaled by the largest
    valid depth, a 1-pixel reflected border, filled values clipped to the valid range."""
    import cv2

    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be an (H, W) array, got shape {depth.shape}")
    depth = depth.astype(np.float32, copy=True)
    holes = invalid_depth(depth)
    if invalid is not None:
        if invalid.shape != depth.shape:
            raise ValueError(f"invalid mask shape {invalid.shape} != depth shape {depth.shape}")
        holes |= invalid.astype(bool)
    if not holes.any():
        return depth
    if holes.all():
        raise ValueError("depth has no valid pixel to inpaint from")
    valid = depth[~holes]
    low, high = float(valid.min()), float(valid.max())
    scaled = np.where(holes, 0.0, depth / high).astype(np.float32)
    scaled = cv2.copyMakeBorder(scaled, 1, 1, 1, 1, cv2.BORDER_REFLECT)
    mask = cv2.copyMakeBorder(holes.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_REFLECT)
    filled = cv2.inpaint(scaled, mask, 1, cv2.INPAINT_NS)[1:-1, 1:-1] * high
    depth[holes] = np.clip(filled[holes], low, high)
    return depth


def foreground_from_depth(depth: np.ndarray, min_height: float = 0.008) -> np.ndarray:
    """Pixels at least ``min_height`` metres closer to the camera than the fitted table plane.

    depth: (H, W) metres. A least-squares plane z = a x + b y + c is fitted to a subsample, refitted
    without the points far from it (the object), and the residual thresholded. Returns (H, W) bool.
    """
    h, w = depth.shape
    step = max(1, int(np.sqrt(h * w / 4000)))
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    z = depth[::step, ::step]
    keep = np.isfinite(z) & (z > 0)
    for _ in range(2):
        a = np.stack([xs[keep], ys[keep], np.ones(keep.sum())], axis=1)
        coef, *_ = np.linalg.lstsq(a, z[keep], rcond=None)
        residual = xs * coef[0] + ys * coef[1] + coef[2] - z
        keep = keep & (np.abs(residual) < 0.01)
    yy, xx = np.mgrid[0:h, 0:w]
    plane = xx * coef[0] + yy * coef[1] + coef[2]
    return (plane - depth) > min_height


# --- crop ---------------------------------------------------------------------------------------


def label_free_center(
    mode: str, shape: tuple[int, int], mask: np.ndarray | None, depth: np.ndarray | None
) -> tuple[float, float]:
    """Crop centre (x, y) in frame pixels: the image centre, or for "mask_center" the centroid of
    ``mask`` (else of the pixels standing out of the table in ``depth``); the image centre when
    fewer than ``MASK_MIN_PIXELS`` pixels qualify."""
    h, w = shape
    image_center = ((w - 1) / 2, (h - 1) / 2)
    if mode == "image_center":
        return image_center
    if mode != "mask_center":
        raise ValueError(f"crop mode must be one of {LABEL_FREE_CROPS}, got {mode!r}")
    fg = mask if mask is not None else (foreground_from_depth(depth) if depth is not None else None)
    if fg is None or fg.sum() < MASK_MIN_PIXELS:
        return image_center
    ys, xs = np.nonzero(fg)
    return float(xs.mean()), float(ys.mean())


def warp(image: np.ndarray, matrix, size: int, nearest: bool = False) -> np.ndarray:
    """Apply the 2x3 ``matrix`` (array or tensor) to an (H, W[, C]) image -> (size, size[, C]);
    borders mirrored."""
    import cv2

    return cv2.warpAffine(
        image,
        np.asarray(matrix, np.float64),
        (size, size),
        flags=cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REFLECT_101,
    )


# --- normalisation ------------------------------------------------------------------------------


def normalize_depth(depth: np.ndarray) -> np.ndarray:
    """Depth (metres) minus its mean, clipped to [-1, 1] (GR-ConvNet's normalisation)."""
    return np.clip(depth - depth.mean(), -1.0, 1.0).astype(np.float32)


def normalize_rgb(rgb: np.ndarray) -> np.ndarray:
    """RGB (H, W, 3) in [0, 1] minus its mean, as (3, H, W)."""
    return (rgb - rgb.mean()).astype(np.float32).transpose(2, 0, 1)


def stack_channels(rgb: np.ndarray, depth: np.ndarray, modality: str) -> np.ndarray:
    """Normalised channels for ``modality`` -> (C, H, W) float32, C = ``MODALITY_CHANNELS``.

    depth (1): depth; rgb (3): R, G, B; rgbd (4): depth, R, G, B; rgd (3): R, G, depth. R, G, B are
    ``normalize_rgb`` of the whole image (the same values in every modality), depth is
    ``normalize_depth``.
    """
    if modality == "depth":
        parts = [normalize_depth(depth)[None]]
    elif modality == "rgb":
        parts = [normalize_rgb(rgb)]
    elif modality == "rgbd":
        parts = [normalize_depth(depth)[None], normalize_rgb(rgb)]
    elif modality == "rgd":
        parts = [normalize_rgb(rgb)[:2], normalize_depth(depth)[None]]
    else:
        raise ValueError(f"modality must be one of {sorted(MODALITY_CHANNELS)}, got {modality!r}")
    return np.ascontiguousarray(np.concatenate(parts, axis=0))


# --- masks and grasp axes (label making) -------------------------------------------------------


def mask_at(mask: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``mask`` (H, W) at the nearest pixels of (x, y) (arrays of one shape); False outside."""
    h, w = mask.shape
    col, row = np.rint(x).astype(np.int64), np.rint(y).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = np.zeros(np.shape(x), dtype=bool)
    out[inside] = mask[row[inside], col[inside]]
    return out


def axis_angle_gap(a, b) -> np.ndarray:
    """Difference of grasp-axis angles (radians) modulo pi, in [0, pi/2]."""
    d = np.abs(np.asarray(a) - b) % np.pi
    return np.minimum(d, np.pi - d)
