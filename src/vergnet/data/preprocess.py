"""From a full camera frame to the network's input: crop, rotate, zoom, resize, normalise.

One code path for training, evaluation and robot inference (GR-ConvNet's camera path differed from
its training path; ours cannot). Every geometric step is one 2x3 affine matrix (``vergnet.grasp``),
applied to the images with ``cv2.warpAffine`` and to the grasps with ``transform_grasps``, so labels
follow pixels exactly and predictions map back to the original frame with the inverse matrix.

Crop centres (GUIDE §4):
- ``gt_center``: the mean of the ground-truth rectangle centres, as GR-ConvNet does. It leaks label
  information into test inputs; kept for comparability with published numbers.
- ``image_center``: the centre of the frame; label-free.
- ``mask_center``: the centroid of the object mask (Jacquard ships one), or, where the dataset has no
  mask, of the pixels standing out of the fitted table plane in depth; label-free and usable on a
  robot. Falls back to the image centre when nothing stands out (e.g. a paper-thin object).

Normalisation (as GR-ConvNet): depth in metres minus its mean, clipped to [-1, 1]; RGB in [0, 1]
minus its mean (over all three channels). Channel order: depth first, then R, G, B; modality
``rgd`` (Redmon & Angelova's AlexNet input, depth in place of blue) is R, G, depth, each normalised
exactly as in the ``rgb`` and ``depth`` modalities.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from vergnet.config import in_channels
from vergnet.grasp import compose, rotation_matrix, scale_matrix, translation_matrix
from vergnet.imaging import (  # noqa: F401  (re-exported: the data pipeline's names)
    foreground_from_depth,
    label_free_center,
    normalize_depth,
    normalize_rgb,
    stack_channels,
    warp,
)

CROP_MODES = ("gt_center", "image_center", "mask_center")


def crop_matrix(
    center: tuple[float, float],
    crop_size: float,
    output_size: int,
    rotation: float = 0.0,
    zoom: float = 1.0,
) -> Tensor:
    """The 2x3 matrix that maps a frame to a square network input of ``output_size`` px.

    A square window of ``crop_size * zoom`` frame pixels centred on ``center`` (x, y) is rotated by
    ``rotation`` radians (anticlockwise on screen) and resized to ``output_size``; ``zoom < 1`` zooms in.
    """
    half = (output_size - 1) / 2
    return compose(
        translation_matrix(-center[0], -center[1]),
        rotation_matrix(rotation),
        scale_matrix(output_size / (crop_size * zoom)),
        translation_matrix(half, half),
    )


def invert_affine(matrix: Tensor) -> Tensor:
    """Inverse of a 2x3 affine matrix (maps network-input pixels back to frame pixels)."""
    m = torch.cat((matrix.to(torch.float64), torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64)))
    return torch.linalg.inv(m)[:2]


def source_window(matrix: Tensor, size: int, shape: tuple[int, int], margin: int = 2):
    """The frame pixels a ``size`` x ``size`` input made with ``matrix`` reads: (x0, y0, x1, y1).

    The bounding box of the inverse-mapped input corners plus ``margin`` px for interpolation,
    clipped to the frame of (height, width) ``shape``. Work done per frame pixel (darkening) can
    be restricted to this window: for a 224 px Cornell crop it is a sixth of the frame.
    """
    inv = invert_affine(matrix)
    corners = torch.tensor(
        [[0.0, 0.0], [size - 1, 0.0], [0.0, size - 1], [size - 1, size - 1]], dtype=torch.float64
    )
    mapped = corners @ inv[:, :2].T + inv[:, 2]
    h, w = shape
    x0 = int(max(0, np.floor(mapped[:, 0].min().item()) - margin))
    y0 = int(max(0, np.floor(mapped[:, 1].min().item()) - margin))
    x1 = int(min(w, np.ceil(mapped[:, 0].max().item()) + margin + 1))
    y1 = int(min(h, np.ceil(mapped[:, 1].max().item()) + margin + 1))
    if x1 <= x0 or y1 <= y0:  # the window lies outside the frame: use it all (mirrored borders)
        return 0, 0, w, h
    return x0, y0, x1, y1


def choose_center(
    mode: str,
    shape: tuple[int, int],
    grasps: Tensor | None = None,
    mask: np.ndarray | None = None,
    depth: np.ndarray | None = None,
) -> tuple[float, float]:
    """Crop centre (x, y) in frame pixels for a crop ``mode`` (see module docstring); the
    label-free ones are ``vergnet.imaging.label_free_center``, as on the robot."""
    if mode == "gt_center":
        h, w = shape
        if grasps is None or grasps.shape[0] == 0:
            return ((w - 1) / 2, (h - 1) / 2)
        c = grasps[:, :2].double().mean(dim=0)
        return float(c[0]), float(c[1])
    if mode not in CROP_MODES:
        raise ValueError(f"crop mode must be one of {CROP_MODES}, got {mode!r}")
    return label_free_center(mode, shape, mask, depth)


def network_input(rgb: np.ndarray, depth: np.ndarray, modality: str) -> Tensor:
    """Stack normalised channels for ``modality`` -> Tensor[C, H, W]
    (``vergnet.imaging.stack_channels``: the robot's input is the same array)."""
    in_channels(modality)  # validates the name as data.modality
    return torch.from_numpy(stack_channels(rgb, depth, modality))


def prepare_frame(
    rgb: np.ndarray, depth: np.ndarray, matrix: Tensor, size: int, modality: str
) -> dict[str, Tensor]:
    """Warp one frame with ``matrix`` and build the network input (label-free).

    rgb: (H, W, 3) float32 [0, 1] (already darkened where a low-light condition is simulated);
    depth: (H, W) metres. Returns "x" Tensor[C, size, size] and "rgb" Tensor[3, size, size] in [0, 1]
    (the warped RGB the enhancement head works on).
    """
    rgb_w = np.clip(warp(rgb.astype(np.float32), matrix, size), 0.0, 1.0)
    depth_w = warp(depth.astype(np.float32), matrix, size)
    return {
        "x": network_input(rgb_w, depth_w, modality),
        "rgb": torch.from_numpy(np.ascontiguousarray(rgb_w.transpose(2, 0, 1))),
    }
