"""Camera frames -> network inputs with numpy and OpenCV only: the robot path's preprocessing.

What the camera gives is checked first (``check_rgb``, ``check_depth``, ``split_batch``): anything
that cannot be answered is a ``ValueError`` that names the problem and what to pass. Then one
frame is cropped and normalised exactly as evaluation does it (``prepare``).

Depth units: "m", "cm" or "mm", or "auto", which classifies the median valid depth against the
ranges a tabletop 0.1-3 m from the camera gives in each unit (m 0.1-3, cm 10-300, mm 100-3000)
and refuses what fits none, or both cm and mm (100-300), instead of guessing. An explicit unit is
trusted within 0.02-10 m (a wider net for unusual set-ups) and refused outside it.

Frames: each side at least ``MIN_FRAME_SIDE`` (16) px and at least half the crop window (else the
network sees more mirrored border than frame); an explicit crop centre must lie in the frame. Where the
crop window reaches past the frame edge, ``valid`` marks the input pixels that lie in the frame:
the decoders pick peaks only there, so every grasp centre lies inside the frame.

The pixel work itself (depth inpainting, the table-plane foreground, the label-free crop centre,
the warp, the channel normalisation) is ``vergnet.imaging``'s, shared with the data pipeline;
only the crop matrix is written again here in numpy (``vergnet.data.preprocess`` builds it with
torch, which the ONNX backend runs without), and tests/test_robot_path.py checks the two give the
same network input bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from vergnet.imaging import (  # noqa: F401  (re-exported for the detector)
    LABEL_FREE_CROPS,
    MODALITY_CHANNELS,
    inpaint_depth,
    invalid_depth,
    label_free_center,
    stack_channels,
    warp,
)

DEPTH_UNITS = ("m", "cm", "mm", "auto")
UNIT_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNIT_DIVISOR = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
AUTO_RANGE_M = (0.1, 3.0)  # tabletop depths "auto" accepts (median valid depth, metres)
EXPLICIT_RANGE_M = (0.02, 10.0)  # what an explicitly stated unit may give
MIN_FRAME_SIDE = 16  # px: the smallest network input
MIN_CROP_COVER = 0.5  # a frame side must cover at least this fraction of the crop window


# --------------------------------------------------------------------------------------------
# Checking what the camera gave us
# --------------------------------------------------------------------------------------------


def as_array(value, name: str) -> np.ndarray:
    """A numpy array of ``value`` (a torch tensor too: moved to the CPU without importing torch)."""
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # a torch.Tensor
        value = value.detach().cpu().numpy()
    array = np.asarray(value)
    if array.dtype == object:
        raise ValueError(f"{name} must be a numeric array, got ragged or object data")
    return array


def check_rgb(rgb, where: str = "rgb") -> np.ndarray:
    """(H, W, 3) uint8 or float in [0, 1] -> float32 in [0, 1]; clear ValueError otherwise."""
    rgb = as_array(rgb, where)
    if rgb.size == 0:
        raise ValueError(f"{where} is empty (shape {rgb.shape})")
    if rgb.ndim == 2:
        raise ValueError(
            f"{where} must be a colour image (H, W, 3), got a 2-D array {rgb.shape} "
            "(grey image? use np.repeat(image[..., None], 3, axis=2))"
        )
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        hint = ""
        if rgb.ndim == 3 and rgb.shape[2] == 4:
            hint = " (RGBA? drop the alpha channel: rgb[..., :3])"
        elif rgb.ndim == 3 and rgb.shape[0] == 3:
            hint = " (channel-first? use rgb.transpose(1, 2, 0))"
        raise ValueError(f"{where} must be (H, W, 3) in R, G, B order, got shape {rgb.shape}{hint}")
    if rgb.dtype == np.uint8:
        return rgb.astype(np.float32) / 255.0
    if not np.issubdtype(rgb.dtype, np.floating):
        raise ValueError(
            f"{where} must be uint8 (0-255) or float in [0, 1], got dtype {rgb.dtype} "
            "(16-bit? divide by 65535.0)"
        )
    finite = np.isfinite(rgb)
    if not finite.all():
        raise ValueError(f"{where} has {int((~finite).sum())} NaN / inf pixel values")
    low, high = float(rgb.min()), float(rgb.max())
    if low < -1e-3 or high > 1.0 + 1e-3:
        raise ValueError(
            f"float {where} must be in [0, 1], got values in [{low:.3g}, {high:.3g}] "
            "(0-255 values? pass uint8 or divide by 255)"
        )
    return np.clip(rgb.astype(np.float32), 0.0, 1.0)


def units_for(median: float, range_m: tuple[float, float] = AUTO_RANGE_M) -> list[str]:
    """The units in which a median depth ``median`` lies in ``range_m`` metres."""
    low, high = range_m
    return [u for u, s in UNIT_METRES.items() if low <= median * s <= high]


def depth_unit_of(median: float, where: str = "depth", dtype=None) -> str:
    """For depth_unit "auto": the one unit in which ``median`` (the median valid depth) is a
    0.1-3 m tabletop; ValueError when it is one in none or in two (cm and mm, 100-300)."""
    units = units_for(median)
    if len(units) == 1:
        return units[0]
    ranges = ", ".join(
        f"{u} {AUTO_RANGE_M[0] / s:g}-{AUTO_RANGE_M[1] / s:g}" for u, s in UNIT_METRES.items()
    )
    hint = (
        " (integer frames are usually millimetres)"
        if dtype is not None and dtype.kind in "ui"
        else ""
    )
    if units:
        raise ValueError(
            f"{where}: median depth {median:.4g} is ambiguous for depth_unit='auto': it is a "
            f"tabletop in {' or '.join(units)} ({ranges} for 0.1-3 m); pass depth_unit="
            f"{' or '.join(repr(u) for u in units)}{hint}"
        )
    raise ValueError(
        f"{where}: median depth {median:.4g} fits no unit of a tabletop 0.1-3 m away ({ranges}); "
        f"pass depth_unit='m', 'cm' or 'mm' explicitly{hint}"
    )


def check_depth(depth, depth_unit: str = "m", where: str = "depth") -> np.ndarray:
    """(H, W) [or (H, W, 1)] depth in ``depth_unit`` -> float32 metres, holes inpainted.

    Holes are pixels <= 0; NaN / inf pixels, an all-hole frame, a multi-channel or non-numeric
    array, or values whose scale contradicts ``depth_unit`` (see the module docstring) raise
    ValueError.
    """
    if depth_unit not in DEPTH_UNITS:
        raise ValueError(f"depth_unit must be one of {DEPTH_UNITS}, got {depth_unit!r}")
    depth = as_array(depth, where)
    if depth.size == 0:
        raise ValueError(f"{where} is empty (shape {depth.shape})")
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        hint = ""
        if depth.ndim == 3 and depth.shape[2] in (2, 3, 4):
            hint = (
                f" with {depth.shape[2]} channels (a colour or colourised depth image? pass the "
                "raw single-channel depth frame, e.g. depth[..., 0] if the channels are equal)"
            )
        raise ValueError(
            f"{where} must be a single-channel (H, W) image, got shape {depth.shape}{hint}"
        )
    if depth.dtype == np.bool_ or not (
        np.issubdtype(depth.dtype, np.floating) or np.issubdtype(depth.dtype, np.integer)
    ):
        raise ValueError(f"{where} must be a float or integer array, got dtype {depth.dtype}")
    dtype = depth.dtype
    depth = depth.astype(np.float32)
    bad = ~np.isfinite(depth)
    if bad.any():
        raise ValueError(
            f"{where} has {int(bad.sum())} NaN / inf pixels of {depth.size}: mark holes as 0 "
            "(np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0)) to have them inpainted"
        )
    holes = invalid_depth(depth)
    if holes.all():
        raise ValueError(f"{where} has no valid pixel: all {depth.size} are zero or negative")
    median = float(np.median(depth[~holes]))
    unit = depth_unit_of(median, where, dtype) if depth_unit == "auto" else depth_unit
    metres = median * UNIT_METRES[unit]
    if not EXPLICIT_RANGE_M[0] <= metres <= EXPLICIT_RANGE_M[1]:
        likely = units_for(median)
        hint = f": {' or '.join(likely)}? pass depth_unit={likely[0]!r}" if likely else ""
        raise ValueError(
            f"{where}: median depth {median:.4g} {unit} = {metres:.4g} m is no tabletop "
            f"({EXPLICIT_RANGE_M[0]:g}-{EXPLICIT_RANGE_M[1]:g} m){hint}"
        )
    if unit != "m":
        depth = depth / UNIT_DIVISOR[unit]
    return inpaint_depth(depth) if holes.any() else depth


def check_mask(mask, shape: tuple[int, int], where: str) -> np.ndarray | None:
    """None, or an (H, W) mask of the frame's ``shape`` -> bool; ValueError otherwise."""
    if mask is None:
        return None
    mask = as_array(mask, where)
    if mask.ndim == 3 and mask.shape[2] == 1:
        mask = mask[:, :, 0]
    if mask.shape != tuple(shape):
        raise ValueError(f"{where} has shape {mask.shape}, the frame is {tuple(shape)} (H, W)")
    return mask.astype(bool)


def split_batch(value, name: str, frame_ndim: int) -> tuple[list | None, bool]:
    """A frame or a batch (list, or array with a leading batch axis) -> (frames, batched).

    ``frame_ndim``: 3 for RGB (H, W, 3), 2 for depth and masks (H, W). A trailing axis of 1 to 4
    on a 3-D depth / mask array is a channel axis (no frame is 4 px wide), never a batch: such an
    array is one frame, which the frame check then accepts (1 channel) or refuses.
    """
    if value is None:
        return None, False
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError(f"{name}: empty batch")
        return list(value), True
    array = as_array(value, name)
    channel_axis = frame_ndim == 2 and array.ndim == 3 and array.shape[-1] <= 4
    ndim = array.ndim - (1 if frame_ndim == 2 and array.ndim == 4 and array.shape[-1] == 1 else 0)
    if ndim == frame_ndim + 1 and not channel_axis:
        if array.shape[0] == 0:
            raise ValueError(f"{name}: empty batch (shape {array.shape})")
        return list(array), True
    return [array], False


def describe(frames: list, batched: bool) -> str:
    """ "one frame (480, 640, 3)" or "a batch of 2 frames" for error messages."""
    if not batched:
        return f"one frame {tuple(np.shape(frames[0]))}"
    return f"a batch of {len(frames)} frame{'s' if len(frames) != 1 else ''}"


def check_frame_size(shape: tuple[int, int], crop_size: float | None, where: str = "") -> None:
    """Refuse frames the network cannot answer for: a side under ``MIN_FRAME_SIDE`` px, or under
    ``MIN_CROP_COVER`` of the crop window (``crop_size`` frame px; None = the shorter side,
    which always fits): the network would see more mirrored border than frame."""
    h, w = shape
    prefix = f"{where}: " if where else ""
    if min(h, w) < MIN_FRAME_SIDE:
        raise ValueError(
            f"{prefix}the frame is {h}x{w} (H x W); frames need at least {MIN_FRAME_SIDE} px on "
            "each side"
        )
    if crop_size is not None and min(h, w) < MIN_CROP_COVER * crop_size:
        raise ValueError(
            f"{prefix}the frame is {h}x{w} (H x W), less than half the checkpoint's "
            f"{crop_size:g} px crop window: the network would see more mirrored border than "
            f"frame. Pass frames of at least {math.ceil(MIN_CROP_COVER * crop_size)} px (better "
            f"{math.ceil(crop_size)}) on each side, at the training camera's resolution"
        )


def check_center(center: tuple[float, float], shape: tuple[int, int], where: str = "") -> None:
    """Refuse a crop centre (x, y) outside the frame [0, W - 1] x [0, H - 1]."""
    h, w = shape
    x, y = center
    if not (0.0 <= x <= w - 1 and 0.0 <= y <= h - 1):
        prefix = f"{where}: " if where else ""
        raise ValueError(
            f"{prefix}crop centre ({x:g}, {y:g}) lies outside the {h}x{w} (H x W) frame: pass a "
            f"centre with 0 <= x <= {w - 1} and 0 <= y <= {h - 1}, or crop='image_center'"
        )


def resolve_crop(crop) -> str | tuple[float, float]:
    """A crop setting: "image_center" | "mask_center" | (x, y) frame px; ValueError otherwise."""
    if isinstance(crop, str):
        if crop == "gt_center":
            raise ValueError(
                "crop='gt_center' needs ground-truth grasps, which inference does not have: "
                "use 'image_center', 'mask_center' or an (x, y) centre"
            )
        if crop not in LABEL_FREE_CROPS:
            raise ValueError(f"crop must be one of {LABEL_FREE_CROPS} or (x, y), got {crop!r}")
        return crop
    try:
        x, y = (float(c) for c in crop)
    except (TypeError, ValueError):
        raise ValueError(
            f"crop must be one of {LABEL_FREE_CROPS} or (x, y), got {crop!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"crop centre must be finite, got {crop!r}")
    return x, y


# --------------------------------------------------------------------------------------------
# Crop (as vergnet.data.preprocess, in numpy)
# --------------------------------------------------------------------------------------------


def crop_matrix(center: tuple[float, float], crop_size: float, output_size: int) -> np.ndarray:
    """``M`` (2, 3) float64: frame pixel (x, y, 1) -> input pixel of an ``output_size`` square.

    M = [[k, 0, (S - 1) / 2 - k cx], [0, k, (S - 1) / 2 - k cy]], k = S / crop_size: the window of
    ``crop_size`` frame px centred on ``center`` (x, y), resized to S = ``output_size``.
    """
    k = output_size / (crop_size * 1.0)
    half = (output_size - 1) / 2
    cx, cy = float(center[0]), float(center[1])
    return np.array([[k, 0.0, half - k * cx], [0.0, k, half - k * cy]], dtype=np.float64)


def invert_affine(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a (2, 3) affine matrix (network-input pixels -> frame pixels)."""
    full = np.vstack((np.asarray(matrix, np.float64), [0.0, 0.0, 1.0]))
    return np.linalg.inv(full)[:2]


def valid_pixels(matrix: np.ndarray, size: int, shape: tuple[int, int]) -> np.ndarray:
    """(size, size) bool: the input pixels whose frame position lies in [0, W - 1] x [0, H - 1]
    (the rest of the crop window is mirrored border)."""
    inv = invert_affine(matrix)
    u = np.arange(size, dtype=np.float64)
    x = inv[0, 0] * u[None, :] + inv[0, 1] * u[:, None] + inv[0, 2]
    y = inv[1, 0] * u[None, :] + inv[1, 1] * u[:, None] + inv[1, 2]
    h, w = shape
    eps = 1e-9  # a pixel centre on the frame edge is inside
    return (x >= -eps) & (x <= w - 1 + eps) & (y >= -eps) & (y <= h - 1 + eps)


def prepare(
    rgb: np.ndarray,
    depth: np.ndarray,
    matrix: np.ndarray,
    size: int,
    modality: str,
) -> dict[str, np.ndarray]:
    """Warp one checked frame (rgb (H, W, 3) float32 [0, 1], depth (H, W) float32 metres) with
    ``matrix`` -> {"x": (C, S, S) float32 network input, "rgb": (3, S, S) float32 [0, 1] (what
    the enhancement head works on)}."""
    rgb_w = np.clip(warp(rgb.astype(np.float32), matrix, size), 0.0, 1.0)
    depth_w = warp(depth.astype(np.float32), matrix, size)
    return {
        "x": stack_channels(rgb_w, depth_w, modality),
        "rgb": np.ascontiguousarray(rgb_w.transpose(2, 0, 1)),
    }
