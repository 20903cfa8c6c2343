"""The pictures of an evaluation, built from ``vergnet.viz``'s drawing: the paper's figures.

- ``prediction_panel`` / ``output_panel``: one row of Fig. 7/8 (dark input and enhanced image with
  ground truth and predicted rectangles, then Q, angle and opening maps with colour bars);
- ``enhancement_strip`` / ``output_strip``: Fig. 4, the image after each curve iteration;
- ``evaluation_panels``: best / worst rows, the Fig. 4 strip and per-image rows of a test set;
- ``grid_heatmap``: the IoU x angle accuracy grid (Fig. 10/11).

Colours and the handling of non-finite values follow ``vergnet.viz`` (its docstring).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from vergnet.viz import (
    _FONT,
    DEFAULT_TILE,
    GT_COLOR,
    GT_JAW_COLOR,
    MAX_COORD,
    PRED_COLOR,
    _finite_range,
    _fmt,
    _label,
    _map2d,
    _numpy,
    _resize,
    _text_size,
    _to_uint8,
    add_title,
    colorbar,
    colorize,
    draw_truth_and_prediction,
    drawable_grasps,
    image_grid,
    image_row,
    map_tile,
    scale_grasps,
)


def legend_strip(width: int, thickness: int = 1) -> np.ndarray:
    """A white strip explaining the rectangle colours -> uint8 RGB ``(24, width, 3)``: a ground-truth
    swatch (green, yellow jaw) at x in [8, 40), a prediction swatch (magenta) after its text."""
    strip = np.full((24, max(width, 1), 3), 255, np.uint8)
    scale = 0.45
    x = 8
    for color, jaw, text in (
        (GT_COLOR, GT_JAW_COLOR, "ground truth (yellow: jaws)"),
        (PRED_COLOR, PRED_COLOR, "prediction (on top)"),
    ):
        width_px = thickness if color == GT_COLOR else thickness + 1
        cv2.line(strip, (x, 12), (x + 26, 12), color, width_px + 1)
        cv2.line(strip, (x + 28, 5), (x + 28, 19), jaw, width_px + 1)
        cv2.putText(strip, text, (x + 36, 17), _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
        x += 36 + _text_size(text, scale)[0] + 20
    return strip


# --------------------------------------------------------------------------------------------
# Panels


def _image_tile(image, preds, targets, name: str, tile: int) -> np.ndarray:
    body, bad = _to_uint8(image)
    factor = tile / max(body.shape[:2])
    body = _resize(body, factor, nearest=False)
    thickness = max(1, int(round(tile / 256)))
    body = draw_truth_and_prediction(
        body, scale_grasps(preds, factor), scale_grasps(targets, factor), thickness
    )
    _label(body, name + (f"\n{bad} non-finite px (white)" if bad else ""))
    return body


def prediction_panel(
    rgb_dark,
    quality,
    angle,
    opening,
    preds,
    targets,
    enhanced=None,
    title: str | None = None,
    opening_max: float | None = None,
    tile: int = DEFAULT_TILE,
) -> np.ndarray:
    """One row of tiles, as the paper's Fig. 7/8 -> uint8 RGB (title, legend, then the row).

    Tiles, each ``tile`` px on its long side: the model's (dark) input and, when given, its
    enhanced image, both with ground truth and predictions (see the module's colour convention);
    then, each with a colour bar, the quality map Q (raw network output shown over [0, 1]), the
    angle map (degrees over [-90, 90), cyclic colours) and the opening map (px, from 0 (or its
    minimum when negative) to ``opening_max``, default its finite maximum). Images ``(H, W, 3)`` / ``(3, H, W)`` in [0, 1],
    maps ``(H, W)`` (angle in radians), numpy or torch; grasps ``[N, 5]`` in the maps' pixels.
    Rectangles that cannot be drawn are skipped and counted in the title.
    """
    pred_rows, pred_skipped = drawable_grasps(preds)
    target_rows, target_skipped = drawable_grasps(targets)
    tiles = [_image_tile(rgb_dark, pred_rows, target_rows, "input (dark)", tile)]
    if enhanced is not None:
        tiles.append(_image_tile(enhanced, pred_rows, target_rows, "enhanced", tile))
    opening_np = _map2d(opening)
    low, high = _finite_range(opening_np)
    bottom = min(0.0, low)  # 0 px, unless an untrained network predicts negative openings
    top = float(opening_max) if opening_max is not None else max(high, bottom + 1e-6)
    tiles += [
        map_tile(quality, 0.0, 1.0, "viridis", "quality Q", tile),
        map_tile(_map2d(angle) * (180.0 / math.pi), -90.0, 90.0, "hsv", "angle (deg)", tile),
        map_tile(opening_np, bottom, top, "jet", "opening (px)", tile),
    ]
    grid = image_row(tiles)
    grid = np.concatenate([legend_strip(grid.shape[1]), grid], axis=0)
    text = panel_title(title, pred_skipped, target_skipped)
    return add_title(grid, text) if text else grid


def panel_title(title: str | None, pred_skipped: int, target_skipped: int) -> str:
    """A panel's title: ``title`` and, when any were skipped, the count of undrawn rectangles."""
    parts = [title] if title else []
    if pred_skipped or target_skipped:
        parts.append(
            f"skipped {pred_skipped} predicted and {target_skipped} ground-truth rectangles "
            f"(non-finite or beyond {MAX_COORD:.0e} px)"
        )
    return " | ".join(parts)


def output_panel(
    rgb_dark,
    outputs: dict,
    index: int,
    preds,
    targets,
    opening_scale: float,
    title: str | None = None,
    tile: int = DEFAULT_TILE,
) -> np.ndarray:
    """``prediction_panel`` for sample ``index`` of a batch of network outputs -> uint8 RGB.

    rgb_dark: Tensor[3, H, W] in [0, 1] (that sample's dark input); outputs: the model's dict
    ("quality", "cos", "sin", "opening" Tensor[B, 1, H, W], optional "enhanced" Tensor[B, 3, H, W]);
    the maps come from ``MapsHead.maps`` (angle = atan2(sin, cos) / 2, opening in px through
    ``opening_scale``). preds / targets: ``[N, 5]`` grasps in input pixels.
    """
    from vergnet.heads import HEADS  # lazy: the data CLIs draw without the model code

    maps = HEADS["maps"].maps(outputs, index, opening_scale)
    enhanced = outputs.get("enhanced")
    return prediction_panel(
        _numpy(rgb_dark),
        maps["quality"],
        maps["angle"],
        maps["opening"],
        preds,
        targets,
        enhanced=None if enhanced is None else _numpy(enhanced[index].float()),
        title=title,
        tile=tile,
    )


def enhancement_strip(
    rgb_dark,
    curves,
    iterations: int | None = None,
    title: str | None = None,
    tile: int = 200,
) -> np.ndarray:
    """The paper's Fig. 4: the image after each curve iteration, F_0 (input) .. F_n -> uint8 RGB.

    rgb_dark: Tensor[3, H, W] in [0, 1]; curves: that sample's curve maps Tensor[3 n, H, W] (or
    [3, H, W] for a shared curve, then ``iterations`` is required). Each tile is labelled with
    its iteration and mean intensity; non-finite pixels are white and counted.
    """
    from vergnet.models.vergnet import apply_curves  # lazy, as above

    rgb = torch.as_tensor(_numpy(rgb_dark)).float()
    maps = torch.as_tensor(_numpy(curves)).float()
    if rgb.ndim != 3 or rgb.shape[0] != 3 or maps.ndim != 3 or maps.shape[1:] != rgb.shape[1:]:
        raise ValueError(
            f"enhancement_strip: rgb_dark must be [3, H, W] and curves [3n, H, W] of the same "
            f"H, W, got {tuple(rgb.shape)} and {tuple(maps.shape)}"
        )
    if iterations is None:
        if maps.shape[0] == 3:
            raise ValueError("curves has 3 channels (a shared curve): pass iterations")
        iterations = maps.shape[0] // 3
    steps = apply_curves(rgb[None], maps[None], iterations, return_steps=True)
    tiles = []
    for n, step in enumerate(steps):
        body, bad = _to_uint8(step[0])
        body = _resize(body, tile / max(body.shape[:2]), nearest=False)
        mean = float(torch.nanmean(step))
        text = ("F0 input" if n == 0 else f"F{n}") + f"  mean {mean:.2f}"
        _label(body, text + (f"\n{bad} non-finite px" if bad else ""))
        tiles.append(body)
    grid = image_grid(tiles, ncols=len(tiles))
    head = f"{title} | " if title else ""
    return add_title(grid, f"{head}enhancement after each of {iterations} curve iterations (Eq. 7)")


def output_strip(
    rgb_dark, outputs: dict, index: int, iterations: int | None = None, title: str | None = None
) -> np.ndarray:
    """``enhancement_strip`` for sample ``index`` of a batch of outputs holding "curves"."""
    if "curves" not in outputs:
        raise ValueError(
            "output_strip: outputs has no 'curves' (run the model with rgb_dark to get them)"
        )
    return enhancement_strip(rgb_dark, outputs["curves"][index], iterations, title)


def evaluation_panels(
    entries: list[dict],
    opening_scale: float,
    num_panels: int,
    iterations: int | None = None,
    tile: int = DEFAULT_TILE,
) -> dict:
    """The pictures of an evaluation -> {"worst", "best": uint8 RGB (one row per image),
    "iterations": the Fig. 4 strip of the best image (None without curve maps), "per_image":
    {image id: its panel row}}; {} when there are no entries.

    entries: dicts with "id", "best_iou", "rgb_dark" Tensor[3, H, W], "outputs" (that image's
    network outputs, batch of 1), "pred" and "target" ``[N, 5]``. worst: the ``num_panels``
    lowest best IoU (ties by id), best: the highest. ``iterations``: curve iterations for a
    shared curve (else read from the curve maps). ``log_evaluation`` takes this dict as it is.
    """
    if not entries or num_panels <= 0:
        return {}
    ranked = sorted(entries, key=lambda r: (r["best_iou"], r["id"]))
    rows = {}
    for r in ranked[:num_panels] + ranked[::-1][:num_panels]:
        if r["id"] not in rows:
            title = f"{r['id']} iou={r['best_iou']:.2f}"
            rows[r["id"]] = output_panel(
                r["rgb_dark"], r["outputs"], 0, r["pred"], r["target"], opening_scale, title, tile
            )
    best = ranked[-1]
    strip = None
    if "curves" in best["outputs"]:
        strip = output_strip(best["rgb_dark"], best["outputs"], 0, iterations, str(best["id"]))
    return {
        "worst": image_grid([rows[r["id"]] for r in ranked[:num_panels]], ncols=1),
        "best": image_grid([rows[r["id"]] for r in ranked[::-1][:num_panels]], ncols=1),
        "iterations": strip,
        "per_image": rows,
    }


def grid_heatmap(
    accuracy, iou_thresholds, angle_thresholds, title: str | None = None, cell: int = 64
) -> np.ndarray:
    """The IoU x angle accuracy grid (paper Fig. 10/11) as a picture -> uint8 RGB.

    accuracy: ``[len(iou_thresholds), len(angle_thresholds)]`` fractions in [0, 1] (row i: IoU >
    iou_thresholds[i], column j: angle < angle_thresholds[j] degrees); each cell is coloured
    (viridis over [0, 1], a colour bar on the right) and shows its value; a non-finite cell is
    white and reads "n/a".
    """
    acc = np.asarray(_numpy(accuracy), dtype=np.float64)
    if acc.shape != (len(iou_thresholds), len(angle_thresholds)):
        raise ValueError(
            f"grid_heatmap: accuracy is {acc.shape}, thresholds give "
            f"({len(iou_thresholds)}, {len(angle_thresholds)})"
        )
    body = _resize(colorize(acc, 0.0, 1.0, "viridis"), cell, nearest=True)
    scale = cell / 130
    for i in range(acc.shape[0]):
        for j in range(acc.shape[1]):
            value = acc[i, j]
            text = f"{value:.2f}" if math.isfinite(value) else "n/a"
            dark = not math.isfinite(value) or value > 0.6  # viridis is light at the top
            w, h = _text_size(text, scale)
            org = (j * cell + (cell - w) // 2, i * cell + (cell + h) // 2)
            color = (0, 0, 0) if dark else (255, 255, 255)
            cv2.putText(body, text, org, _FONT, scale, color, 1, cv2.LINE_AA)
    left_labels = [f"IoU>{_fmt(float(t))}" for t in iou_thresholds]
    top_labels = [f"<{_fmt(float(t))}deg" for t in angle_thresholds]
    left_w = max(_text_size(t, scale)[0] for t in left_labels) + 8
    top_h = _text_size("0", scale)[1] + 8
    canvas = np.full((top_h + body.shape[0], left_w + body.shape[1], 3), 255, np.uint8)
    canvas[top_h:, left_w:] = body
    for i, text in enumerate(left_labels):
        y = top_h + i * cell + (cell + _text_size(text, scale)[1]) // 2
        cv2.putText(canvas, text, (4, y), _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    for j, text in enumerate(top_labels):
        x = left_w + j * cell + (cell - _text_size(text, scale)[0]) // 2
        cv2.putText(canvas, text, (x, top_h - 6), _FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    bar = colorbar(body.shape[0], 0.0, 1.0, "viridis")
    bar = np.concatenate([np.full((top_h, bar.shape[1], 3), 255, np.uint8), bar], axis=0)
    out = np.concatenate([canvas, bar], axis=1)
    return add_title(out, title) if title else out
