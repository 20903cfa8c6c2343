"""Cornell reader: rectangle files (real quirks), discovery and object ids, loading, point clouds."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
import torch

from vergnet.data import pcd as pcd_module
from vergnet.data.cornell import (
    block_object_id,
    discover_cornell,
    discover_cornell_report,
    load_cornell,
    load_cornell_grasps,
    read_cornell_rectangles,
    read_id_map,
)
from vergnet.data.pcd import convert_dataset, main, pcd_to_depth, read_pcd_points
from vergnet.data.sample import DataError

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CORNELL_ROOT = SHARED / "cornell"
CORNELL = CORNELL_ROOT / "01"
REAL_IDS = [
    "0100", "0108", "0112", "0115", "0120", "0122", "0126", "0138", "0143",
    "0154", "0156", "0163", "0165", "0167", "0175", "0182", "0188", "0194",
]  # fmt: skip


@pytest.fixture
def real():
    if not CORNELL.is_dir():
        pytest.skip(f"real Cornell samples absent at {CORNELL} (only in the dev workspace)")
    return CORNELL


def write(path: Path, text: str, newline: str = "\n") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text.replace("\n", newline).encode())
    return path


# ------------------------------------------------------------------ rectangle files


def test_rectangles_crlf_trailing_spaces_blank_lines(tmp_path):
    text = "0 0 \n10 0 \n10 4 \n0 4\n\n  \n"
    corners, skipped = read_cornell_rectangles(write(tmp_path / "r.txt", text, "\r\n"))
    assert skipped == 0 and corners.dtype == torch.float32
    assert corners.tolist() == [[[0, 0], [10, 0], [10, 4], [0, 4]]]


def test_grasps_hand_computed(tmp_path):
    # rectangle 1: opening along +x (angle 0); rectangle 2: opening pointing up on screen (-y),
    # i.e. anticlockwise 90 degrees, which wraps to -pi/2 (same rectangle).
    text = "0 0\n10 0\n10 4\n0 4\n5 20\n5 10\n8 10\n8 20\n"
    grasps = load_cornell_grasps(write(tmp_path / "r.txt", text))
    expected = torch.tensor([[5.0, 2.0, 0.0, 10.0, 4.0], [6.5, 15.0, -math.pi / 2, 10.0, 3.0]])
    torch.testing.assert_close(grasps, expected)


def test_rectangles_nan_skipped_and_empty_file(tmp_path):
    text = "NaN NaN\n1 1\n2 2\nNaN NaN\n0 0\n10 0\n10 4\n0 4\n"
    corners, skipped = read_cornell_rectangles(write(tmp_path / "r.txt", text))
    assert skipped == 1 and corners.shape == (1, 4, 2)
    corners, skipped = read_cornell_rectangles(write(tmp_path / "e.txt", ""))
    assert corners.shape == (0, 4, 2) and skipped == 0
    assert load_cornell_grasps(tmp_path / "e.txt").shape == (0, 5)


@pytest.mark.parametrize(
    "text, line, what",
    [
        ("0 0\n1 0\n1 1\n0 1\n5 5\n6 5\n", "line 5", "not a multiple of 4"),
        ("0 0\n1 0\nabc 1\n0 1\n", "line 3", "non-numeric"),
        ("0 0\n1 0 7\n1 1\n0 1\n", "line 2", "expected 'x y'"),
        ("0 0\n\n1 1\n0 1\n", "line 2", "expected 'x y'"),
    ],
)
def test_rectangle_errors_name_file_and_line(tmp_path, text, line, what):
    path = write(tmp_path / "pcd0999cpos.txt", text, "\r\n")
    with pytest.raises(DataError, match="pcd0999cpos.txt") as info:
        read_cornell_rectangles(path)
    assert line in str(info.value) and what in str(info.value)


def test_real_rectangle_counts(real):
    for number in REAL_IDS:
        for kind in ("cpos", "cneg"):
            path = real / f"pcd{number}{kind}.txt"
            lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
            nan_rects = sum(
                "nan" in "".join(lines[i : i + 4]).lower() for i in range(0, len(lines), 4)
            )
            corners, skipped = read_cornell_rectangles(path)
            assert skipped == nan_rects
            assert corners.shape == (len(lines) // 4 - nan_rects, 4, 2), path.name
            assert torch.isfinite(corners).all()
    corners, skipped = read_cornell_rectangles(real / "pcd0165cpos.txt")
    assert skipped == 1 and corners.shape[0] == 2  # 12 lines, one NaN rectangle
    assert read_cornell_rectangles(real / "pcd0154cneg.txt")[0].shape == (0, 4, 2)
    assert b"\r\n" in (real / "pcd0100cpos.txt").read_bytes()  # the CRLF case is really exercised


def test_real_grasps_match_independent_computation(real):
    corners = np.loadtxt(real / "pcd0100cpos.txt").reshape(-1, 4, 2)
    grasps = load_cornell_grasps(real / "pcd0100cpos.txt").double()
    edge = corners[:, 1] - corners[:, 0]
    np.testing.assert_allclose(grasps[:, :2], corners.mean(axis=1), atol=1e-3)
    np.testing.assert_allclose(grasps[:, 3], np.hypot(edge[:, 0], edge[:, 1]), atol=1e-3)
    np.testing.assert_allclose(
        grasps[:, 4], np.linalg.norm(corners[:, 2] - corners[:, 1], axis=1), atol=1e-3
    )
    # opening direction (cos a, -sin a) is parallel to p0->p1 (up to the half-turn wrap)
    a = grasps[:, 2].numpy()
    cross = np.cos(a) * edge[:, 1] - (-np.sin(a)) * edge[:, 0]
    np.testing.assert_allclose(cross / np.hypot(edge[:, 0], edge[:, 1]), 0.0, atol=1e-4)
    assert (a >= -math.pi / 2).all() and (a < math.pi / 2).all()


# ------------------------------------------------------------------ discovery and object ids


def make_image(
    folder: Path, number: int, *, cpos=True, cneg=True, tiff=True, cloud=False, hw=(6, 8)
):
    """Write a tiny Cornell image: RGB, rectangles, d.tiff and/or an ASCII point cloud."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"pcd{number:04d}"
    h, w = hw
    cv2.imwrite(str(folder / f"{stem}r.png"), np.full((h, w, 3), 100, np.uint8))
    if cpos:
        write(folder / f"{stem}cpos.txt", "1 1 \n5 1 \n5 3 \n1 3\n", "\r\n")
    if cneg:
        write(folder / f"{stem}cneg.txt", "")
    if tiff:
        tifffile.imwrite(folder / f"{stem}d.tiff", np.full((h, w), 1.0, np.float32))
    if cloud:
        rows, cols = np.mgrid[0:h, 0:w]
        write_pcd(folder / f"{stem}.txt", rows.ravel(), cols.ravel(), np.full(h * w, 800.0), w)
    return stem


def write_pcd(path: Path, rows, cols, x_mm, width, y_mm=None, z_mm=None, header_points=True):
    """ASCII PCD like Cornell's: x forward (mm), index = row * width + col, CRLF endings."""
    n = len(rows)
    y_mm = np.zeros(n) if y_mm is None else y_mm
    z_mm = np.zeros(n) if z_mm is None else z_mm
    header = [
        "# .PCD v.7 - Point Cloud Data file format",
        "FIELDS x y z rgb index",
        "SIZE 4 4 4 4 4",
        "TYPE F F F F U",
        "COUNT 1 1 1 1 1",
        f"WIDTH {n}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        *([f"POINTS {n}"] if header_points else []),
        "DATA ascii",
    ]
    body = [
        f"{x:.4f} {y:.4f} {z:.4f} 4.2108e+06 {r * width + c}"
        for x, y, z, r, c in zip(x_mm, y_mm, z_mm, rows, cols)
    ]
    return write(path, "\n".join(header + body) + "\n", "\r\n")


def test_discover_real_layouts(real):
    for root in (CORNELL_ROOT, real):  # <root>/<NN>/ and files directly under root
        records, problems = discover_cornell_report(root)
        assert problems == []
        assert [r.id for r in records] == [f"pcd{n}" for n in REAL_IDS]
        first = records[0]
        assert first.rgb_path == real / "pcd0100r.png"
        assert first.depth_path == real / "pcd0100d.tiff"
        assert first.grasps_path == real / "pcd0100cpos.txt"
        assert first.extra == {"negatives": real / "pcd0100cneg.txt"}  # no point clouds shipped
        assert first.object_id == "block0100" and records[-1].object_id == "block0190"
    assert discover_cornell(real) == records


def test_block_fallback_rule():
    assert block_object_id(100) == block_object_id(109) == "block0100"
    assert block_object_id(110) == "block0110" and block_object_id(7) == "block0000"
    assert block_object_id(123, block_size=5) == "block0120"


def test_discover_problems_and_sorting(tmp_path):
    make_image(tmp_path / "02", 205)
    make_image(tmp_path / "01", 101, cneg=False)
    make_image(tmp_path / "01", 100)
    make_image(tmp_path / "01", 102, cpos=False)
    make_image(tmp_path / "01", 103, tiff=False)  # no depth at all
    make_image(tmp_path / "01", 104, tiff=False, cloud=True)
    cv2.imwrite(str(tmp_path / "pcdb_0001r.png"), np.zeros((2, 2, 3), np.uint8))  # background
    records, problems = discover_cornell_report(tmp_path)
    assert [r.id for r in records] == ["pcd0100", "pcd0101", "pcd0104", "pcd0205"]
    assert "negatives" not in records[1].extra
    assert records[2].depth_path is None and records[2].extra["pcd"].name == "pcd0104.txt"
    assert [r.object_id for r in records] == ["block0100", "block0100", "block0100", "block0200"]
    joined = "\n".join(map(str, problems))
    assert len(problems) == 3
    assert [p.image for p in problems if p.skipped] == ["pcd0102", "pcd0103"]
    assert "pcd0101: missing pcd0101cneg.txt" in joined
    assert "pcd0102: missing pcd0102cpos.txt, skipped" in joined
    assert "pcd0103: missing pcd0103d.tiff and pcd0103.txt, skipped" in joined
    with pytest.raises(FileNotFoundError, match="not a directory"):
        discover_cornell(tmp_path / "nothing")


def test_id_map_csv_dict_and_default(tmp_path):
    for n in (100, 101, 102):
        make_image(tmp_path / "01", n)
    csv_path = write(tmp_path / "ids.csv", "image_id,object_id\npcd0100,17\n101,17\n\n", "\r\n")
    assert read_id_map(csv_path) == {100: "17", 101: "17"}
    records, problems = discover_cornell_report(tmp_path, id_map=csv_path)
    assert [r.object_id for r in records] == ["17", "17", "block0100"]
    assert [str(p) for p in problems] == ["pcd0102: not in the id map, object id block0100"]
    assert not problems[0].skipped
    records = discover_cornell(tmp_path, id_map={"pcd0100": 3, 101: "4", "0102": 5})
    assert [r.object_id for r in records] == ["3", "4", "5"]
    write(tmp_path / "object_ids.csv", "image_id,object_id\npcd0100,a\npcd0101,b\npcd0102,b\n")
    assert [r.object_id for r in discover_cornell(tmp_path)] == ["a", "b", "b"]


@pytest.mark.parametrize(
    "text, line",
    [
        ("image_id,object_id\npcd0100\n", "line 2"),
        ("image_id,object_id\npcd0100,1\nfoo,2\n", "line 3"),
        ("image_id,object_id\npcd0100,1\n100,2\n", "line 3"),
    ],
)
def test_id_map_errors(tmp_path, text, line):
    with pytest.raises(DataError, match=rf"ids\.csv: {line}"):
        read_id_map(write(tmp_path / "ids.csv", text))


# ------------------------------------------------------------------ loading


def test_load_real_samples(real):
    records = {r.id: r for r in discover_cornell(real)}
    sample = load_cornell(records["pcd0165"])
    assert sample.rgb.shape == (480, 640, 3) and sample.rgb.dtype == np.float32
    assert 0.0 <= sample.rgb.min() and sample.rgb.max() <= 1.0
    assert sample.depth.shape == (480, 640) and sample.depth.dtype == np.float32
    assert (sample.depth > 0).all() and 0.7 < float(np.median(sample.depth)) < 2.0  # metres
    assert sample.grasps.shape == (2, 5) and sample.skipped == 1 and sample.mask is None
    assert sample.negatives.shape == (3, 5) and sample.object_id == "block0160"
    empty_neg = load_cornell(records["pcd0154"])
    assert empty_neg.negatives.shape == (0, 5) and empty_neg.grasps.shape == (6, 5)


def test_load_from_point_cloud_when_no_tiff(tmp_path):
    make_image(tmp_path / "01", 104, tiff=False, cloud=True)
    (record,) = discover_cornell(tmp_path)
    sample = load_cornell(record)
    assert sample.depth.shape == (6, 8)
    np.testing.assert_allclose(sample.depth, 0.8, rtol=1e-6)  # 800 mm forward -> 0.8 m
    assert sample.grasps.tolist() == [[3.0, 2.0, 0.0, 4.0, 2.0]]
    assert sample.negatives.shape == (0, 5)


def test_load_rejects_depth_rgb_size_mismatch(tmp_path):
    stem = make_image(tmp_path, 100)
    tifffile.imwrite(tmp_path / f"{stem}d.tiff", np.ones((5, 5), np.float32))
    with pytest.raises(DataError, match=r"pcd0100d\.tiff.*!= RGB shape"):
        load_cornell(discover_cornell(tmp_path)[0])


# ------------------------------------------------------------------ point clouds


def test_pcd_round_trip_pixels_range_and_holes(tmp_path):
    h, w = 12, 16
    rows, cols = np.mgrid[0:h, 0:w]
    rows, cols = rows.ravel(), cols.ravel()
    hole = (rows >= 4) & (rows < 7) & (cols >= 5) & (cols < 9)
    keep = ~hole
    keep[0] = False  # a hole in the image corner too
    x = 1000.0 + 10.0 * rows  # forward distance grows down the image
    y = 5.0 * cols
    z = np.full_like(x, -100.0)
    path = write_pcd(tmp_path / "pcd0001.txt", rows[keep], cols[keep], x[keep], w, y[keep], z[keep])
    expected = (np.sqrt(x**2 + y**2 + z**2) / 1000.0).reshape(h, w)

    raw = pcd_to_depth(path, shape=(h, w), inpaint=False)
    assert raw.dtype == np.float32 and raw.shape == (h, w)
    assert (raw[hole.reshape(h, w)] == 0).all() and raw[0, 0] == 0
    np.testing.assert_allclose(raw[keep.reshape(h, w)], expected[keep.reshape(h, w)], rtol=1e-6)

    filled = pcd_to_depth(path, shape=(h, w))
    assert (filled > 0).all()
    np.testing.assert_array_equal(filled[keep.reshape(h, w)], raw[keep.reshape(h, w)])
    np.testing.assert_allclose(filled, expected, atol=0.02)  # holes close to the smooth surface


def test_pcd_without_points_header_and_default_shape(tmp_path):
    path = write_pcd(tmp_path / "p.txt", [479], [639], [1500.0], 640, header_points=False)
    depth = pcd_to_depth(path, inpaint=False)
    assert (
        depth.shape == (480, 640) and depth[479, 639] == pytest.approx(1.5) and depth.sum() == 1.5
    )
    points, columns = read_pcd_points(path)
    assert points.shape == (1, 5) and columns["index"] == 4


def test_pcd_errors_name_file_and_line(tmp_path):
    good = write_pcd(tmp_path / "pcd0002.txt", [0, 0, 1], [0, 1, 0], [900.0] * 3, 4)
    lines = good.read_text().splitlines()  # 10 header lines, points on lines 11-13
    cases = {
        "nonnum": (lines[:11] + ["1.0 2.0 x 0 1"] + lines[12:], "line 12: non-numeric"),
        "short": (lines[:12] + ["1.0 2.0 3.0 0"], "line 13: expected 5 values"),
        "count": ([ln for ln in lines if not ln.startswith("POINTS")] + [], None),
        "truncated": (lines[:-1], "header says POINTS 3 but 2 points"),
        "nodata": (lines[:9], "no 'DATA ascii'"),
        "binary": (lines[:9] + ["DATA binary"], "line 10: only 'DATA ascii'"),
        "nofield": ([ln.replace(" index", " idx") for ln in lines], "lack 'index'"),
        "badindex": (lines[:12] + ["900 0 0 0 99"], "pixel index 99 outside a 2x4 image"),
    }
    for name, (content, message) in cases.items():
        path = write(tmp_path / f"{name}.txt", "\n".join(content) + "\n")
        if message is None:
            assert pcd_to_depth(path, shape=(2, 4), inpaint=False).sum() == pytest.approx(2.7)
            continue
        with pytest.raises(DataError, match=rf"{name}\.txt") as info:
            pcd_to_depth(path, shape=(2, 4), inpaint=False)
        assert message in str(info.value), (name, str(info.value))


def test_pcd_cli(tmp_path, capsys, monkeypatch):
    for n in (100, 101, 102):
        make_image(tmp_path / "01", n, tiff=(n == 101), cloud=True)
    write(tmp_path / "01" / "pcd0103.txt", "garbage\n")
    before = tifffile.imread(tmp_path / "01" / "pcd0101d.tiff")

    shape = ["--shape", "6", "8"]
    assert main([str(tmp_path), *shape]) == 1  # one failure
    out = capsys.readouterr()
    assert "written 2, skipped existing 1, failed 1" in out.out
    assert "pcd0103.txt" in out.out + out.err
    written = tifffile.imread(tmp_path / "01" / "pcd0100d.tiff")
    assert written.dtype == np.float32 and written.shape == (6, 8)
    np.testing.assert_allclose(written, 0.8, rtol=1e-6)
    np.testing.assert_array_equal(tifffile.imread(tmp_path / "01" / "pcd0101d.tiff"), before)
    assert not (tmp_path / "01" / "pcd0103d.tiff").exists()
    assert not list(tmp_path.rglob("*.tmp"))
    # the written depth is what discovery + loading then read
    records = {r.id: r for r in discover_cornell(tmp_path)}
    assert records["pcd0100"].depth_path == tmp_path / "01" / "pcd0100d.tiff"

    (tmp_path / "01" / "pcd0103.txt").unlink()
    assert main([str(tmp_path), "--overwrite", *shape]) == 0
    assert "written 3, skipped existing 0, failed 0" in capsys.readouterr().out

    # interrupted write: the temporary file is removed and no target appears
    def boom(path, array):
        Path(path).write_bytes(b"half")
        raise KeyboardInterrupt

    (tmp_path / "01" / "pcd0100d.tiff").unlink()
    monkeypatch.setattr(pcd_module.tifffile, "imwrite", boom)
    with pytest.raises(KeyboardInterrupt):
        convert_dataset(tmp_path, shape=(6, 8))
    assert not (tmp_path / "01" / "pcd0100d.tiff").exists()
    assert not list(tmp_path.rglob("*.tmp"))
