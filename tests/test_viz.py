"""Drawing: uint8 conversion, rectangles, colour maps and bars, panels, Fig. 4, non-finite inputs."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from vergnet import panels, viz
from vergnet.models.vergnet import apply_curves

GREEN, RED = (0, 255, 0), (255, 0, 0)
LEGEND_H, PAD = 24, 4  # prediction_panel: the legend strip, then the grid's padding


def lut(cmap: int) -> np.ndarray:
    """OpenCV's colour map as 256 RGB rows: the independent reference for colours."""
    bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[None], cmap)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)[0]


VIRIDIS = lut(cv2.COLORMAP_VIRIDIS)


def test_to_uint8_converts_floats_greys_and_channel_first():
    grey = np.array([[0.0, 0.5], [1.0, 2.0]], dtype=np.float32)
    out = viz.to_uint8(grey)
    assert out.shape == (2, 2, 3) and out.dtype == np.uint8
    assert out[..., 0].tolist() == [[0, 128], [255, 255]]  # rounded, clipped
    chw = torch.zeros(3, 4, 5)
    chw[0] = 1.0  # red channel
    hwc = viz.to_uint8(chw)
    assert hwc.shape == (4, 5, 3) and (hwc[..., 0] == 255).all() and (hwc[..., 1:] == 0).all()
    source = np.full((3, 3, 3), 7, np.uint8)
    copy = viz.to_uint8(source)
    copy[0, 0] = 0
    assert source[0, 0, 0] == 7  # a copy, not a view
    with pytest.raises(ValueError):
        viz.to_uint8(np.zeros((2, 2, 2)))


def test_to_uint8_marks_non_finite_pixels():
    image = np.full((3, 4, 3), 0.2, np.float32)
    image[0, 0, 1] = np.nan
    image[1, 2, 0] = np.inf
    image[2, 3, 2] = -np.inf
    out, bad = viz._to_uint8(image)
    assert bad == 3
    for y, x in ((0, 0), (1, 2), (2, 3)):
        assert tuple(out[y, x]) == viz.NONFINITE_COLOR
    assert tuple(out[0, 1]) == (51, 51, 51)  # the rest as usual


def test_draw_grasps_paints_the_rectangle_edges():
    image = np.zeros((50, 60, 3), np.uint8)
    # Axis-aligned: opening 20 along x, jaw 10 along y: corners (20,15) (40,15) (40,25) (20,25).
    grasp = torch.tensor([[30.0, 20.0, 0.0, 20.0, 10.0]])
    out = viz.draw_grasps(image, grasp, color=GREEN, thickness=1, jaw_color=RED)
    assert out.shape == image.shape and (image == 0).all()  # the input is untouched
    assert tuple(out[15, 30]) == GREEN and tuple(out[25, 30]) == GREEN  # opening edges (row, col)
    assert tuple(out[20, 40]) == RED and tuple(out[20, 20]) == RED  # jaw edges: the fingers
    for x, y in ((20, 15), (40, 15), (40, 25), (20, 25)):
        assert out[y, x].any()
    assert not out[20, 30].any() and not out[10, 30].any() and not out[20, 45].any()
    assert np.array_equal(viz.draw_grasps(image, grasp.numpy(), GREEN, 1, RED), out)  # numpy rows


def test_draw_grasps_follows_the_angle_convention():
    image = np.zeros((50, 50, 3), np.uint8)
    # angle pi/2: the opening runs along (cos a, -sin a) = (0, -1), i.e. vertically on screen.
    out = viz.draw_grasps(image, np.array([25.0, 25.0, math.pi / 2, 30.0, 10.0]), GREEN, 1, RED)
    assert tuple(out[25, 20]) == GREEN and tuple(out[25, 30]) == GREEN  # long edges, vertical
    assert tuple(out[10, 25]) == RED and tuple(out[40, 25]) == RED  # jaws at the ends


def test_draw_grasps_accepts_an_empty_set_and_refuses_bad_rows():
    image = np.zeros((8, 8, 3), np.uint8)
    assert np.array_equal(viz.draw_grasps(image, torch.zeros(0, 5)), image)
    with pytest.raises(ValueError):
        viz.draw_grasps(image, torch.zeros(2, 4))


def test_non_finite_and_absurd_rectangles_are_skipped_and_counted():
    good = [30.0, 20.0, 0.0, 20.0, 10.0]
    rows = torch.tensor(
        [
            good,
            [float("nan"), 20.0, 0.0, 20.0, 10.0],
            [30.0, 20.0, float("inf"), 20.0, 10.0],
            [7e11, 20.0, 0.0, 20.0, 10.0],  # issue 10 #4: an exploded network output
            [30.0, 20.0, 0.0, 1e12, 10.0],
            [30.0, -2e6, 0.0, 20.0, 10.0],
            [30.0, 20.0, 1e12, 20.0, 10.0],  # a huge but finite angle is only an angle
        ],
        dtype=torch.float64,
    )
    kept, skipped = viz.drawable_grasps(rows)
    assert skipped == 5 and kept.tolist() == [good, [30.0, 20.0, 1e12, 20.0, 10.0]]
    image = np.zeros((50, 60, 3), np.uint8)
    out = viz.draw_grasps(image, rows, GREEN, 1, RED)  # no cv2 error
    assert np.array_equal(out, viz.draw_grasps(image, kept, GREEN, 1, RED))


def test_colorize_maps_the_range_onto_the_colormap():
    values = np.array([[-1.0, 0.0, 0.5], [1.0, 3.0, np.nan]])
    out = viz.colorize(values, vmin=0.0, vmax=1.0)
    assert out.shape == (2, 3, 3) and out.dtype == np.uint8
    assert tuple(out[0, 1]) == tuple(VIRIDIS[0]) and tuple(out[1, 0]) == tuple(VIRIDIS[255])
    assert tuple(out[0, 2]) == tuple(VIRIDIS[128])
    assert tuple(out[0, 0]) == tuple(VIRIDIS[0]) and tuple(out[1, 1]) == tuple(VIRIDIS[255])
    assert tuple(out[1, 2]) == viz.NONFINITE_COLOR  # NaN marked
    auto = viz.colorize(torch.tensor([[2.0, 4.0]]), cmap="jet")  # default range: min..max
    jet = cv2.cvtColor(cv2.applyColorMap(np.uint8([[0, 255]]), cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
    assert np.array_equal(auto, jet)
    with pytest.raises(ValueError):
        viz.colorize(values, cmap="magma")


def test_colorize_survives_inf_and_huge_values():
    values = np.array([[np.inf, -np.inf, 1e12], [-1e12, 0.0, np.nan]])
    out = viz.colorize(values)  # auto range over the finite values: -1e12 .. 1e12
    assert tuple(out[0, 0]) == tuple(out[0, 1]) == tuple(out[1, 2]) == viz.NONFINITE_COLOR
    assert tuple(out[0, 2]) == tuple(VIRIDIS[255]) and tuple(out[1, 0]) == tuple(VIRIDIS[0])
    assert tuple(out[1, 1]) == tuple(VIRIDIS[128])
    extreme = viz.colorize(np.array([[-1e308, 1e308]]))  # the span overflows float64
    assert extreme.shape == (1, 2, 3)
    all_bad = viz.colorize(np.full((2, 2), np.nan))
    assert (all_bad == viz.NONFINITE_COLOR).all()


def test_colorbar_runs_from_vmax_at_the_top_to_vmin_at_the_bottom():
    bar = viz.colorbar(256, 0.0, 1.0, "viridis")  # row r shows 1 - r / 255: colour 255 - r
    assert bar.shape[0] == 256 and bar.dtype == np.uint8
    for row in (0, 64, 127, 255):
        assert tuple(bar[row, 10]) == tuple(VIRIDIS[255 - row])
    text = bar[:, 20:]
    assert (text < 100).all(axis=-1).any()  # dark tick labels next to the bar


def test_image_grid_shape_and_placement():
    images = [np.full((10, 20, 3), v, np.uint8) for v in (10, 20, 30)]
    grid = viz.image_grid(images, ncols=2, pad=4)
    assert grid.shape == (2 * (10 + 4) + 4, 2 * (20 + 4) + 4, 3)
    assert (grid[4:14, 4:24] == 10).all() and (grid[4:14, 28:48] == 20).all()
    assert (grid[18:28, 4:24] == 30).all() and (grid[18:28, 28:48] == 255).all()  # empty cell
    labelled = viz.image_grid(images, ncols=3, labels=["a", None, "c"], pad=2)
    assert labelled.shape == (10 + 4, 3 * 22 + 2, 3)
    assert (labelled[2:12, 24:44] == 20).all()  # the unlabelled tile is unchanged
    mixed = viz.image_grid([np.zeros((5, 5)), np.zeros((8, 3, 3))], pad=0)
    assert mixed.shape == (8, 10, 3)
    with pytest.raises(ValueError):
        viz.image_grid(images, labels=["only one"])


def _maps(h: int, w: int) -> dict:
    return {
        "quality": torch.rand(h, w),
        "angle": torch.rand(1, h, w) - 0.5,
        "opening": np.full((h, w), 30.0),
    }


def test_prediction_panel_draws_truth_green_and_prediction_on_top():
    h = w = 64
    black = np.zeros((3, h, w), np.float32)
    # Opening 20 along x and jaw 10 along y around (32, 44): edges at rows 39 and 49, the jaws
    # at columns 22 and 42 (low in the tile: the label box covers its top-left corner).
    shared = torch.tensor([[32.0, 44.0, 0.0, 20.0, 10.0]])
    gt_only = torch.tensor([[44.0, 24.0, 0.0, 24.0, 12.0]])  # edges at rows 18, 30; columns 32, 56
    panel = panels.prediction_panel(
        black, **_maps(h, w), preds=shared, targets=torch.cat([shared, gt_only]), tile=64
    )
    image = panel[LEGEND_H + PAD : LEGEND_H + PAD + 64, PAD : PAD + 64]  # the input tile
    assert tuple(image[30, 44]) == viz.GT_COLOR  # ground truth: green opening edge ...
    assert tuple(image[24, 56]) == viz.GT_JAW_COLOR  # ... and a yellow jaw
    assert tuple(image[39, 32]) == viz.PRED_COLOR  # where both overlap, the prediction is on top
    assert tuple(image[49, 32]) == viz.PRED_COLOR and tuple(image[44, 42]) == viz.PRED_COLOR
    assert tuple(image[44, 32]) == (0, 0, 0)  # inside: the black input
    # The prediction is thicker: its edge covers the rows next to the ground truth's one.
    assert tuple(image[38, 32]) == viz.PRED_COLOR or tuple(image[40, 32]) == viz.PRED_COLOR
    assert tuple(image[29, 44]) != viz.GT_COLOR and tuple(image[31, 44]) != viz.GT_COLOR


def test_prediction_panel_scales_tiles_and_rectangles_together():
    h = w = 64
    gt = torch.tensor([[32.0, 44.0, 0.0, 20.0, 10.0]])
    panel = panels.prediction_panel(
        np.zeros((h, w, 3)), **_maps(h, w), preds=torch.zeros(0, 5), targets=gt, tile=320
    )
    image = panel[LEGEND_H + PAD : LEGEND_H + PAD + 320, PAD : PAD + 320]
    # x' = (x + 0.5) * 5 - 0.5: the edge at row 39 lands on row 197, column 32 on 162.
    assert tuple(image[197, 162]) == viz.GT_COLOR and tuple(image[247, 162]) == viz.GT_COLOR
    assert tuple(image[222, 112]) == viz.GT_JAW_COLOR  # jaw at column 22 -> 112
    assert tuple(image[222, 162]) == (0, 0, 0)


def test_prediction_panel_layout_colour_bars_and_legend():
    h, w = 32, 40
    grasps = torch.tensor([[20.0, 16.0, 0.3, 12.0, 6.0]])
    maps = _maps(h, w)
    panel = panels.prediction_panel(
        torch.rand(3, h, w), **maps, preds=grasps, targets=grasps, tile=80
    )
    quality = viz.map_tile(maps["quality"], 0.0, 1.0, "viridis", "quality Q", 80)
    angle = viz.map_tile(maps["angle"] * 180 / math.pi, -90, 90, "hsv", "angle", 80)
    opening = viz.map_tile(maps["opening"], 0.0, 30.0, "jet", "opening", 80)
    assert quality.shape[0] == 64 and quality.shape[1] > 80  # 80 px on the long side, plus a bar
    # One row, each tile at its own width: input 80 px, then the three maps with their bars.
    widths = [80, quality.shape[1], angle.shape[1], opening.shape[1]]
    assert panel.shape == (LEGEND_H + 64 + 2 * PAD, sum(widths) + 5 * PAD, 3)
    # The Q tile's colour bar: viridis from 1 (top) to 0 (bottom), right of the map.
    bar_col = PAD + 80 + PAD + 80 + 10
    top, bottom = LEGEND_H + PAD, LEGEND_H + PAD + 63
    assert tuple(panel[top, bar_col]) == tuple(VIRIDIS[255])
    assert tuple(panel[bottom, bar_col]) == tuple(VIRIDIS[0])
    q_x = PAD + 80 + PAD
    bar = panel[top : bottom + 1, q_x + 80 : q_x + quality.shape[1]]
    assert np.array_equal(bar, viz.colorbar(64, 0.0, 1.0, "viridis"))  # the whole bar, ticks too
    # The legend shows both rectangle colours.
    legend = panel[:LEGEND_H]
    for color in (viz.GT_COLOR, viz.GT_JAW_COLOR, viz.PRED_COLOR):
        assert (legend == color).all(axis=-1).any()
    with_enhanced = panels.prediction_panel(
        np.random.rand(h, w, 3),
        **maps,
        preds=grasps,
        targets=torch.zeros(0, 5),
        enhanced=np.random.rand(h, w, 3),
        title="VERGNet g=1.5",
        tile=80,
    )
    assert with_enhanced.shape[1] > panel.shape[1] and with_enhanced.shape[0] > panel.shape[0]


def test_panels_survive_non_finite_and_exploded_outputs():
    """Issue 10 #4: lr = 10 made outputs explode to ~7e11; drawing must not die in cv2."""
    h = w = 32
    outputs = {k: torch.full((1, 1, h, w), 7e11) for k in ("quality", "cos", "sin", "opening")}
    outputs["quality"][0, 0, -4:, -4:] = float("nan")
    outputs["opening"][0, 0, 5, 5] = float("inf")
    outputs["enhanced"] = torch.full((1, 3, h, w), float("nan"))
    preds = torch.tensor(
        [[7e11, 7e11, 0.0, 7e11, 7e11], [float("nan")] * 5, [16.0, 16.0, 0.0, 10.0, 5.0]]
    )
    targets = torch.tensor([[16.0, 16.0, 1e12, 10.0, float("inf")]])
    rgb = torch.rand(3, h, w)
    panel = panels.output_panel(rgb, outputs, 0, preds, targets, 150.0)
    assert panel.dtype == np.uint8 and panel.ndim == 3
    # Without a title, only skipped rectangles make a title strip (it counts them).
    plain = panels.output_panel(rgb, outputs, 0, preds[2:], targets[:0], 150.0)
    assert plain.shape[1] == panel.shape[1] and panel.shape[0] > plain.shape[0]
    assert panels.panel_title("img 3", 2, 1) == (
        "img 3 | skipped 2 predicted and 1 ground-truth rectangles (non-finite or beyond 1e+06 px)"
    )
    assert panels.panel_title(None, 0, 0) == "" and panels.panel_title("a", 0, 0) == "a"
    # Non-finite map pixels are white: the NaN corner of Q (bottom right).
    q_tile = viz.map_tile(outputs["quality"][0, 0], 0.0, 1.0, "viridis", "", 64)
    assert (q_tile[56:64, 56:64] == viz.NONFINITE_COLOR).all()
    # The non-finite enhanced image and map pixels are white.
    strip = panels.enhancement_strip(torch.rand(3, h, w), torch.full((24, h, w), float("nan")))
    assert (strip == 255).all(axis=-1).mean() > 0.5


def test_output_panel_matches_prediction_panel_on_extracted_maps():
    g = torch.Generator().manual_seed(0)
    outputs = {
        k: torch.rand(2, 1, 32, 32, generator=g) for k in ("quality", "cos", "sin", "opening")
    }
    outputs["enhanced"] = torch.rand(2, 3, 32, 32, generator=g)
    rgb = torch.rand(2, 3, 32, 32, generator=g)
    pred = torch.tensor([[16.0, 16.0, 0.2, 10.0, 5.0]])
    expected = panels.prediction_panel(
        rgb[1].permute(1, 2, 0).numpy(),
        outputs["quality"][1, 0].numpy(),
        (0.5 * torch.atan2(outputs["sin"][1, 0], outputs["cos"][1, 0])).numpy(),
        outputs["opening"][1, 0].numpy() * 150.0,
        pred,
        pred,
        enhanced=outputs["enhanced"][1].permute(1, 2, 0).numpy(),
        title="x",
        tile=96,
    )
    got = panels.output_panel(rgb[1], outputs, 1, pred, pred, 150.0, title="x", tile=96)
    assert got.shape == expected.shape
    assert float((got != expected).any(axis=-1).mean()) < 1e-3


def test_apply_curves_steps_are_the_iterations_of_eq_8():
    g = torch.Generator().manual_seed(3)
    rgb = torch.rand(2, 3, 8, 8, generator=g) * 1.2 - 0.1  # slightly outside [0, 1]: clamped
    curves = torch.rand(2, 24, 8, 8, generator=g) * 2 - 1
    steps = apply_curves(rgb, curves, 8, return_steps=True)
    assert isinstance(steps, list) and len(steps) == 9
    assert torch.equal(steps[-1], apply_curves(rgb, curves, 8))  # exactly the normal output
    f = rgb.clamp(0, 1)
    assert torch.equal(steps[0], f)
    for k in range(1, 9):  # k manual iterations of F_n = F + A_n F (1 - F)
        a = curves[:, 3 * (k - 1) : 3 * k]
        f = f + a * f * (1 - f)
        torch.testing.assert_close(steps[k], f, rtol=0, atol=0)
    shared = curves[:, :3]
    shared_steps = apply_curves(rgb, shared, 4, return_steps=True)
    assert len(shared_steps) == 5
    f = rgb.clamp(0, 1)
    for _ in range(4):
        f = f + shared * f * (1 - f)
    torch.testing.assert_close(shared_steps[-1], f, rtol=0, atol=0)


def test_enhancement_strip_shows_every_iteration():
    h = w = 16
    rgb = torch.full((3, h, w), 0.1)
    curves = torch.full((24, h, w), 0.5)
    strip = panels.enhancement_strip(rgb, curves, tile=48)
    body = strip[-(48 + PAD) : -PAD]  # below the title
    assert strip.shape[1] == 9 * (48 + PAD) + PAD
    means, f = [], 0.1
    for _ in range(9):
        means.append(f)
        f = f + 0.5 * f * (1 - f)
    for n, expected in enumerate(means):  # bottom-right corner of each tile: away from the label
        x = PAD + n * (48 + PAD) + 40
        assert abs(int(body[44, x, 0]) - round(expected * 255)) <= 1
    with pytest.raises(ValueError, match="pass iterations"):
        panels.enhancement_strip(rgb, curves[:3])
    assert panels.enhancement_strip(rgb, curves[:3], iterations=8, tile=48).shape == strip.shape
    with pytest.raises(ValueError, match="curves"):
        panels.output_strip(rgb, {"quality": torch.zeros(1, 1, h, w)}, 0)


def test_grid_heatmap_colours_each_cell_by_its_accuracy():
    acc = np.array([[0.0, 0.5, 1.0], [0.25, np.nan, 0.75]])
    image = panels.grid_heatmap(acc, [0.25, 0.3], [20, 25, 30], cell=64)
    assert image.dtype == np.uint8 and image.shape[0] >= 2 * 64
    # Find the cell block: the top-left cell is viridis(0) near its corner (away from the text).
    mask = (image == VIRIDIS[0]).all(axis=-1)
    ys, xs = np.nonzero(mask)
    y0, x0 = ys.min(), xs.min()
    for (i, j), value in np.ndenumerate(acc):
        pixel = tuple(image[y0 + i * 64 + 3, x0 + j * 64 + 3])
        expected = viz.NONFINITE_COLOR if np.isnan(value) else tuple(VIRIDIS[round(value * 255)])
        assert pixel == expected, (i, j)
    with pytest.raises(ValueError, match="thresholds"):
        panels.grid_heatmap(acc, [0.25], [20, 25, 30])
    assert panels.grid_heatmap([[0.5, 0.6]], [0.25], [20, 30]).ndim == 3  # a single IoU row


def test_save_png_writes_rgb_in_the_right_channel_order(tmp_path):
    red = np.zeros((4, 6, 3), np.uint8)
    red[..., 0] = 255
    path = viz.save_png(tmp_path / "sub" / "red.png", red)
    back = cv2.imread(str(path))  # OpenCV reads BGR
    assert back.shape == (4, 6, 3) and (back[..., 2] == 255).all() and (back[..., :2] == 0).all()


def test_evaluation_panels_pick_the_worst_and_best_images():
    g = torch.Generator().manual_seed(1)
    entries = []
    for i, iou in enumerate([0.9, 0.1, 0.5, 0.1, 0.7]):
        outputs = {k: torch.rand(1, 1, 16, 16, generator=g) for k in ("quality", "cos", "sin")}
        outputs["opening"] = torch.rand(1, 1, 16, 16, generator=g)
        outputs["curves"] = torch.rand(1, 24, 16, 16, generator=g) * 2 - 1
        pred = torch.tensor([[8.0, 8.0, 0.1 * i, 6.0, 3.0]])
        rgb = torch.rand(3, 16, 16, generator=g) * 0.2
        entries.append({"id": f"im{i}", "best_iou": iou, "rgb_dark": rgb, "outputs": outputs})
        entries[-1].update(pred=pred, target=pred)
    pictures = panels.evaluation_panels(entries, 150.0, num_panels=2, tile=32)
    assert set(pictures) == {"worst", "best", "iterations", "per_image"}
    assert set(pictures["per_image"]) == {"im1", "im3", "im0", "im4"}  # ties broken by id

    def rows(*ids):
        tiles = []
        for name in ids:
            r = entries[int(name[2:])]
            title = f"{name} iou={r['best_iou']:.2f}"
            tiles.append(
                panels.output_panel(
                    r["rgb_dark"], r["outputs"], 0, r["pred"], r["target"], 150.0, title, 32
                )
            )
        return viz.image_grid(tiles, ncols=1)

    assert np.array_equal(pictures["worst"], rows("im1", "im3"))
    assert np.array_equal(pictures["best"], rows("im0", "im4"))
    best = entries[0]
    strip = panels.output_strip(best["rgb_dark"], best["outputs"], 0, title="im0")
    assert np.array_equal(pictures["iterations"], strip)  # Fig. 4 of the best image
    for entry in entries:
        del entry["outputs"]["curves"]
    assert panels.evaluation_panels(entries, 150.0, 2, tile=32)["iterations"] is None
    assert (
        panels.evaluation_panels([], 150.0, 2) == {}
        and panels.evaluation_panels(entries, 150.0, 0) == {}
    )
