"""A pinhole RGB-D camera for pybullet: intrinsics, pose, rendering, pixel <-> world, depth noise.

Conventions. World: z up, the table top at z = 0. Camera frame (OpenCV): x right, y down, z
forward along the optical axis. Pixels: ``u`` column and ``v`` row with integer values at pixel
centres (the project's convention: the image centre is ((W - 1) / 2, (H - 1) / 2)).

    u = fx * Xc / Zc + cx,   v = fy * Yc / Zc + cy          (Xc, Yc, Zc) = R^T (P - eye)

pybullet wants OpenGL matrices: the view matrix maps the world to a camera with y up and z
backward (``diag(1, -1, -1)`` times ours), the projection matrix is built here from the
intrinsics (so fx != fy and an off-centre principal point work too) rather than from a field of
view. The depth buffer ``d`` in [0, 1] is non-linear; metric depth along the optical axis is
``z = far * near / (far - (far - near) * d)`` (exact for this projection). Both matrices are
passed to ``getCameraImage`` as column-major 16-float lists, as OpenGL stores them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from vergnet.sim.config import CameraConfig

TINY_RENDERER_OFFSET = (0.5, -0.5)  # (u, v) px: where ER_TINY_RENDERER draws a point, less ours


@dataclass(frozen=True)
class Light:
    """One scene's light for ER_TINY_RENDERER (coefficients multiply the object colours)."""

    direction: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float
    shadow: bool = True

    def dimmed(self, level: float) -> Light:
        """The same light at ``level`` of its intensity (every coefficient scaled)."""
        return Light(
            self.direction,
            self.ambient * level,
            self.diffuse * level,
            self.specular * level,
            self.shadow,
        )

    def to_dict(self) -> dict:
        return {
            "direction": list(self.direction),
            "ambient": self.ambient,
            "diffuse": self.diffuse,
            "specular": self.specular,
            "shadow": self.shadow,
        }


@dataclass
class Frame:
    """One rendered frame: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres along the
    optical axis (the exact depth, no sensor noise), ``segmentation`` (H, W) int32 pybullet body
    ids (-1 where nothing was drawn)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray

    def mask(self, body: int) -> np.ndarray:
        """(H, W) bool: the pixels showing ``body``."""
        return self.segmentation == body


class Camera:
    """A camera at ``eye`` looking at ``target`` (world points, m) with ``config``'s intrinsics.

    The image's up direction is the world +y axis projected into the image plane (+y must not be
    parallel to the optical axis's horizontal component; any tilt below 90 degrees is fine).
    """

    def __init__(self, config: CameraConfig, eye, target=(0.0, 0.0, 0.0)):
        self.config = config
        self.width, self.height = int(config.width), int(config.height)
        self.fx, self.fy = float(config.fx), float(config.fy)
        self.cx = (self.width - 1) / 2 if config.cx is None else float(config.cx)
        self.cy = (self.height - 1) / 2 if config.cy is None else float(config.cy)
        self.near, self.far = float(config.near), float(config.far)
        self.eye = np.asarray(eye, dtype=np.float64)
        self.target = np.asarray(target, dtype=np.float64)
        z = self.target - self.eye
        z /= np.linalg.norm(z)
        up = np.array([0.0, 1.0, 0.0])
        y = -(up - (up @ z) * z)  # image rows grow downward: y is the world's up, negated
        if np.linalg.norm(y) < 1e-9:
            raise ValueError("camera: the optical axis is parallel to the world +y axis")
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
        self.rotation = np.stack([x, y, z], axis=1)  # world_from_camera: columns x, y, z

    @classmethod
    def looking_down(cls, config: CameraConfig, distance: float, tilt_deg: float = 0.0) -> Camera:
        """``distance`` m from the table centre along the optical axis, leaning ``tilt_deg``
        forward (the camera moves towards -y and looks back at the centre)."""
        tilt = math.radians(tilt_deg)
        eye = (0.0, -distance * math.sin(tilt), distance * math.cos(tilt))
        return cls(config, eye)

    # --- matrices ---------------------------------------------------------------------------

    @property
    def intrinsics(self) -> np.ndarray:
        """K, (3, 3) float64."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def view_matrix(self) -> list[float]:
        """OpenGL view matrix (world -> camera with y up, z backward), column-major."""
        flip = np.diag([1.0, -1.0, -1.0])
        view = np.eye(4)
        view[:3, :3] = flip @ self.rotation.T
        view[:3, 3] = -flip @ self.rotation.T @ self.eye
        return view.T.reshape(-1).tolist()

    def projection_matrix(self, renderer_offset=TINY_RENDERER_OFFSET) -> list[float]:
        """OpenGL projection matrix from the intrinsics (see the module docstring), column-major.

        Pixel edges: the left edge of column 0 is at u = -0.5, the right edge of the last column
        at u = W - 0.5; row 0 is the top of the image. ``renderer_offset`` (u, v) px: the
        renderer's own sampling offset, compensated ((0, 0): the plain OpenGL matrix).
        """
        w, h, n, f = self.width, self.height, self.near, self.far
        du, dv = renderer_offset
        proj = np.zeros((4, 4))
        proj[0, 0] = 2 * self.fx / w
        proj[0, 2] = 1 - 2 * (self.cx - du + 0.5) / w
        proj[1, 1] = 2 * self.fy / h
        proj[1, 2] = 2 * (self.cy - dv + 0.5) / h - 1
        proj[2, 2] = -(f + n) / (f - n)
        proj[2, 3] = -2 * f * n / (f - n)
        proj[3, 2] = -1.0
        return proj.T.reshape(-1).tolist()

    # --- geometry ---------------------------------------------------------------------------

    def to_camera(self, points) -> np.ndarray:
        """World points (..., 3) -> camera frame (..., 3)."""
        return (np.asarray(points, dtype=np.float64) - self.eye) @ self.rotation

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) -> (pixels (..., 2) as (u, v), depth (...) along the axis, m)."""
        pc = self.to_camera(points)
        z = pc[..., 2]
        uv = np.stack([self.fx * pc[..., 0] / z + self.cx, self.fy * pc[..., 1] / z + self.cy], -1)
        return uv, z

    def deproject(self, uv, depth) -> np.ndarray:
        """Pixels (..., 2) (u, v) and depth along the axis (...) m -> world points (..., 3)."""
        uv = np.asarray(uv, dtype=np.float64)
        z = np.asarray(depth, dtype=np.float64)
        pc = np.stack(
            [(uv[..., 0] - self.cx) * z / self.fx, (uv[..., 1] - self.cy) * z / self.fy, z], -1
        )
        return pc @ self.rotation.T + self.eye

    def metres_per_pixel(self, depth: float) -> float:
        """Size of one pixel on a fronto-parallel surface at ``depth`` m (mean of x and y)."""
        return depth * 0.5 * (1 / self.fx + 1 / self.fy)

    def buffer_to_depth(self, buffer: np.ndarray) -> np.ndarray:
        """pybullet's depth buffer in [0, 1] -> metres along the optical axis (float32)."""
        d = np.asarray(buffer, dtype=np.float64)
        return (self.far * self.near / (self.far - (self.far - self.near) * d)).astype(np.float32)

    # --- rendering --------------------------------------------------------------------------

    def render(self, client: int, light: Light) -> Frame:
        """Render with pybullet's CPU renderer (``ER_TINY_RENDERER``) under ``light``."""
        _, _, rgba, depth, seg = p.getCameraImage(
            self.width,
            self.height,
            viewMatrix=self.view_matrix(),
            projectionMatrix=self.projection_matrix(),
            renderer=p.ER_TINY_RENDERER,
            lightDirection=list(light.direction),
            lightColor=[1.0, 1.0, 1.0],
            lightDistance=2.0,
            shadow=int(light.shadow),
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            physicsClientId=client,
        )
        shape = (self.height, self.width)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4)[..., :3].copy()
        depth_m = self.buffer_to_depth(np.asarray(depth, dtype=np.float32).reshape(shape))
        segmentation = np.asarray(seg, dtype=np.int32).reshape(shape)
        return Frame(rgb=rgb, depth=depth_m, segmentation=segmentation)

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "eye": self.eye.tolist(),
            "target": self.target.tolist(),
        }


def sensor_depth(depth: np.ndarray, config: CameraConfig, rng: np.random.Generator) -> np.ndarray:
    """A structured-light sensor's view of the exact ``depth`` (H, W) m -> float32, holes = 0.

    Gaussian noise with std ``noise_std_at_1m * z^2`` (the error of triangulation grows with the
    square of the distance), quantisation to ``quantization`` m, holes where the depth jumps by
    more than ``edge_jump`` m between neighbours (the projector's pattern breaks at edges; widened
    by ``edge_hole_px``) and a random ``dropout`` fraction of pixels. ``depth_noise=false``
    returns the exact depth.
    """
    depth = np.asarray(depth, dtype=np.float32)
    if not config.depth_noise:
        return depth.copy()
    noisy = depth + rng.standard_normal(depth.shape).astype(np.float32) * (
        config.noise_std_at_1m * depth**2
    )
    q = config.quantization
    noisy = (np.round(noisy / q) * q).astype(np.float32)
    jump = np.zeros(depth.shape, dtype=bool)
    if config.edge_jump > 0:
        jump[:, 1:] |= np.abs(np.diff(depth, axis=1)) > config.edge_jump
        jump[1:, :] |= np.abs(np.diff(depth, axis=0)) > config.edge_jump
        if config.edge_hole_px > 0 and jump.any():
            size = 2 * int(config.edge_hole_px) + 1
            jump = cv2.dilate(jump.astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    holes = jump | (rng.random(depth.shape) < config.dropout)
    noisy[holes] = 0.0
    return noisy
