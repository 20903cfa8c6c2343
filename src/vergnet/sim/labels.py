"""Grasp labels by simulated trials, as Jacquard made its own: sample candidates, keep winners.

``sample_candidates`` draws antipodal candidates on the object's mask: a centre on the mask and a
random direction; along that line the object's chord (bridging gaps under 3 px) re-centres the
grasp, which opens to the chord plus a margin of 0.8-2 cm on each side (metres through the
camera's scale at the centre's depth); the jaw is the finger width. A candidate is dropped when
it opens wider than the gripper or when the mask's outline normals at the chord's ends leave a
35 degree cone about the opening axis (it would squeeze the object out). Up to ``count``
distinct candidates are kept (centres and angles apart).

``label_scene`` then runs each candidate as a full simulated grasp (``execute_grasp``: approach,
close, lift, shake, hold) on a fresh copy of the settled scene (``World.restore``), and keeps
those that succeed. Counts of drawn / rejected / tried / kept candidates are returned so that the
dataset's manifest can state how the labels were made.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from vergnet.imaging import axis_angle_gap, mask_at
from vergnet.sim.camera import Camera
from vergnet.sim.config import SimConfig
from vergnet.sim.grasping import execute_grasp, grasp_to_world
from vergnet.sim.gripper import Gripper
from vergnet.sim.scene import SceneSpec, World

MARGIN_M = (0.008, 0.02)  # clearance on each side of the chord, m
GAP_PX = 3  # mask gaps narrower than this are bridged along the chord
FRICTION_CONE_DEG = 35.0
DRAWS_PER_CANDIDATE = 12


def sample_candidates(
    mask: np.ndarray,
    depth: np.ndarray,
    camera: Camera,
    config: SimConfig,
    rng: np.random.Generator,
    count: int,
) -> tuple[np.ndarray, dict]:
    """Candidate grasp rows ``[K, 5]`` (x, y, angle, opening, jaw; frame px), K <= count, and
    counts {"drawn", "too_wide", "off_axis", "candidates"}."""
    stats = {"drawn": 0, "too_wide": 0, "off_axis": 0, "candidates": 0}
    rows, cols = np.nonzero(mask)
    if len(cols) < 20 or count <= 0:
        return np.zeros((0, 5)), stats
    k = DRAWS_PER_CANDIDATE * count
    stats["drawn"] = k
    pick = rng.integers(len(cols), size=k)
    cx, cy = cols[pick].astype(np.float64), rows[pick].astype(np.float64)
    angle = rng.uniform(-math.pi / 2, math.pi / 2, k)
    margin_m = rng.uniform(*MARGIN_M, k)
    ux, uy = np.cos(angle), -np.sin(angle)  # opening direction in the image (GUIDE §2)

    z = np.maximum(depth[rows[pick], cols[pick]], 1e-3)
    mpp = z * 0.5 * (1 / camera.fx + 1 / camera.fy)  # metres per pixel at the centre
    reach = int(math.ceil(config.gripper.max_opening / mpp.min())) + GAP_PX
    t = np.arange(-reach, reach + 1)
    line = mask_at(mask, cx[:, None] + t * ux[:, None], cy[:, None] + t * uy[:, None])
    csum = np.concatenate([np.zeros((k, 1), np.int64), np.cumsum(line, axis=1)], axis=1)
    free = (csum[:, GAP_PX:] - csum[:, :-GAP_PX]) == 0  # free[:, j]: line[j : j + GAP] empty
    right = free[:, reach + 1 :]
    left = free[:, : reach - GAP_PX + 1][:, ::-1]
    bounded = right.any(axis=1) & left.any(axis=1)
    t_hi = right.argmax(axis=1)
    t_lo = -left.argmax(axis=1)
    chord = (t_hi - t_lo + 1).astype(np.float64)
    shift = (t_lo + t_hi) / 2
    gx, gy = cx + shift * ux, cy + shift * uy
    opening = chord + 2 * margin_m / mpp
    wide = ~bounded | (opening * mpp > config.gripper.max_opening)
    stats["too_wide"] = int(wide.sum())

    # Outline normals at the chord's ends (the blurred mask's gradient points into the object).
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.5)
    grad_x = cv2.Sobel(soft, cv2.CV_32F, 1, 0, ksize=3)
    grad_y = cv2.Sobel(soft, cv2.CV_32F, 0, 1, ksize=3)
    h, w = mask.shape
    cos_limit = math.cos(math.radians(FRICTION_CONE_DEG))
    on_axis = np.ones(k, dtype=bool)
    for end, sign in ((t_hi, 1.0), (t_lo, -1.0)):
        ex = np.clip(np.rint(cx + end * ux).astype(np.int64), 0, w - 1)
        ey = np.clip(np.rint(cy + end * uy).astype(np.int64), 0, h - 1)
        nx, ny = -grad_x[ey, ex], -grad_y[ey, ex]  # outward normal
        norm = np.hypot(nx, ny)
        on_axis &= (norm > 1e-4) & (sign * (nx * ux + ny * uy) >= cos_limit * norm)
    stats["off_axis"] = int((~wide & ~on_axis).sum())

    jaw = config.gripper.finger_width / mpp
    good = np.flatnonzero(~wide & on_axis & mask_at(mask, gx, gy))
    kept: list[int] = []
    for i in good:
        if any(
            math.hypot(gx[j] - gx[i], gy[j] - gy[i]) < 0.4 * jaw[i]
            and axis_angle_gap(angle[j], angle[i]) < math.radians(20)
            for j in kept
        ):
            continue
        kept.append(i)
        if len(kept) == count:
            break
    out = np.stack([gx, gy, angle, opening, jaw], axis=1)[kept]
    stats["candidates"] = len(kept)
    return out.reshape(-1, 5), stats


def label_scene(
    world: World,
    gripper: Gripper,
    spec: SceneSpec,
    candidates: np.ndarray,
    depth: np.ndarray,
) -> tuple[np.ndarray, list[str]]:
    """Run every candidate on a fresh copy of the settled scene -> (the rows that succeeded
    ``[N, 5]``, each candidate's outcome: "success" or a failure reason)."""
    config = world.config
    poses = {body: world.pose(body) for body in world.objects}
    settled = [(world.objects[b], *poses[b]) for b in world.objects]
    camera = world.camera
    outcomes, kept = [], []
    for row in candidates:
        world.restore(spec, settled)
        grasp = grasp_to_world(row, depth, camera, config.gripper, config.motion)
        if grasp is None:
            outcomes.append("no_grasp")
            continue
        outcome = execute_grasp(world, gripper, grasp, config.motion)
        outcomes.append("success" if outcome.success else outcome.reason)
        if outcome.success:
            kept.append(row)
    world.restore(spec, settled)
    return np.asarray(kept, dtype=np.float64).reshape(-1, 5), outcomes
