"""Jacquard reader: grasp files, the angle sign (checked on real samples), depth, masks, discovery."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
import torch

from vergnet.data.depth import read_depth
from vergnet.data.jacquard import (
    discover_jacquard,
    discover_jacquard_report,
    load_jacquard,
    load_jacquard_grasps,
)
from vergnet.data.sample import DataError
from vergnet.grasp import grasps_to_corners

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
JACQUARD = SHARED / "jacquard"


@pytest.fixture(scope="module")
def real_records():
    if not JACQUARD.is_dir():
        pytest.skip(f"real Jacquard samples absent at {JACQUARD} (only in the dev workspace)")
    records, problems = discover_jacquard_report(JACQUARD)
    assert problems == [] and len(records) == 10
    return records


def write(path: Path, text: str, newline: str = "\n") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text.replace("\n", newline).encode())
    return path


# ------------------------------------------------------------------ grasp files


def test_grasps_generated_file(tmp_path):
    path = write(tmp_path / "g.txt", " 10;20;0;30;8 \n10;20;90;30;8\n5.5;6.5;45;12;4\n\n", "\r\n")
    grasps = load_jacquard_grasps(path)
    assert grasps.dtype == torch.float32 and grasps.shape == (3, 5)
    torch.testing.assert_close(
        grasps[:, [0, 1, 3, 4]],
        torch.tensor([[10.0, 20, 30, 8], [10, 20, 30, 8], [5.5, 6.5, 12, 4]]),
    )
    a = grasps[:, 2]
    assert (a >= -math.pi / 2).all() and (a < math.pi / 2).all()
    assert a[0] == 0 and a[1] == pytest.approx(-math.pi / 2)  # 90 and -90 degrees are one rectangle
    assert abs(a[2]) == pytest.approx(math.pi / 4)
    assert load_jacquard_grasps(write(tmp_path / "e.txt", "")).shape == (0, 5)


@pytest.mark.parametrize(
    "text, message",
    [
        ("1;2;3;4;5\n1;2;3;4\n", "line 2: expected 'x;y;theta;w;h'"),
        ("1;2;3;4;5\n1;2;3;4;5\n1;2;a;4;5\n", "line 3: non-numeric"),
        ("1;2;nan;4;5\n", "line 1: non-finite"),
        ("1 2 3 4 5\n", "line 1: expected"),
    ],
)
def test_grasp_errors_name_file_and_line(tmp_path, text, message):
    with pytest.raises(DataError, match="0_obj_grasps.txt") as info:
        load_jacquard_grasps(write(tmp_path / "0_obj_grasps.txt", text))
    assert message in str(info.value)


def test_real_grasps_columns(real_records):
    for record in real_records:
        table = np.loadtxt(record.grasps_path, delimiter=";", ndmin=2)
        grasps = load_jacquard_grasps(record.grasps_path)
        assert grasps.shape == (len(table), 5)
        np.testing.assert_allclose(grasps[:, [0, 1, 3, 4]], table[:, [0, 1, 3, 4]], rtol=1e-6)
        # the angle is theta up to its sign and the half-turn wrap
        theta = np.deg2rad(table[:, 2])
        doubled = 2 * grasps[:, 2].double().numpy()
        assert np.allclose(np.cos(doubled), np.cos(2 * theta), atol=1e-5)


# ------------------------------------------------------------------ the angle sign


def _on_mask(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) float (x, y) -> (N,) bool: the nearest pixel is inside the image and on the mask."""
    xy = np.round(points).astype(np.int64)
    h, w = mask.shape
    inside = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
    out = np.zeros(len(xy), dtype=bool)
    out[inside] = mask[xy[inside, 1], xy[inside, 0]]
    return out


def _fingers_off_object(grasps: torch.Tensor, mask: np.ndarray) -> np.ndarray:
    """(M,) bool: centre on the object, both finger positions (jaw-edge midpoints) off it."""
    corners = grasps_to_corners(grasps.double()).numpy()
    finger_a = (corners[:, 1] + corners[:, 2]) / 2  # midpoint of the jaw edge p1->p2
    finger_b = (corners[:, 3] + corners[:, 0]) / 2  # midpoint of the jaw edge p3->p0
    centre = corners.mean(axis=1)
    return _on_mask(mask, centre) & ~_on_mask(mask, finger_a) & ~_on_mask(mask, finger_b)


def test_angle_sign_rectangles_straddle_the_object(real_records):
    """A grasp closes across the object: its two fingers sit off the object on either side.

    With the reader's sign this holds for most real grasps (72 % over the 10 samples) and much
    more often than with the opposite sign (30 %); on no sample is the opposite sign better
    (symmetric objects tie). Flipping the sign in the reader makes this test fail.
    """
    chosen_hits = opposite_hits = total = 0
    for record in real_records:
        mask = cv2.imread(str(record.extra["mask"]), cv2.IMREAD_GRAYSCALE) > 0
        grasps = load_jacquard_grasps(record.grasps_path)
        mirrored = grasps.clone()
        mirrored[:, 2] = -mirrored[:, 2]  # the same file read with the opposite angle sign
        chosen = _fingers_off_object(grasps, mask).sum()
        opposite = _fingers_off_object(mirrored, mask).sum()
        assert chosen >= opposite, (record.id, chosen, opposite, len(grasps))
        chosen_hits, opposite_hits, total = (
            chosen_hits + chosen,
            opposite_hits + opposite,
            total + len(grasps),
        )
    assert chosen_hits / total > 0.6, chosen_hits / total
    assert opposite_hits / total < 0.45, opposite_hits / total
    assert chosen_hits > 1.8 * opposite_hits


# ------------------------------------------------------------------ depth, mask, loading


def test_real_depth_lzw_and_units(real_records):
    record = real_records[0]
    with tifffile.TiffFile(record.depth_path) as tif:
        assert tif.pages[0].compression == tifffile.COMPRESSION.LZW  # the decoder is really used
    depth = read_depth(record.depth_path)
    assert depth.shape == (1024, 1024) and depth.dtype == np.float32
    assert 1.2 < depth.min() and depth.max() < 1.7  # metres, camera ~1.5 m above the table


def test_real_load_perfect_and_stereo(real_records):
    record = real_records[0]
    perfect = load_jacquard(record)
    assert perfect.rgb.shape == (1024, 1024, 3) and perfect.rgb.dtype == np.float32
    assert 0 <= perfect.rgb.min() and perfect.rgb.max() <= 1
    assert perfect.mask.shape == (1024, 1024) and perfect.mask.dtype == bool
    assert 0.005 < perfect.mask.mean() < 0.5
    assert perfect.negatives.shape == (0, 5) and perfect.object_id == record.object_id
    # grasp centres lie on the object mask
    assert _on_mask(perfect.mask, perfect.grasps[:, :2].numpy()).mean() > 0.7

    raw = read_depth(record.extra["stereo_depth"])
    holes = raw == -1
    assert holes.sum() > 1000  # this sample really has invalid stereo pixels
    stereo = load_jacquard(record, depth="stereo").depth
    assert (stereo > 0).all() and np.isfinite(stereo).all()
    np.testing.assert_array_equal(stereo[~holes], raw[~holes])
    # filled values are close to the true depth (the perfect render) at the holes
    assert np.median(np.abs(stereo[holes] - perfect.depth[holes])) < 0.03
    with pytest.raises(ValueError, match="perfect' or 'stereo"):
        load_jacquard(record, depth="kinect")


def test_discover_real_layout(real_records):
    names = sorted(p.name for p in JACQUARD.iterdir() if p.is_dir())
    assert [r.object_id for r in real_records] == names
    for record in real_records:
        stem = f"0_{record.object_id}"
        folder = JACQUARD / record.object_id
        assert record.id == stem and record.rgb_path == folder / f"{stem}_RGB.png"
        assert record.depth_path == folder / f"{stem}_perfect_depth.tiff"
        assert record.grasps_path == folder / f"{stem}_grasps.txt"
        assert record.extra == {
            "mask": folder / f"{stem}_mask.png",
            "stereo_depth": folder / f"{stem}_stereo_depth.tiff",
        }
    assert discover_jacquard(JACQUARD) == real_records


def make_image(folder: Path, index: int, obj: str, skip: tuple[str, ...] = (), hw=(8, 10)):
    stem = f"{index}_{obj}"
    h, w = hw
    mask = np.zeros((h, w), np.uint8)
    mask[3:5, 4:6] = 255  # a 2x2 object
    files = {
        "RGB.png": lambda p: cv2.imwrite(str(p), np.full((h, w, 3), 128, np.uint8)),
        "mask.png": lambda p: cv2.imwrite(str(p), mask),
        "perfect_depth.tiff": lambda p: tifffile.imwrite(
            p, np.full((h, w), 1.5, np.float32), compression="lzw"
        ),
        "stereo_depth.tiff": lambda p: tifffile.imwrite(
            p, np.where(np.eye(h, w, dtype=bool), -1.0, 1.4).astype(np.float32), compression="lzw"
        ),
        "grasps.txt": lambda p: write(p, "4;4;30;6;2\n", "\r\n"),
    }
    (folder / obj).mkdir(parents=True, exist_ok=True)
    for suffix, make in files.items():
        if suffix not in skip:
            make(folder / obj / f"{stem}_{suffix}")


def test_discover_generated_layouts_and_problems(tmp_path):
    make_image(tmp_path, 1, "bbb")
    make_image(tmp_path, 0, "bbb")
    make_image(tmp_path, 10, "aaa", skip=("mask.png", "stereo_depth.tiff"))
    make_image(tmp_path, 2, "aaa")
    make_image(tmp_path, 3, "ccc", skip=("grasps.txt",))
    make_image(tmp_path, 4, "ddd", skip=("perfect_depth.tiff",))
    make_image(tmp_path / "Jacquard_Dataset_1", 0, "eee")  # <root>/<part>/<object>/
    records, problems = discover_jacquard_report(tmp_path)
    assert [r.id for r in records] == ["2_aaa", "10_aaa", "0_bbb", "1_bbb", "0_eee"]
    assert [r.object_id for r in records] == ["aaa", "aaa", "bbb", "bbb", "eee"]
    assert records[1].extra == {}
    assert sorted(map(str, problems)) == [
        "10_aaa: missing 10_aaa_mask.png",
        "10_aaa: missing 10_aaa_stereo_depth.tiff",
        "3_ccc: missing 3_ccc_grasps.txt, skipped",
        "4_ddd: missing 4_ddd_perfect_depth.tiff, skipped",
    ]
    assert sorted(p.image for p in problems if p.skipped) == ["3_ccc", "4_ddd"]
    assert {p.kind for p in problems if p.skipped} == {"missing labels", "missing depth"}
    with pytest.raises(FileNotFoundError, match="not a directory"):
        discover_jacquard(tmp_path / "nope")


def test_load_generated_sample(tmp_path):
    make_image(tmp_path, 0, "obj")
    make_image(tmp_path, 1, "obj", skip=("stereo_depth.tiff", "mask.png"))
    first, second = discover_jacquard(tmp_path)
    sample = load_jacquard(first, depth="stereo")
    assert sample.depth.shape == (8, 10) and (sample.depth > 0).all()
    np.testing.assert_allclose(sample.depth, 1.4, rtol=1e-6)  # -1 diagonal filled from 1.4 around
    assert sample.mask.sum() == 4 and sample.grasps.shape == (1, 5)
    assert load_jacquard(second).mask is None
    with pytest.raises(DataError, match="no stereo depth"):
        load_jacquard(second, depth="stereo")
    tifffile.imwrite(first.depth_path, np.full((4, 4), 1.5, np.float32))
    with pytest.raises(DataError, match=r"perfect_depth\.tiff.*!= RGB shape"):
        load_jacquard(first)
