"""Scenes: one object on a table, its pose, the table and floor, the depth sensor, the labels.

``make_scene`` puts an object in a new pose under a new light on a new table, renders the RGB
image (``render``), the true and the sensor depth, and labels the grasps (``grasps``). A
``LayoutStyle`` says how a dataset layout's scenes differ (Jacquard's objects fill more of the
frame and carry many more labels). Every random number comes from the ``rng`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vergnet.data.synthetic.camera import BASELINE, FOCAL, PX_TO_M, TABLE_DEPTH, TABLE_TILT
from vergnet.data.synthetic.grasps import (
    FINGER,
    MARGIN_RANGE,
    NUM_CANDIDATES,
    POSITIVES_RANGE,
    sample_grasps,
)
from vergnet.data.synthetic.objects import ObjectSpec, hsv
from vergnet.data.synthetic.render import (
    Pose,
    camera_effects,
    cast_shadow,
    draw_light,
    render_object,
    shade_object,
)


@dataclass(frozen=True)
class LayoutStyle:
    """How a layout's scenes differ. ``zoom`` multiplies every length (objects and gripper) on top
    of ``min(H, W) / 480``: Jacquard's objects fill more of the frame than Cornell's."""

    zoom: float = 1.0
    positives: tuple[int, int] = POSITIVES_RANGE
    candidates: int = NUM_CANDIDATES
    table_edges: bool = True  # the table's edge and the floor may show near the borders


STYLES = {
    "cornell": LayoutStyle(),
    # Jacquard labels are dense (every simulated successful grasp): many more per image.
    "jacquard": LayoutStyle(zoom=1.5, positives=(15, 50), candidates=1024, table_edges=False),
}


@dataclass
class Scene:
    """One synthetic image with its ground truth.

    rgb (H, W, 3) uint8; depth (H, W) float32 true depth in metres; sensor_depth the same with
    sensor noise, quantisation and holes (0 = no reading); mask (H, W) bool object mask; height
    (H, W) float32 metres above the table; grasps / negatives float64 rows ``[N, 5]`` (GUIDE §2).
    """

    rgb: np.ndarray
    depth: np.ndarray
    sensor_depth: np.ndarray
    mask: np.ndarray
    height: np.ndarray
    grasps: np.ndarray
    negatives: np.ndarray
    spec: ObjectSpec
    pose: Pose


def _luminance(color) -> float:
    r, g, b = color
    return 0.299 * r + 0.587 * g + 0.114 * b


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: float) -> np.ndarray:
    """(H, W) float32 low-frequency noise in about [-0.5, 0.5], features of ``cell`` px (bicubic)."""
    h, w = shape
    cell = max(cell, 1.0)
    small = rng.random((int(h / cell) + 3, int(w / cell) + 3)).astype(np.float32)
    size = (int(small.shape[1] * cell), int(small.shape[0] * cell))
    big = cv2.resize(small, size, interpolation=cv2.INTER_CUBIC)
    offset = int(cell)  # skip the first cell, where bicubic upsampling clamps at the border
    return big[offset : offset + h, offset : offset + w] - 0.5


def _table_albedo(
    rng: np.random.Generator, shape: tuple[int, int], s: float, object_colors: list
) -> np.ndarray:
    """(H, W, 3) table colour: mostly white boards (Cornell), also grey, wood and pale colours."""
    for _ in range(20):  # keep some luminance contrast with the object, or it would be invisible
        kind = str(rng.choice(["white", "grey", "wood", "pale"], p=[0.55, 0.15, 0.15, 0.15]))
        if kind == "white":
            color = hsv(rng.uniform(0.55, 1.05), rng.uniform(0, 0.08), rng.uniform(0.78, 0.95))
        elif kind == "grey":
            color = hsv(rng.random(), rng.uniform(0, 0.05), rng.uniform(0.45, 0.75))
        elif kind == "wood":
            color = hsv(rng.uniform(0.05, 0.1), rng.uniform(0.35, 0.6), rng.uniform(0.45, 0.75))
        else:
            color = hsv(rng.random(), rng.uniform(0.12, 0.35), rng.uniform(0.6, 0.85))
        if min(abs(_luminance(color) - _luminance(c)) for c in object_colors) > 0.12:
            break
    h, w = shape
    shade = 1 + rng.uniform(0.04, 0.12) * _smooth_noise(rng, shape, 40 * s)
    # Fine grain, drawn at half resolution (a quarter of the random numbers) and upsampled.
    grain = rng.standard_normal(((h + 1) // 2, (w + 1) // 2), dtype=np.float32)
    shade += rng.uniform(0.01, 0.03) * cv2.resize(grain, (w, h), interpolation=cv2.INTER_LINEAR)
    if kind == "wood":
        ys, xs = (g.astype(np.float32) for g in np.ogrid[0:h, 0:w])
        phi = rng.uniform(0, math.pi)
        warp = 25 * s * _smooth_noise(rng, shape, 60 * s)
        along = xs * math.cos(phi) + ys * math.sin(phi) + warp
        shade += 0.07 * np.sin(2 * math.pi * along / (rng.uniform(6, 15) * s))
    return shade[..., None] * np.asarray(color, dtype=np.float32)


def _background(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the floor beyond the table's edge along 1-2 image borders (else all False)."""
    h, w = shape
    ys, xs = (g.astype(np.float32) for g in np.ogrid[0:h, 0:w])
    floor = np.zeros(shape, dtype=bool)
    for side in rng.choice(["left", "right", "top"], size=int(rng.integers(1, 3)), replace=False):
        slope = math.tan(rng.uniform(-0.06, 0.06))
        if side == "left":
            floor |= xs < rng.uniform(0.02, 0.14) * w + slope * (ys - h / 2)
        elif side == "right":
            floor |= xs > w * (1 - rng.uniform(0.02, 0.14)) + slope * (ys - h / 2)
        else:
            floor |= ys < rng.uniform(0.02, 0.15) * h + slope * (xs - w / 2)
    return floor


def _sensor_depth(
    rng: np.random.Generator, depth: np.ndarray, height: np.ndarray, s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Structured-light depth from true ``depth`` (m): (noisy depth float32, holes bool).

    Noise and quantisation grow with z^2 (disparity-based sensing); holes at depth edges, in the
    projector's shadow left of tall parts (projector ``BASELINE`` to the right of the camera), and
    as random blobs and speckle.
    """
    shape = depth.shape
    rel = (depth / 0.65) ** 2
    noisy = depth + rng.uniform(0.0006, 0.0015) * rel * rng.standard_normal(shape, dtype=np.float32)
    noisy += rng.uniform(0.0002, 0.0008) * rel * _smooth_noise(rng, shape, 30 * s)
    step = 0.001 * rel * rng.uniform(0.8, 1.2)
    noisy = np.round(noisy / step) * step

    grad = (
        np.hypot(
            cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=3)
        )
        / 8
    )
    chance = rng.random(shape, dtype=np.float32)  # one uniform field for edge and speckle holes
    holes = (grad > 0.006) & (chance < rng.uniform(0.2, 0.5))
    # Projector shadow: a table point is hidden when a part k px to its right stands higher than
    # k * z^2 / (f b) metres (the shadow of height h is f b h / z^2 px wide).
    focal = FOCAL * s
    metres_per_px = float(np.median(depth[::8, ::8])) ** 2 / (focal * BASELINE)
    rows, cols = np.nonzero(height > 0)
    if len(rows):
        reach = int(math.ceil(float(height.max()) / metres_per_px))
        box = (slice(rows.min(), rows.max() + 1), slice(max(cols.min() - reach, 0), cols.max() + 1))
        part, hidden = height[box], holes[box]
        for k in range(1, min(reach, part.shape[1] - 1) + 1):
            rise = part[:, k:] - part[:, :-k]  # the height k px to the right minus here
            hidden[:, :-k] |= rise > k * metres_per_px
    blobs = np.zeros(shape, dtype=np.uint8)
    for _ in range(int(rng.integers(2, 12))):
        centre = (int(rng.integers(shape[1])), int(rng.integers(shape[0])))
        cv2.circle(blobs, centre, int(max(rng.uniform(1, 5) * s, 1)), 1, -1)
    holes |= (blobs > 0) | (chance > 1 - rng.uniform(0.0005, 0.003))
    noisy = noisy.astype(np.float32)
    noisy[holes] = 0.0
    return noisy, holes


def _place(spec: ObjectSpec, rng: np.random.Generator, shape: tuple[int, int], s: float) -> Pose:
    h, w = shape
    clearance = spec.radius + (MARGIN_RANGE[1] + FINGER) * s + 2
    room_x, room_y = w / 2 - clearance, h / 2 - clearance
    if room_x < 0 or room_y < 0:
        raise ValueError(
            f"image_size {shape} is too small for object {spec.object_id} ({spec.family})"
        )
    return Pose(
        x=w / 2 + rng.uniform(-1, 1) * min(0.15 * w, room_x),
        y=h / 2 + rng.uniform(-1, 1) * min(0.15 * h, room_y),
        rotation=float(rng.uniform(0, 2 * math.pi)),
        mirror=float(rng.choice([-1.0, 1.0])),
    )


def _pose_with_grasps(spec: ObjectSpec, rng: np.random.Generator, shape, s: float, style):
    """(pose, rendered object, mask, grasps, negatives): the pose is redrawn (up to 8 times) until
    at least 2 positives are found, else the pose with the most is kept."""
    best = None
    for _ in range(8):
        pose = _place(spec, rng, shape, s)
        obj = render_object(spec, pose, shape, pad=2)
        mask = np.zeros(shape, dtype=bool)
        mask[obj.rows, obj.cols] = obj.sdf < 0
        grasps, negatives = sample_grasps(mask, rng, s, style.positives, style.candidates)
        if best is None or len(grasps) > len(best[3]):
            best = (pose, obj, mask, grasps, negatives)
        if len(grasps) >= 2:
            break
    return best


def _table_and_floor(rng: np.random.Generator, shape, s: float, spec: ObjectSpec, obj, style):
    """(table albedo (H, W, 3), floor (H, W) bool): maybe the floor beyond the table's edge, kept
    clear of the object and its grasps."""
    albedo = _table_albedo(rng, shape, s, [p.color for p in spec.parts])
    floor = np.zeros(shape, dtype=bool)
    if style.table_edges and rng.random() < 0.45:
        floor = _background(rng, shape)
        clear = int(30 * s)  # px kept between the floor and the object
        rows, cols = obj.rows, obj.cols
        near = (
            slice(max(rows.start - clear, 0), rows.stop + clear),
            slice(max(cols.start - clear, 0), cols.stop + clear),
        )
        if floor[near].any():
            floor[:] = False
    if floor.any():
        carpet = hsv(rng.random(), rng.uniform(0.1, 0.4), rng.uniform(0.15, 0.4))
        texture = (
            1 + 0.3 * _smooth_noise(rng, shape, 3 * s) + 0.1 * _smooth_noise(rng, shape, 25 * s)
        )
        albedo[floor] = (texture[..., None] * np.asarray(carpet, dtype=np.float32))[floor]
    return albedo, floor


def make_scene(
    spec: ObjectSpec,
    rng: np.random.Generator,
    image_size: tuple[int, int],
    style: LayoutStyle | None = None,
) -> Scene:
    """Render ``spec`` in a new pose, light and table; label it with ``sample_grasps``.

    The pose is redrawn (up to 8 times) until at least 2 positives are found, else the pose with the
    most is kept. ``style`` (default Cornell's) sets the scale, labels per image and table edges.
    """
    style = style or STYLES["cornell"]
    shape = (int(image_size[0]), int(image_size[1]))
    h, w = shape
    s = min(h, w) / 480 * style.zoom
    px_m = PX_TO_M / s  # metres per pixel on the table

    light = draw_light(rng)
    max_height_px = max(p.height for p in spec.parts) * 1.5 / px_m
    shadow_len = max_height_px / math.tan(light.elevation)
    pose, obj, mask, grasps, negatives = _pose_with_grasps(spec, rng, shape, s, style)
    height = np.zeros(shape, dtype=np.float32)
    height[obj.rows, obj.cols] = obj.height

    image, floor = _table_and_floor(rng, shape, s, spec, obj, style)
    ambient = rng.uniform(0.3, 0.55)
    heights_px, big = shade_object(image, obj, height, light, ambient, px_m, shadow_len)
    cast_shadow(image, heights_px, big, light, shadow_len, s, strength=rng.uniform(0.25, 0.5))
    rgb = camera_effects(image, rng)

    # Depth: a tilted table (nearer at the bottom), the floor further away, the object on top.
    ys, xs = ((g.astype(np.float32) + 0.5) / n - 0.5 for g, n in zip(np.ogrid[0:h, 0:w], shape))
    table = (
        rng.uniform(*TABLE_DEPTH) + rng.uniform(-0.03, 0.03) * xs + rng.uniform(*TABLE_TILT) * ys
    )
    table = table + floor * np.float32(rng.uniform(0.15, 0.45))
    depth = (table - height).astype(np.float32)
    sensor, _ = _sensor_depth(rng, depth, height, s)
    return Scene(rgb, depth, sensor, mask, height, grasps, negatives, spec, pose)
