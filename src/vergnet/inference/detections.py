"""What the detector returns: grasps in the camera frame's pixels, and their geometry in numpy.

``Grasp`` is one grasp (the project's row ``(x, y, angle, opening, jaw)`` plus the network's
quality), ``Detections`` the ranked grasps of one frame with how the frame was cropped. Only numpy
and OpenCV are imported (the ONNX backend runs without torch); ``as_tensor`` imports torch when
called. The rectangle geometry follows ``vergnet.grasp`` (GUIDE §2): the opening direction of
angle ``a`` is ``(cos a, -sin a)`` in (x, y) image coordinates, corners in Cornell's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import cv2
import numpy as np

GRASP_FIELDS = ("x", "y", "angle", "opening", "jaw")


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi/2, pi/2): a rectangle is unchanged by a half turn."""
    return np.remainder(np.asarray(angle, np.float64) + math.pi / 2, math.pi) - math.pi / 2


def grasp_corners(rows: np.ndarray) -> np.ndarray:
    """Grasp rows (..., 5) -> corners (..., 4, 2) of (x, y); p0->p1 along the opening."""
    rows = np.asarray(rows, np.float64)
    x, y, a, opening, jaw = (rows[..., i] for i in range(5))
    ux, uy = np.cos(a), -np.sin(a)
    vx, vy = -uy, ux
    ho, hj = opening / 2, jaw / 2
    sign_u = np.array([-1.0, 1.0, 1.0, -1.0])
    sign_v = np.array([-1.0, -1.0, 1.0, 1.0])
    cx = x[..., None] + sign_u * (ho * ux)[..., None] + sign_v * (hj * vx)[..., None]
    cy = y[..., None] + sign_u * (ho * uy)[..., None] + sign_v * (hj * vy)[..., None]
    return np.stack((cx, cy), axis=-1)


def corners_to_rows(corners: np.ndarray) -> np.ndarray:
    """Corners (..., 4, 2) -> grasp rows (..., 5): centre = mean, opening = |p0 p1|, jaw =
    |p1 p2|, angle of p0->p1 (wrapped)."""
    centre = corners.mean(axis=-2)
    edge_open = corners[..., 1, :] - corners[..., 0, :]
    edge_jaw = corners[..., 2, :] - corners[..., 1, :]
    angle = wrap_angle(np.arctan2(-edge_open[..., 1], edge_open[..., 0]))
    opening = np.linalg.norm(edge_open, axis=-1)
    jaw = np.linalg.norm(edge_jaw, axis=-1)
    return np.stack((centre[..., 0], centre[..., 1], angle, opening, jaw), axis=-1)


def transform_rows(rows: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Apply a (2, 3) affine ``matrix`` to grasp rows (K, 5) -> (K, 5) float64 (corners mapped
    and refitted, as ``vergnet.grasp.transform_grasps``)."""
    rows = np.asarray(rows, np.float64).reshape(-1, 5)
    if not len(rows):
        return rows.copy()
    m = np.asarray(matrix, np.float64)
    mapped = grasp_corners(rows) @ m[:, :2].T + m[:, 2]
    return corners_to_rows(mapped)


def warp_to_frame(image: np.ndarray, matrix, shape: tuple[int, int]) -> np.ndarray:
    """Network-input pixels -> frame pixels: the inverse of the crop warp for ``matrix``.

    ``image`` (S, S[, C]); returns (H, W[, C]) float32 with 0 outside the crop window.
    """
    h, w = shape
    return cv2.warpAffine(
        np.ascontiguousarray(image, dtype=np.float32),
        np.asarray(matrix, np.float64),
        (w, h),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,  # matrix maps the frame to the input
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )


@dataclass
class Grasp:
    """One grasp in frame pixels: centre (x column, y row), angle (radians, [-pi/2, pi/2),
    anticlockwise on screen), gripper opening and jaw size (px), and the network's quality (the
    smoothed Q at the peak; 1.0 for AlexNet, which predicts no quality)."""

    x: float
    y: float
    angle: float
    opening: float
    jaw: float
    quality: float

    def as_row(self) -> list[float]:
        """``[x, y, angle, opening, jaw]``: the project's grasp row."""
        return [self.x, self.y, self.angle, self.opening, self.jaw]

    def corners(self) -> list[list[float]]:
        """The rectangle's 4 corners ``[[x, y], ...]`` (p0->p1 along the opening, Cornell order)."""
        return grasp_corners(np.array(self.as_row())).tolist()

    def to_dict(self) -> dict:
        return {
            **{f.name: float(getattr(self, f.name)) for f in fields(self)},
            "corners": self.corners(),
        }


@dataclass
class Detections:
    """The grasps found in one frame, best first, and how the frame was cropped.

    ``matrix`` (2, 3) float64 maps frame pixels to network-input pixels (``input_size`` square; a
    torch tensor given here is converted); ``crop_center`` (x, y) frame px. ``dropped``: grasps
    decoded outside the frame and left out (the decoders pick peaks inside the frame only, so
    this is 0 but for a regression head pointing outside it). Optional extras, in network-input
    pixels unless named ``*_frame``: ``enhanced`` (S, S, 3) float [0, 1] and ``enhanced_frame``
    (H, W, 3), the enhancement head's image warped back onto the frame (0 outside the crop
    window); ``maps`` {"quality" (raw Q), "angle" (rad), "opening" (px)}, each (S, S) float32.
    ``input_grasps`` (K, 5) float64: the grasps in network-input pixels.
    """

    grasps: list[Grasp]
    image_size: tuple[int, int]  # (height, width) of the original frame
    input_size: int
    crop_center: tuple[float, float]
    crop_mode: str
    matrix: np.ndarray
    enhanced: np.ndarray | None = None
    enhanced_frame: np.ndarray | None = None
    maps: dict[str, np.ndarray] | None = None
    input_grasps: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    dropped: int = 0

    def __post_init__(self):
        self.matrix = np.array(self.matrix, dtype=np.float64).reshape(2, 3)
        self.input_grasps = np.asarray(self.input_grasps, np.float64).reshape(-1, 5)

    def __len__(self) -> int:
        return len(self.grasps)

    def __iter__(self):
        return iter(self.grasps)

    def __getitem__(self, index: int) -> Grasp:
        return self.grasps[index]

    @property
    def best(self) -> Grasp | None:
        """The top-ranked grasp, or None when no peak passed the decoding threshold."""
        return self.grasps[0] if self.grasps else None

    def as_array(self) -> np.ndarray:
        """Grasp rows (K, 5) float64 (x, y, angle, opening, jaw), frame pixels."""
        return np.array([g.as_row() for g in self.grasps], dtype=np.float64).reshape(-1, 5)

    def as_tensor(self):
        """Grasp rows ``Tensor[K, 5]`` float32, frame pixels (imports torch)."""
        import torch

        return torch.from_numpy(self.as_array().astype(np.float32))

    def scores(self) -> np.ndarray:
        """Quality of each grasp, (K,) float32."""
        return np.array([g.quality for g in self.grasps], dtype=np.float32)

    def to_frame(self, image: np.ndarray) -> np.ndarray:
        """Warp an (S, S[, C]) network-input image or map onto the frame -> (H, W[, C]) float32."""
        return warp_to_frame(image, self.matrix, self.image_size)

    def to_dict(self) -> dict:
        """JSON-ready: image size, crop, the frame -> input matrix and the grasps."""
        return {
            "image_size": list(self.image_size),
            "input_size": self.input_size,
            "crop_mode": self.crop_mode,
            "crop_center": [float(c) for c in self.crop_center],
            "matrix": self.matrix.tolist(),
            "grasp_fields": list(GRASP_FIELDS),
            "grasps": [g.to_dict() for g in self.grasps],
            "dropped_outside_frame": int(self.dropped),
        }
