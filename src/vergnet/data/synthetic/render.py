"""Rendering: one object's signed distances, heights and albedo; shading, cast shadow and camera.

``render_object`` rasterises an ``ObjectSpec`` at a ``Pose`` over its bounding box (signed
distance to the outline, height above the table, albedo, gloss). ``shade_object`` lights it
(lambertian on the height field plus a specular term) over a table image, ``cast_shadow`` darkens
what the object hides from the light, and ``camera_effects`` adds uneven illumination, white
balance, exposure, blur and sensor noise and quantises to 8 bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vergnet.data.synthetic.objects import ObjectSpec, Part


def _value_noise(grid: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Smooth noise in [0, 1]: bilinear (smoothstep) interpolation of a periodic random ``grid``."""
    n_y, n_x = grid.shape
    ix, iy = np.floor(fx), np.floor(fy)
    tx, ty = fx - ix, fy - iy
    tx, ty = tx * tx * (3 - 2 * tx), ty * ty * (3 - 2 * ty)
    x0, y0 = ix.astype(np.int64) % n_x, iy.astype(np.int64) % n_y
    x1, y1 = (x0 + 1) % n_x, (y0 + 1) % n_y
    top = grid[y0, x0] * (1 - tx) + grid[y0, x1] * tx
    bottom = grid[y1, x0] * (1 - tx) + grid[y1, x1] * tx
    return top * (1 - ty) + bottom * ty


def _part_frame(part: Part, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(part.rotation), math.sin(part.rotation)
    du, dv = u - part.center[0], v - part.center[1]
    return c * du + s * dv, -s * du + c * dv


def _part_sdf(part: Part, pu: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, float]:
    """Signed distance to the part's outline (px, negative inside) and its inradius (px)."""
    a, b = part.size
    if part.kind == "rect":
        r = min(part.corner, a, b)
        qx, qy = np.abs(pu) - (a - r), np.abs(pv) - (b - r)
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
        return outside + np.minimum(np.maximum(qx, qy), 0) - r, min(a, b)
    if part.kind == "ellipse":
        k = np.hypot(pu / a, pv / b)
        grad = np.hypot(pu / a**2, pv / b**2) / np.maximum(k, 1e-6)
        sdf = np.where(k > 1e-3, (k - 1) / np.maximum(grad, 1e-6), -min(a, b))
        return sdf, min(a, b)
    if part.kind == "ring":
        mid, half = (a + b) / 2, (b - a) / 2
        return np.abs(np.hypot(pu, pv) - mid) - half, half
    raise ValueError(f"unknown part kind {part.kind!r}")


def _part_height(part: Part, sdf: np.ndarray, inradius: float, pu: np.ndarray) -> np.ndarray:
    """Height above the table, metres, of the part's top (0 outside it)."""
    depth_in = -sdf
    if part.profile == "round":
        t = np.clip(depth_in / inradius, 0, 1)
        shape = np.sqrt(np.clip(1 - (1 - t) ** 2, 0, 1))
    else:
        shape = np.clip(depth_in / max(part.bevel, 0.5), 0, 1)
    height = part.height * shape
    if part.slope:
        height = height * np.clip(1 + part.slope * pu / max(part.size[0], 1.0), 0.3, None)
    return np.where(sdf < 0, height, 0.0)


def _part_albedo(part: Part, pu: np.ndarray, pv: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Colour (h, w, 3) in [0, 1] of the part's surface, textured in its own frame."""
    period = max(part.period, 2.0)
    if part.texture == "stripes":
        along = pu * math.cos(part.texture_angle) + pv * math.sin(part.texture_angle)
        weight = 0.5 + 0.5 * np.tanh(3 * np.sin(2 * math.pi * along / period))
    elif part.texture == "checks":
        weight = (np.floor(pu / period) + np.floor(pv / period)) % 2
    elif part.texture == "noise":
        weight = np.clip((_value_noise(noise, pu / period, pv / period) - 0.5) * 2.5 + 0.5, 0, 1)
    elif part.texture == "label":
        a, b = (part.size[1], part.size[1]) if part.kind == "ring" else part.size
        weight = ((np.abs(pu) < 0.55 * a) & (np.abs(pv) < 0.7 * b)).astype(np.float64)
    else:
        weight = np.zeros_like(pu)
    c1, c2 = np.float32(part.color), np.float32(part.color2)
    albedo = c1 * (1 - weight[..., None]) + c2 * weight[..., None]
    grain = _value_noise(noise, pu / 1.7 + 100.0, pv / 1.7 + 100.0) - 0.5  # surface grain
    return albedo * (1 + 0.12 * grain[..., None])


@dataclass
class Pose:
    """Where an object lies: centre (x, y) px, rotation (rad) and mirror (±1 on the v axis)."""

    x: float
    y: float
    rotation: float
    mirror: float


@dataclass
class RenderedObject:
    """An object rendered in the box ``rows`` x ``cols`` of the image (arrays of that box)."""

    rows: slice
    cols: slice
    sdf: np.ndarray  # px, negative inside the object
    height: np.ndarray  # m above the table
    albedo: np.ndarray  # (h, w, 3) in [0, 1]
    gloss: np.ndarray  # (h, w) specular strength


def render_object(
    spec: ObjectSpec, pose: Pose, image_shape: tuple[int, int], pad: float
) -> RenderedObject:
    """Rasterise ``spec`` at ``pose`` over its bounding box grown by ``pad`` px (clipped to the image)."""
    height_px, width_px = image_shape
    reach = spec.radius + pad + 2
    x0, x1 = max(int(pose.x - reach), 0), min(int(pose.x + reach) + 2, width_px)
    y0, y1 = max(int(pose.y - reach), 0), min(int(pose.y + reach) + 2, height_px)
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    dx, dy = xs - pose.x, ys - pose.y
    c, s = math.cos(pose.rotation), math.sin(pose.rotation)
    u, v = c * dx + s * dy, (-s * dx + c * dy) * pose.mirror
    noise = np.random.default_rng(spec.noise_seed).random((32, 32))
    best = np.full(u.shape, -np.inf, dtype=np.float32)
    sdf_min = np.full(u.shape, np.inf, dtype=np.float32)
    albedo = np.zeros((*u.shape, 3), dtype=np.float32)
    gloss = np.zeros(u.shape, dtype=np.float32)
    for part in spec.parts:
        pu, pv = _part_frame(part, u, v)
        sdf, inradius = _part_sdf(part, pu, pv)
        height = _part_height(part, sdf, inradius, pu)
        # Inside: the highest part shows (later parts win ties); outside: the nearest part, so
        # that anti-aliased edges blend with the right colour.
        key = np.where(sdf < 0, height, -1.0 - sdf)
        take = key >= best
        albedo[take] = _part_albedo(part, pu, pv, noise)[take]
        gloss[take] = part.gloss
        best = np.where(take, key, best)
        sdf_min = np.minimum(sdf_min, sdf)
    height = np.where(sdf_min < 0, np.maximum(best, 0.0), 0.0)
    return RenderedObject(slice(y0, y1), slice(x0, x1), sdf_min, height, albedo, gloss)


# --------------------------------------------------------------------------------------------
# Light, shading, cast shadow, camera
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Light:
    """A distant light: unit ``direction`` towards it (x right, y down, z up), ``elevation`` rad."""

    direction: tuple[float, float, float]
    elevation: float


def draw_light(rng: np.random.Generator) -> Light:
    """A light from any azimuth, 35-75 degrees above the table."""
    azimuth, elevation = (
        rng.uniform(0, 2 * math.pi),
        rng.uniform(math.radians(35), math.radians(75)),
    )
    # Python floats, not numpy scalars: they keep float32 arrays float32 (NEP 50).
    direction = (
        math.cos(elevation) * math.cos(azimuth),
        math.cos(elevation) * math.sin(azimuth),
        math.sin(elevation),
    )
    return Light(direction, elevation)


def shade_object(
    image: np.ndarray,
    obj: RenderedObject,
    height: np.ndarray,
    light: Light,
    ambient: float,
    px_m: float,
    shadow_len: float,
) -> tuple[np.ndarray, tuple[slice, slice]]:
    """Composite the lit object over ``image`` (H, W, 3) in place (anti-aliased by its sdf).

    Lambertian shading of the height field (in pixel units) plus a specular term; the flat table
    is lit to exactly 1. Returns (heights in px over ``box``, ``box``): the object's box grown by
    the shadow's length, what ``cast_shadow`` needs.
    """
    h, w = height.shape
    light = light.direction
    diffuse = (1 - ambient) / light[2]  # the flat table is lit to exactly 1
    # Heights in pixel units over the object's box grown by the shadow's length.
    grow = int(math.ceil(shadow_len)) + 4
    big = (
        slice(max(obj.rows.start - grow, 0), min(obj.rows.stop + grow, h)),
        slice(max(obj.cols.start - grow, 0), min(obj.cols.stop + grow, w)),
    )
    inner = (
        slice(obj.rows.start - big[0].start, obj.rows.stop - big[0].start),
        slice(obj.cols.start - big[1].start, obj.cols.stop - big[1].start),
    )
    heights_px = cv2.GaussianBlur(height[big] / np.float32(px_m), (0, 0), 0.7)
    height_px = heights_px[inner]
    slope_x = cv2.Sobel(height_px, cv2.CV_32F, 1, 0, ksize=3) / 8
    slope_y = cv2.Sobel(height_px, cv2.CV_32F, 0, 1, ksize=3) / 8
    # Walls seen from above are steep but foreshortened to a pixel or two: capping the slope at
    # 45 degrees keeps them from drawing a dark outline around every object (one side lit, one not).
    steep = np.maximum(np.hypot(slope_x, slope_y), 1.0)
    slope_x, slope_y = slope_x / steep, slope_y / steep
    norm = np.sqrt(slope_x**2 + slope_y**2 + 1)
    n_dot_l = (-slope_x * light[0] - slope_y * light[1] + light[2]) / norm
    halfway = [
        float(c) for c in np.add(light, (0, 0, 1)) / np.linalg.norm(np.add(light, (0, 0, 1)))
    ]
    n_dot_h = np.clip((-slope_x * halfway[0] - slope_y * halfway[1] + halfway[2]) / norm, 0, 1)
    lit = obj.albedo * (ambient + diffuse * np.clip(n_dot_l, 0, None))[..., None]
    lit += (obj.gloss * n_dot_h**24)[..., None]
    coverage = np.clip(0.5 - obj.sdf, 0, 1)[..., None]
    box = (obj.rows, obj.cols)
    image[box] = coverage * lit + (1 - coverage) * image[box]
    return heights_px, big


def cast_shadow(
    image: np.ndarray,
    heights_px: np.ndarray,
    big: tuple[slice, slice],
    light: Light,
    shadow_len: float,
    s: float,
    strength: float,
) -> None:
    """Darken ``image`` in place by up to ``strength`` where the object hides the light.

    A point is shadowed when the surface t px towards the light rises above the ray.
    """
    elevation, light = light.elevation, light.direction
    direction = [c / max(math.hypot(*light[:2]), 1e-6) for c in light[:2]]
    shadow = np.zeros_like(heights_px)
    for t in np.linspace(1, max(shadow_len, 1), int(min(max(shadow_len, 1), 24))):
        shift = np.float32([[1, 0, t * direction[0]], [0, 1, t * direction[1]]])
        ahead = cv2.warpAffine(
            heights_px, shift, heights_px.shape[::-1], flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR
        )
        rise = ahead - heights_px - np.float32(t * math.tan(elevation))
        shadow = np.maximum(shadow, np.clip(rise / 1.5, 0, 1))
    shadow = cv2.GaussianBlur(shadow, (0, 0), 1.5 * max(s, 0.5))
    image[big] *= (1 - np.float32(strength) * shadow)[..., None]


def camera_effects(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uneven illumination, white balance, exposure, blur, sensor noise -> (H, W, 3) uint8.

    ``image`` (H, W, 3) float32 radiance in about [0, 1] is modified in place. The illumination
    field is smooth, so it is computed at 1/8 resolution.
    """
    h, w = image.shape[:2]
    small = (max(h // 8, 2), max(w // 8, 2))
    ys, xs = (
        (g.astype(np.float32) + 0.5) / n - 0.5
        for g, n in zip(np.ogrid[0 : small[0], 0 : small[1]], small)
    )
    beta = rng.uniform(0, 2 * math.pi)
    ramp = (xs * math.cos(beta) + ys * math.sin(beta)) * 2
    radius2 = (xs**2 * w**2 + ys**2 * h**2) / ((w**2 + h**2) / 4)  # 1 in the corners
    illumination = 1 + rng.uniform(0, 0.2) * ramp - rng.uniform(0, 0.25) * radius2
    illumination = cv2.resize(illumination, (w, h), interpolation=cv2.INTER_LINEAR)
    tint = 1 + np.float32([1.0, rng.uniform(-0.3, 0.3), -1.0]) * rng.uniform(-0.05, 0.05)
    image *= illumination[..., None] * (tint * np.float32(rng.uniform(0.85, 1.08)))
    image = cv2.GaussianBlur(image, (0, 0), rng.uniform(0.4, 0.9))
    image += np.float32(rng.uniform(0.004, 0.012)) * rng.standard_normal(
        (h, w, 1), dtype=np.float32
    )
    image *= 255
    image += 0.5  # round to nearest on the cast below
    return np.clip(image, 0, 255, out=image).astype(np.uint8)
