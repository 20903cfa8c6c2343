"""Grasp labels: antipodal parallel-jaw rectangles measured on an object mask.

Lengths of the gripper are at Cornell's scale (480 rows) and multiplied by the image scale ``s``.
Real Cornell positives: opening 18-57 px (10-90 %), jaw 16-30 px.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from vergnet.grasp import grasps_to_corners
from vergnet.imaging import axis_angle_gap, mask_at

MAX_OPENING = 120.0  # px, the widest the gripper opens
MIN_OPENING = 20.0  # px
JAW_RANGE = (10.0, 30.0)  # px, jaw (finger) size across the opening direction
MARGIN_RANGE = (4.0, 10.0)  # px of clearance added on each side of the object's chord
FINGER = 6.0  # px, finger thickness along the opening direction
FRICTION_DEG = 25.0  # contact normals must lie within this cone around the opening axis
NUM_CANDIDATES = 512  # grasp candidates tried per image
POSITIVES_RANGE = (3, 12)  # positives kept per image (fewer when fewer are valid)
NEGATIVES_RANGE = (2, 6)


def _inside_image(
    rows: np.ndarray, shape: tuple[int, int], extra_opening: float = 0.0
) -> np.ndarray:
    """(N,) bool: the rectangles of grasp ``rows`` (opening grown by ``extra_opening``) lie in the image."""
    grown = rows.copy()
    grown[:, 3] += extra_opening
    corners = grasps_to_corners(torch.from_numpy(grown)).numpy()
    inside = (corners[..., 0].min(1) >= 0) & (corners[..., 0].max(1) <= shape[1] - 1)
    return inside & (corners[..., 1].min(1) >= 0) & (corners[..., 1].max(1) <= shape[0] - 1)


def _select_diverse(rows: np.ndarray, count: int) -> np.ndarray:
    """Greedily keep up to ``count`` rows (x, y, angle, opening, jaw) that are not near-duplicates."""
    kept: list[int] = []
    for i in range(len(rows)):
        if kept:
            k = rows[kept]
            near = np.hypot(k[:, 0] - rows[i, 0], k[:, 1] - rows[i, 1]) < 0.35 * (
                k[:, 4] + rows[i, 4]
            )
            if (near & (axis_angle_gap(k[:, 2], rows[i, 2]) < math.radians(20))).any():
                continue
        kept.append(i)
        if len(kept) == count:
            break
    return rows[kept]


def sample_grasps(
    mask: np.ndarray,
    rng: np.random.Generator,
    scale: float,
    positives: tuple[int, int] = POSITIVES_RANGE,
    candidates: int = NUM_CANDIDATES,
) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative grasp rows for an object ``mask`` (H, W) bool -> (``[N, 5]``, ``[K, 5]``).

    Candidates: centres on the mask, random angles. Along the opening direction through the centre
    the object's chord runs to the first free gap a finger fits in (``FINGER`` px; narrower gaps are
    bridged), the rectangle is re-centred on the chord and opens ``chord + 2 margin``. A candidate is
    positive when the opening is within [MIN_OPENING, MAX_OPENING], the new centre and the points
    +-0.3 jaw across it lie on the object, both finger pads (from half a margin inside the opening
    edge to a finger thickness beyond it, over the jaw size) are free of object and inside the image,
    and the contact normals at both chord ends lie within ``FRICTION_DEG`` of the opening axis.
    Negatives: rejected candidates (too wide, pads on the object, outside the friction cone) and
    rectangles centred beside the object, none of them close to a positive.
    """
    height_px, width_px = mask.shape
    s = scale
    max_open, min_open = MAX_OPENING * s, MIN_OPENING * s
    finger = max(FINGER * s, 2.0)
    gap = max(int(round(finger)), 2)
    rows, cols = np.nonzero(mask)
    if len(cols) == 0:
        return np.zeros((0, 5)), np.zeros((0, 5))
    k = candidates
    pick = rng.integers(len(cols), size=k)
    cx = cols[pick] + rng.uniform(-0.45, 0.45, k)
    cy = rows[pick] + rng.uniform(-0.45, 0.45, k)
    angle = rng.uniform(-math.pi / 2, math.pi / 2, k)
    margin = rng.uniform(*MARGIN_RANGE, k) * s
    jaw = rng.uniform(*JAW_RANGE, k) * s
    ux, uy = np.cos(angle), -np.sin(angle)  # opening direction (GUIDE §2)
    vx, vy = -uy, ux  # jaw direction

    # The chord: object pixels along the line, up to the first finger-wide gap on each side.
    reach = int(math.ceil(max_open)) + gap
    t = np.arange(-reach, reach + 1)
    line = mask_at(mask, cx[:, None] + t * ux[:, None], cy[:, None] + t * uy[:, None])
    csum = np.concatenate([np.zeros((k, 1), np.int64), np.cumsum(line, axis=1)], axis=1)
    free = (csum[:, gap:] - csum[:, :-gap]) == 0  # free[:, j]: no object in line[:, j : j + gap]
    right = free[:, reach + 1 :]
    left = free[:, : reach - gap + 1][:, ::-1]  # windows ending before the centre, nearest first
    bounded = right.any(axis=1) & left.any(axis=1)
    t_hi = right.argmax(axis=1)  # = (first free window after the centre) - 1 - reach, in t units
    t_lo = -left.argmax(axis=1)  # = (window start + gap) - reach
    chord = (t_hi - t_lo + 1).astype(np.float64)
    shift = (t_lo + t_hi) / 2
    gx, gy = cx + shift * ux, cy + shift * uy
    opening = np.maximum(chord + 2 * margin, min_open)
    wide = ~bounded | (opening > max_open)

    on_object = mask_at(mask, gx, gy)
    for side in (-0.3, 0.3):
        on_object &= mask_at(mask, gx + side * jaw * vx, gy + side * jaw * vy)
    rows5 = np.stack([gx, gy, angle, opening, jaw], axis=1)
    in_image = _inside_image(rows5, mask.shape, 2 * finger)
    alive = np.flatnonzero(~wide & on_object & in_image)  # the costlier tests run on these only

    # Finger pads: from half a margin inside the opening edge to a finger beyond it, over the jaw.
    # Samples about every 1.5 px at Cornell's scale; capped, so big images test a sparser grid.
    n_u = min(int(math.ceil((MARGIN_RANGE[1] / 2 + FINGER) * s / 1.0)) + 3, 16)
    n_v = min(int(math.ceil(JAW_RANGE[1] * s / 1.5)) + 2, 24)
    a_u, a_v = (ux[alive], uy[alive]), (vx[alive], vy[alive])
    pad_u = (opening[alive] - margin[alive])[:, None, None] / 2 + np.linspace(0, 1, n_u)[
        None, :, None
    ] * (margin[alive] / 2 + finger)[:, None, None]
    pad_v = np.linspace(-0.5, 0.5, n_v)[None, None, :] * jaw[alive][:, None, None]
    pads_free = np.ones(len(alive), dtype=bool)
    for side in (-1.0, 1.0):
        px = (
            gx[alive, None, None]
            + side * pad_u * a_u[0][:, None, None]
            + pad_v * a_v[0][:, None, None]
        )
        py = (
            gy[alive, None, None]
            + side * pad_u * a_u[1][:, None, None]
            + pad_v * a_v[1][:, None, None]
        )
        pads_free &= ~mask_at(mask, px, py).any(axis=(1, 2))

    # Contact normals: the gradient of the blurred mask points into the object (computed in a
    # window around the object: the mask is empty elsewhere).
    pad = int(40 * s) + 8
    top, left_col = max(rows.min() - pad, 0), max(cols.min() - pad, 0)
    window = mask[top : rows.max() + pad + 1, left_col : cols.max() + pad + 1]
    soft = cv2.GaussianBlur(window.astype(np.float32), (0, 0), max(1.2 * s, 0.8))
    grad_x = cv2.Sobel(soft, cv2.CV_32F, 1, 0, ksize=3)
    grad_y = cv2.Sobel(soft, cv2.CV_32F, 0, 1, ksize=3)
    cos_limit = math.cos(math.radians(FRICTION_DEG))
    friction_ok = np.ones(len(alive), dtype=bool)
    for end, sign in ((t_hi[alive], 1.0), (t_lo[alive], -1.0)):
        ex = np.rint(cx[alive] + end * a_u[0]).astype(np.int64) - left_col
        ey = np.rint(cy[alive] + end * a_u[1]).astype(np.int64) - top
        ex, ey = np.clip(ex, 0, window.shape[1] - 1), np.clip(ey, 0, window.shape[0] - 1)
        nx, ny = -grad_x[ey, ex], -grad_y[ey, ex]  # outward normal
        norm = np.hypot(nx, ny)
        friction_ok &= (norm > 1e-4) & (sign * (nx * a_u[0] + ny * a_u[1]) >= cos_limit * norm)

    good = np.zeros(k, dtype=bool)
    good[alive[pads_free & friction_ok]] = True
    chosen = _select_diverse(rows5[good], int(rng.integers(positives[0], positives[1] + 1)))

    # Negatives: rejected candidates, and rectangles beside the object.
    wide_rows = np.stack([cx, cy, angle, rng.uniform(0.6, 1.0, k) * max_open, jaw], axis=1)
    rejected = np.where(wide[:, None], wide_rows, rows5)[~good]
    distance = cv2.distanceTransform((~window).astype(np.uint8), cv2.DIST_L2, 5)
    near = np.argwhere((distance > 12 * s) & (distance < 40 * s)) + [top, left_col]
    beside = np.zeros((0, 5))
    if len(near):
        at = near[rng.integers(len(near), size=2)]
        beside = np.stack(
            [
                at[:, 1],
                at[:, 0],
                rng.uniform(-math.pi / 2, math.pi / 2, 2),
                rng.uniform(20, 60, 2) * s,
                rng.uniform(*JAW_RANGE, 2) * s,
            ],
            axis=1,
        ).astype(np.float64)
    pool = np.concatenate([beside[:1], rejected, beside[1:]])
    pool = pool[_inside_image(pool, mask.shape)]
    if len(chosen) and len(pool):
        dist = np.hypot(
            pool[:, None, 0] - chosen[None, :, 0], pool[:, None, 1] - chosen[None, :, 1]
        )
        close = dist < 0.5 * np.minimum(pool[:, None, 3], chosen[None, :, 3])
        similar = close & (axis_angle_gap(pool[:, None, 2], chosen[None, :, 2]) < math.radians(30))
        pool = pool[~similar.any(axis=1)]
    negatives = _select_diverse(pool, int(rng.integers(NEGATIVES_RANGE[0], NEGATIVES_RANGE[1] + 1)))
    return chosen, negatives
