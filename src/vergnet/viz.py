"""Drawing: grasp rectangles, colour-mapped maps with colour bars, grids (the one place).

The evaluation panels built from these (Fig. 4, 7/8, the threshold heatmap) are in
``vergnet.panels``.

Everything returns ``uint8`` RGB arrays ``(H, W, 3)``; inputs may be numpy arrays or torch tensors
(on any device), float in [0, 1] or uint8, ``(H, W)``, ``(H, W, 1|3)`` or channel-first
``(1|3, H, W)``. Only OpenCV is needed (no matplotlib). ``save_png`` converts to OpenCV's BGR.

One colour convention everywhere (dataset previews, evaluation panels, wandb):

- ground truth: green opening edges with yellow jaw edges (where the fingers are), thin;
- prediction: magenta, drawn ON TOP of the ground truth and thicker (its jaw edges thicker still);
- negative rectangles (dataset previews): red;
- non-finite pixels (NaN / inf) of images and maps: white, counted in the tile's label.

Drawing never passes a non-finite or absurd value to OpenCV (issue 10 #4: an exploded network
output of ~7e11 px once killed a panel with an unrelated cv2 error). Rectangles with a NaN / inf
value, or a centre, opening or jaw beyond ``MAX_COORD`` px, are skipped; the panels count them in
their title ("skipped 3 predicted rectangles ..."), ``drawable_grasps`` returns the count.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np
import torch

from vergnet.grasp import grasps_to_corners

log = logging.getLogger(__name__)

GREEN = (0, 200, 0)
RED = (230, 0, 0)
YELLOW = (255, 220, 0)
MAGENTA = (255, 0, 255)
WHITE = (255, 255, 255)
GT_COLOR, GT_JAW_COLOR = GREEN, YELLOW  # as in docs/figures/samples.jpg
PRED_COLOR = MAGENTA
NEGATIVE_COLOR = RED
NONFINITE_COLOR = WHITE  # in no colour map used here (viridis, jet, hsv)
MAX_COORD = 1e6  # px: rectangles beyond this are not drawn (cv2 needs int32 fixed-point corners)
DEFAULT_TILE = 320  # px: the long side of each panel tile
COLORMAPS = {"viridis": cv2.COLORMAP_VIRIDIS, "hsv": cv2.COLORMAP_HSV, "jet": cv2.COLORMAP_JET}
_SUBPIXEL = 4  # cv2 drawing shift: corners are placed to 1/16 px
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _numpy(array) -> np.ndarray:
    if isinstance(array, torch.Tensor):
        return array.detach().to("cpu").numpy()
    return np.asarray(array)


def _to_uint8(image) -> tuple[np.ndarray, int]:
    """``to_uint8`` and the number of pixels with a non-finite value (marked NONFINITE_COLOR)."""
    array = _numpy(image)
    if array.ndim == 3 and array.shape[0] in (1, 3) and array.shape[-1] not in (1, 3):
        array = np.moveaxis(array, 0, -1)
    if array.ndim == 3 and array.shape[-1] == 1:
        array = array[..., 0]
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=-1)
    if array.ndim != 3 or array.shape[-1] != 3:
        raise ValueError(
            f"expected an (H, W), (H, W, 3) or (3, H, W) image, got shape {array.shape}"
        )
    if array.dtype == np.uint8:
        return np.ascontiguousarray(array).copy(), 0
    if array.dtype == np.bool_:
        return array.astype(np.uint8) * 255, 0
    if not np.issubdtype(array.dtype, np.floating):
        raise ValueError(f"expected a float image in [0, 1] or uint8, got dtype {array.dtype}")
    array = array.astype(np.float32)
    bad = ~np.isfinite(array).all(axis=-1)
    out = np.clip(np.rint(np.nan_to_num(array, nan=0.0, posinf=1.0, neginf=0.0) * 255), 0, 255)
    out = np.ascontiguousarray(out.astype(np.uint8))
    out[bad] = NONFINITE_COLOR
    return out, int(bad.sum())


def to_uint8(image) -> np.ndarray:
    """An image -> ``(H, W, 3)`` uint8 RGB (a copy).

    Accepts float (values in [0, 1], clipped) or uint8, shaped ``(H, W)``, ``(H, W, 1)``,
    ``(H, W, 3)`` or channel-first ``(1, H, W)`` / ``(3, H, W)``; numpy or torch. Pixels with a
    NaN / inf channel are painted ``NONFINITE_COLOR``.
    """
    return _to_uint8(image)[0]


# --------------------------------------------------------------------------------------------
# Grasp rectangles


def _grasp_rows(grasps) -> torch.Tensor:
    rows = torch.as_tensor(_numpy(grasps), dtype=torch.float64)
    if rows.ndim == 1:
        rows = rows[None]
    if rows.ndim != 2 or (rows.shape[0] and rows.shape[1] != 5):
        raise ValueError(
            f"grasps must be [N, 5] (x, y, angle, opening, jaw), got {tuple(rows.shape)}"
        )
    return rows.reshape(-1, 5)


def drawable_grasps(grasps) -> tuple[torch.Tensor, int]:
    """(the rows that can be drawn ``Tensor[K, 5]`` float64, how many were skipped).

    A row is skipped when any value is NaN / inf, or its centre, opening or jaw is beyond
    ``MAX_COORD`` px in absolute value.
    """
    rows = _grasp_rows(grasps)
    ok = torch.isfinite(rows).all(dim=1) & (rows[:, [0, 1, 3, 4]].abs() <= MAX_COORD).all(dim=1)
    return rows[ok], int((~ok).sum())


def scale_grasps(grasps, factor: float) -> torch.Tensor:
    """Rows in the pixels of an image resized by ``factor`` (pixel centres at integers)."""
    rows = _grasp_rows(grasps).clone()
    rows[:, :2] = (rows[:, :2] + 0.5) * factor - 0.5
    rows[:, 3:] = rows[:, 3:] * factor
    return rows


def draw_grasps(
    image,
    grasps,
    color: tuple[int, int, int] = (0, 255, 0),
    thickness: int = 1,
    jaw_color: tuple[int, int, int] | None = None,
) -> np.ndarray:
    """Draw grasp rectangles on a copy of ``image`` -> ``(H, W, 3)`` uint8 RGB.

    ``grasps``: ``[N, 5]`` rows (x, y, angle, opening, jaw), Tensor or ndarray. The opening edges
    (p0->p1, p2->p3) are drawn in ``color``; the jaw edges (p1->p2, p3->p0), where the fingers
    are, in ``jaw_color`` (default: ``color``, one pixel thicker). Rows ``drawable_grasps``
    rejects are skipped (and logged).
    """
    canvas = to_uint8(image)
    rows, skipped = drawable_grasps(grasps)
    if skipped:
        log.warning(f"draw_grasps: skipped {skipped} non-finite or absurd rectangle(s)")
    if rows.shape[0] == 0:
        return canvas
    corners = grasps_to_corners(rows).numpy()
    fixed = np.rint(corners * (1 << _SUBPIXEL)).astype(np.int64)
    jaw_thickness = thickness if jaw_color is not None else thickness + 1
    jaw_color = color if jaw_color is None else jaw_color
    for rect in fixed:
        for (i, j), col, width in (
            ((0, 1), color, thickness),
            ((2, 3), color, thickness),
            ((1, 2), jaw_color, jaw_thickness),
            ((3, 0), jaw_color, jaw_thickness),
        ):
            p, q = tuple(map(int, rect[i])), tuple(map(int, rect[j]))
            cv2.line(canvas, p, q, col, width, cv2.LINE_8, _SUBPIXEL)
    return canvas


def draw_truth_and_prediction(image, preds, targets, thickness: int = 1) -> np.ndarray:
    """The convention: ground truth (green, yellow jaws, ``thickness``) under the predictions
    (magenta, ``thickness + 1``, jaws ``thickness + 2``) -> uint8 RGB."""
    canvas = draw_grasps(image, targets, GT_COLOR, thickness, jaw_color=GT_JAW_COLOR)
    return draw_grasps(canvas, preds, PRED_COLOR, thickness + 1)


# --------------------------------------------------------------------------------------------
# Maps and colour bars


def _map2d(map2d) -> np.ndarray:
    array = _numpy(map2d).astype(np.float64)
    while array.ndim > 2 and array.shape[0] == 1:  # (1, H, W), (1, 1, H, W)
        array = array[0]
    if array.ndim == 3 and array.shape[-1] == 1:  # (H, W, 1)
        array = array[..., 0]
    if array.ndim != 2:
        raise ValueError(f"expected a 2-D map, got shape {_numpy(map2d).shape}")
    return array


def _finite_range(array: np.ndarray, default=(0.0, 1.0)) -> tuple[float, float]:
    finite = array[np.isfinite(array)]
    return (float(finite.min()), float(finite.max())) if finite.size else default


def colorize(
    map2d, vmin: float | None = None, vmax: float | None = None, cmap: str = "viridis"
) -> np.ndarray:
    """A 2-D map -> ``(H, W, 3)`` uint8 RGB through an OpenCV colour map.

    ``map2d``: ``(H, W)`` (or ``(1, H, W)`` / ``(H, W, 1)``), numpy or torch. Values are scaled from
    [vmin, vmax] (default: the finite min / max) to the colour map's range and clipped; NaN / inf
    pixels are painted ``NONFINITE_COLOR``. ``cmap``: "viridis", "hsv" (cyclic, for angles), "jet".
    """
    if cmap not in COLORMAPS:
        raise ValueError(f"cmap must be one of {sorted(COLORMAPS)}, got {cmap!r}")
    array = _map2d(map2d)
    finite = np.isfinite(array)
    low, high = _finite_range(array)
    low = low if vmin is None else float(vmin)
    high = high if vmax is None else float(vmax)
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"colorize: the range must be finite, got [{low}, {high}]")
    span = high - low if high > low else 1.0
    with np.errstate(over="ignore", invalid="ignore"):  # a +-1e308 range overflows the span
        scaled = np.nan_to_num((np.where(finite, array, low) - low) / span, nan=0.0)
    index = np.rint(np.clip(scaled, 0.0, 1.0) * 255).astype(np.uint8)
    rgb = cv2.cvtColor(cv2.applyColorMap(index, COLORMAPS[cmap]), cv2.COLOR_BGR2RGB)
    rgb[~finite] = NONFINITE_COLOR
    return rgb


def _text_size(text: str, scale: float) -> tuple[int, int]:
    (width, height), base = cv2.getTextSize(text, _FONT, scale, 1)
    return width, height + base


def _fmt(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.1e}"


def colorbar(height: int, vmin: float, vmax: float, cmap: str, ticks: int = 5) -> np.ndarray:
    """A vertical colour bar with tick labels -> uint8 RGB ``(height, W, 3)``, white background.

    The bar runs from ``vmax`` (top row) to ``vmin`` (bottom row) in column range [4, 18).
    """
    bar_w, margin, scale = 14, 4, max(0.35, height / 700)
    values = np.linspace(vmax, vmin, max(2, ticks))
    labels = [_fmt(float(v)) for v in values]
    text_w = max(_text_size(t, scale)[0] for t in labels)
    strip = np.full((height, margin + bar_w + 4 + text_w + margin, 3), 255, np.uint8)
    column = np.linspace(vmax, vmin, height)[:, None].repeat(bar_w, axis=1)
    strip[:, margin : margin + bar_w] = colorize(column, vmin, vmax, cmap)
    text_h = _text_size("0", scale)[1]
    for value, text in zip(values, labels):
        frac = (vmax - value) / (vmax - vmin) if vmax > vmin else 0.0
        y = int(round(frac * (height - 1)))
        cv2.line(strip, (margin + bar_w, y), (margin + bar_w + 3, y), (0, 0, 0), 1)
        baseline = int(np.clip(y + text_h // 2, text_h, height - 2))
        cv2.putText(
            strip, text, (margin + bar_w + 4, baseline), _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA
        )
    return strip


def _label(tile: np.ndarray, text: str) -> None:
    """Write ``text`` (lines split at "\\n") in the tile's top-left corner, white on a dark box."""
    scale = max(0.35, min(tile.shape[:2]) / 500)
    y = 0
    for line in text.split("\n"):
        (width, height), base = cv2.getTextSize(line, _FONT, scale, 1)
        box = (min(width + 6, tile.shape[1]), y + height + base + 6)
        cv2.rectangle(tile, (0, y), box, (20, 20, 20), -1)
        cv2.putText(tile, line, (3, y + height + 3), _FONT, scale, (255, 255, 255), 1, cv2.LINE_AA)
        y += height + base + 6


def _resize(image: np.ndarray, factor: float, nearest: bool) -> np.ndarray:
    if factor == 1.0:
        return image
    h, w = image.shape[:2]
    size = (max(1, int(round(w * factor))), max(1, int(round(h * factor))))
    flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    return cv2.resize(image, size, interpolation=flags)


def map_tile(
    map2d, vmin: float, vmax: float, cmap: str, name: str, tile: int = DEFAULT_TILE
) -> np.ndarray:
    """A colour-mapped map scaled to ``tile`` px (nearest: pixels stay honest), labelled with
    ``name`` and its data range, a colour bar on the right -> uint8 RGB.

    Values outside [vmin, vmax] are clipped (the label's data range shows by how much); NaN / inf
    pixels are ``NONFINITE_COLOR`` and counted in the label.
    """
    array = _map2d(map2d)
    bad = int((~np.isfinite(array)).sum())
    low, high = _finite_range(array, (float("nan"), float("nan")))
    body = _resize(colorize(array, vmin, vmax, cmap), tile / max(array.shape), nearest=True)
    text = f"{name}  data {_fmt(low)}..{_fmt(high)}" if bad < array.size else f"{name}"
    if bad:
        text += f"\n{bad} non-finite px (white)"
    _label(body, text)
    return np.concatenate([body, colorbar(body.shape[0], vmin, vmax, cmap)], axis=1)


# --------------------------------------------------------------------------------------------
# Layout


def image_grid(
    images: list,
    ncols: int | None = None,
    labels: list[str] | None = None,
    pad: int = 4,
    background: int = 255,
) -> np.ndarray:
    """Tile images on a grid -> ``(rows * (Hmax + pad) + pad, ncols * (Wmax + pad) + pad, 3)`` uint8.

    Images (anything ``to_uint8`` accepts) may differ in size: each sits at the top-left of its
    cell. ``ncols`` defaults to all in one row; ``labels`` (one per image, None to skip one) are
    written in each tile's corner.
    """
    if not images:
        raise ValueError("image_grid needs at least one image")
    if labels is not None and len(labels) != len(images):
        raise ValueError(f"got {len(labels)} labels for {len(images)} images")
    tiles = [to_uint8(image) for image in images]
    ncols = len(tiles) if ncols is None else max(1, min(ncols, len(tiles)))
    nrows = math.ceil(len(tiles) / ncols)
    cell_h = max(t.shape[0] for t in tiles)
    cell_w = max(t.shape[1] for t in tiles)
    grid = np.full(
        (nrows * (cell_h + pad) + pad, ncols * (cell_w + pad) + pad, 3), background, np.uint8
    )
    for i, tile in enumerate(tiles):
        if labels is not None and labels[i]:
            _label(tile, labels[i])
        row, col = divmod(i, ncols)
        y, x = pad + row * (cell_h + pad), pad + col * (cell_w + pad)
        grid[y : y + tile.shape[0], x : x + tile.shape[1]] = tile
    return grid


def image_row(images: list, pad: int = 4, background: int = 255) -> np.ndarray:
    """Images side by side, each at its own width, top-aligned -> uint8 RGB
    ``(Hmax + 2 pad, sum(W) + (n + 1) pad, 3)``."""
    if not images:
        raise ValueError("image_row needs at least one image")
    tiles = [to_uint8(image) for image in images]
    height = max(t.shape[0] for t in tiles) + 2 * pad
    width = sum(t.shape[1] for t in tiles) + (len(tiles) + 1) * pad
    row = np.full((height, width, 3), background, np.uint8)
    x = pad
    for tile in tiles:
        row[pad : pad + tile.shape[0], x : x + tile.shape[1]] = tile
        x += tile.shape[1] + pad
    return row


def add_title(image, title: str) -> np.ndarray:
    """Put a white strip with ``title`` above ``image`` -> uint8 RGB."""
    body = to_uint8(image)
    scale = max(0.45, body.shape[1] / 1800)
    (_, height), base = cv2.getTextSize(title, _FONT, scale, 1)
    strip = np.full((height + base + 10, body.shape[1], 3), 255, np.uint8)
    cv2.putText(strip, title, (5, height + 5), _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([strip, body], axis=0)


def save_png(path: str | Path, image_rgb_uint8) -> Path:
    """Write an RGB image as PNG (OpenCV wants BGR: converted here), creating parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = to_uint8(image_rgb_uint8)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: cv2.imwrite failed (unsupported extension or unwritable folder?)")
    return path
