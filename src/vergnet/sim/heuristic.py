"""A network-free grasp detector for the simulator's own checks: close across the blob in depth.

``DepthBlobDetector`` finds the pixels standing out of the table plane in depth (the same
``foreground_from_depth`` the detector's ``mask_center`` crop uses), takes the largest blob,
and grasps at its centroid across its minor axis (principal components), opening to the blob's
extent along that axis plus a margin. It has ``GraspDetector.detect``'s signature and returns
the same ``Detections``, so it runs through the whole trial path: a reference that needs no
training (tests, benchmarks, a floor for the learned models).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from vergnet.imaging import foreground_from_depth
from vergnet.inference import Detections, Grasp


def largest_blob(depth: np.ndarray, min_pixels: int = 30, mask=None) -> np.ndarray | None:
    """(H, W) bool: the largest connected region standing out of the table plane in ``depth``
    (m, holes <= 0 count as table), or of ``mask`` when given; None when it has fewer than
    ``min_pixels`` pixels. Where a robot looks first: the biggest thing on the table."""
    depth = np.asarray(depth, dtype=np.float32)
    if mask is None:
        valid = depth > 0
        if not valid.any():
            return None
        filled = np.where(valid, depth, np.median(depth[valid]))
        fg = foreground_from_depth(filled, min_height=0.006) & valid
    else:
        fg = np.asarray(mask, bool)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), 8)
    if count <= 1:
        return None
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[biggest, cv2.CC_STAT_AREA] < min_pixels:
        return None
    return labels == biggest


class DepthBlobDetector:
    """``margin_px``: added to the blob's width; ``jaw_px``: the jaw size reported."""

    def __init__(self, margin_px: float = 16.0, jaw_px: float = 20.0, min_pixels: int = 30):
        self.margin_px = float(margin_px)
        self.jaw_px = float(jaw_px)
        self.min_pixels = int(min_pixels)

    def settings(self) -> dict:
        return {"model": "depth_blob", "margin_px": self.margin_px, "jaw_px": self.jaw_px}

    def detect(self, rgb, depth, top_k: int = 1, depth_unit: str = "m", crop=None, mask=None):
        depth = np.asarray(depth, dtype=np.float32)
        if depth_unit == "mm":
            depth = depth / 1000.0
        h, w = depth.shape
        blob = largest_blob(depth, self.min_pixels, mask)
        grasps = []
        center = ((w - 1) / 2, (h - 1) / 2)
        if blob is not None:
            ys, xs = np.nonzero(blob)
            points = np.stack([xs, ys], axis=1).astype(np.float64)
            mean = points.mean(axis=0)
            _, vectors = np.linalg.eigh(np.cov((points - mean).T))
            minor = vectors[:, 0]  # smallest variance first
            extent = np.ptp((points - mean) @ minor)
            angle = math.atan2(-minor[1], minor[0])  # opening along (cos a, -sin a)
            angle = (angle + math.pi / 2) % math.pi - math.pi / 2
            grasps.append(
                Grasp(
                    float(mean[0]),
                    float(mean[1]),
                    angle,
                    float(extent + self.margin_px),
                    self.jaw_px,
                    1.0,
                )  # fmt: skip
            )
            center = (float(mean[0]), float(mean[1]))
        return Detections(
            grasps=grasps[:top_k],
            image_size=(h, w),
            input_size=0,
            crop_center=center,
            crop_mode="depth_blob",
            matrix=torch.eye(3, dtype=torch.float64)[:2],
        )
