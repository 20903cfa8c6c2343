"""The synthetic dataset: real on-disk formats, grasp geometry, depth relief, determinism, caching."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
import torch

from vergnet.data import synthetic as syn
from vergnet.grasp import grasps_to_corners, jacquard_to_grasps, wrap_angle

SIZE = (240, 320)  # (height, width): scale s = 0.5 of Cornell's
SCALE = min(SIZE) / 480
CORNELL = {"num_images": 8, "num_objects": 3, "seed": 0, "image_size": SIZE}
NUMBER = re.compile(r"^-?\d+\.\d{2} -?\d+\.\d{2}$")


def _reader(name: str):
    """The project's reader module, or skip (it is written separately)."""
    return pytest.importorskip(f"vergnet.data.{name}", reason=f"vergnet.data.{name} not available")


@pytest.fixture(scope="module")
def cornell_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("synthetic") / "cornell"
    return syn.generate_synthetic(out, progress=False, workers=1, **CORNELL)


@pytest.fixture(scope="module")
def scenes() -> list[syn.Scene]:
    """Half thin, half thick objects, one image each (what generate_synthetic would write)."""
    params = {
        "num_images": 12,
        "num_objects": 12,
        "seed": 3,
        "image_size": SIZE,
        "thin_fraction": 0.5,
    }
    return [scene for _, scene in syn.iter_scenes(**params)]


def _same_grasps(a: torch.Tensor, b: torch.Tensor, atol: float) -> bool:
    if a.shape != b.shape:
        return False
    angle_gap = wrap_angle(a[:, 2] - b[:, 2]).abs()
    rest = torch.cat([(a[:, :2] - b[:, :2]).abs(), (a[:, 3:] - b[:, 3:]).abs()], dim=1)
    return bool((rest <= atol).all() and (angle_gap <= 1e-3).all())


def _on_mask(mask: np.ndarray, x, y) -> np.ndarray:
    """``mask`` at the nearest pixels of (x, y); False outside the image."""
    col, row = np.rint(np.asarray(x)).astype(int), np.rint(np.asarray(y)).astype(int)
    inside = (col >= 0) & (col < mask.shape[1]) & (row >= 0) & (row < mask.shape[0])
    return np.where(
        inside, mask[row.clip(0, mask.shape[0] - 1), col.clip(0, mask.shape[1] - 1)], False
    )


# --------------------------------------------------------------------------------------------
# Files on disk
# --------------------------------------------------------------------------------------------


def test_cornell_files_are_in_the_real_format(cornell_dir):
    stems = [f"pcd{100 + i:04d}" for i in range(8)]
    for stem in stems:
        folder = cornell_dir / "01"
        rgb = cv2.imread(str(folder / f"{stem}r.png"), cv2.IMREAD_UNCHANGED)
        assert rgb.shape == (*SIZE, 3) and rgb.dtype == np.uint8
        depth = tifffile.imread(folder / f"{stem}d.tiff")
        assert depth.dtype == np.float32 and depth.shape == SIZE
        valid = depth[depth > 0]
        assert 0.4 < valid.min() and valid.max() < 1.3  # metres; the floor may show behind
        assert 0 < (depth == 0).mean() < 0.1  # sensor holes, written as 0
        for kind in ("cpos", "cneg"):
            lines = (folder / f"{stem}{kind}.txt").read_text().splitlines()
            assert len(lines) % 4 == 0 and all(NUMBER.match(line) for line in lines)
        assert (folder / f"{stem}cpos.txt").read_text().count("\n") >= 4
    manifest = json.loads((cornell_dir / syn.MANIFEST).read_text())
    assert manifest["counts"]["images"] == 8 and manifest["counts"]["objects"] == 3
    assert manifest["params"]["image_size"] == list(SIZE)


def test_object_ids_map_every_image_to_one_object(cornell_dir):
    with (cornell_dir / syn.ID_MAP).open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["image_id", "object_id"]
    ids = {image: int(obj) for image, obj in rows[1:]}
    assert sorted(ids) == [f"pcd{100 + i:04d}" for i in range(8)]
    sequence = [ids[k] for k in sorted(ids)]
    assert sequence == sorted(sequence)  # contiguous runs, like Cornell
    assert set(sequence) == {0, 1, 2} and min(sequence.count(o) for o in {0, 1, 2}) >= 2
    manifest = json.loads((cornell_dir / syn.MANIFEST).read_text())
    for entry in manifest["objects"]:
        assert all(ids[stem] == entry["object_id"] for stem in entry["images"])


def test_cornell_reader_loads_what_was_generated(cornell_dir):
    cornell = _reader("cornell")
    records = cornell.discover_cornell(cornell_dir)
    assert [r.id for r in records] == [f"pcd{100 + i:04d}" for i in range(8)]
    truth = dict(syn.iter_scenes(**CORNELL))
    for i, record in enumerate(records):
        sample = cornell.load_cornell(record)
        scene = truth[i]
        assert record.object_id == str(scene.spec.object_id)  # from object_ids.csv
        assert sample.rgb.shape == (*SIZE, 3) and 0 <= sample.rgb.min() and sample.rgb.max() <= 1
        assert (sample.depth > 0).all()  # holes inpainted by the reader
        assert np.allclose(sample.rgb * 255, scene.rgb, atol=0.51)
        # "%.2f" corners: centres within 0.01 px, lengths within ~0.02 px
        assert _same_grasps(sample.grasps.double(), torch.from_numpy(scene.grasps), atol=0.03)
        assert _same_grasps(sample.negatives.double(), torch.from_numpy(scene.negatives), atol=0.03)


def test_jacquard_layout_round_trip(tmp_path):
    out = syn.generate_synthetic(
        tmp_path / "jacquard",
        num_images=3,
        num_objects=1,
        layout="jacquard",
        image_size=(256, 256),
        progress=False,
        workers=1,
    )
    truth = dict(
        syn.iter_scenes(num_images=3, num_objects=1, layout="jacquard", image_size=(256, 256))
    )
    name = syn.jacquard_object_name(0)
    for i in range(3):
        stem = out / name / f"{i}_{name}"
        perfect = tifffile.TiffFile(f"{stem}_perfect_depth.tiff")
        assert perfect.pages[0].compression == 5  # LZW, as the real files
        assert np.array_equal(perfect.asarray(), truth[i].depth)
        stereo = tifffile.imread(f"{stem}_stereo_depth.tiff")
        assert (stereo == -1).any() and not ((stereo > -1) & (stereo <= 0)).any()
        mask = cv2.imread(f"{stem}_mask.png", cv2.IMREAD_UNCHANGED)
        assert set(np.unique(mask)) == {0, 255} and np.array_equal(mask > 0, truth[i].mask)
        assert cv2.imread(f"{stem}_RGB.png").shape == (256, 256, 3)
        rows = np.array(
            [
                [float(v) for v in line.split(";")]
                for line in Path(f"{stem}_grasps.txt").read_text().splitlines()
            ]
        )
        back = jacquard_to_grasps(torch.from_numpy(rows))
        assert _same_grasps(back, torch.from_numpy(truth[i].grasps), atol=2e-3)
    jacquard = pytest.importorskip("vergnet.data.jacquard")
    records = jacquard.discover_jacquard(out)
    assert len(records) == 3 and {r.object_id for r in records} == {name}
    sample = jacquard.load_jacquard(records[0])
    assert _same_grasps(sample.grasps.double(), torch.from_numpy(truth[0].grasps), atol=2e-3)
    assert np.array_equal(sample.mask, truth[0].mask)


# --------------------------------------------------------------------------------------------
# Scenes and grasps
# --------------------------------------------------------------------------------------------


def test_grasps_lie_in_the_image_centred_on_the_object(scenes):
    for scene in scenes:
        assert 2 <= len(scene.grasps) <= syn.POSITIVES_RANGE[1]
        corners = grasps_to_corners(torch.from_numpy(scene.grasps)).numpy()
        assert (corners[..., 0] >= 0).all() and (corners[..., 0] <= SIZE[1] - 1).all()
        assert (corners[..., 1] >= 0).all() and (corners[..., 1] <= SIZE[0] - 1).all()
        assert _on_mask(scene.mask, scene.grasps[:, 0], scene.grasps[:, 1]).all()
        opening, jaw = scene.grasps[:, 3], scene.grasps[:, 4]
        assert (opening >= syn.MIN_OPENING * SCALE - 1e-6).all()
        assert (opening <= syn.MAX_OPENING * SCALE + 1e-6).all()
        assert (jaw >= syn.JAW_RANGE[0] * SCALE).all() and (jaw <= syn.JAW_RANGE[1] * SCALE).all()
        assert ((-math.pi / 2 <= scene.grasps[:, 2]) & (scene.grasps[:, 2] < math.pi / 2)).all()


def test_openings_span_the_object_and_the_jaws_lie_off_it(scenes):
    steps = np.arange(0, 200, 0.25)
    for scene in scenes:
        for x, y, a, opening, _ in scene.grasps:
            ux, uy = math.cos(a), -math.sin(a)
            # walk from the centre along +-u until the mask ends: the local width on each side
            for sign in (1, -1):
                inside = _on_mask(scene.mask, x + sign * steps * ux, y + sign * steps * uy)
                reach = steps[np.argmin(inside)]
                assert reach <= opening / 2 + 0.5
        corners = grasps_to_corners(torch.from_numpy(scene.grasps)).numpy()
        t = np.linspace(0, 1, 25)[:, None]
        for start, end in ((1, 2), (3, 0)):  # jaw edges: where the fingers are
            points = corners[:, None, start] * (1 - t) + corners[:, None, end] * t
            assert not _on_mask(scene.mask, points[..., 0], points[..., 1]).any()


def test_negatives_differ_from_positives(scenes):
    for scene in scenes:
        neg, pos = scene.negatives, scene.grasps
        assert len(neg) >= 1
        corners = grasps_to_corners(torch.from_numpy(neg)).numpy()
        assert (corners >= 0).all() and (corners[..., 0] <= SIZE[1] - 1).all()
        gap = np.abs(wrap_angle(torch.from_numpy(neg[:, None, 2] - pos[None, :, 2])).numpy())
        dist = np.hypot(neg[:, None, 0] - pos[None, :, 0], neg[:, None, 1] - pos[None, :, 1])
        close = dist < 0.5 * np.minimum(neg[:, None, 3], pos[None, :, 3])
        assert not (close & (gap < math.radians(30))).any()


def _relief(scene: syn.Scene) -> float:
    """95th percentile of the object's height above a plane fitted to the table around it (m)."""
    ring = cv2.dilate(scene.mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=12) > 0
    ring &= ~cv2.dilate(
        scene.mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=3
    ).astype(bool)
    rows, cols = np.nonzero(ring)
    design = np.stack([cols, rows, np.ones_like(cols)], axis=1).astype(np.float64)
    coef, *_ = np.linalg.lstsq(design, scene.depth[rows, cols], rcond=None)
    rows, cols = np.nonzero(scene.mask)
    plane = np.stack([cols, rows, np.ones_like(cols)], axis=1) @ coef
    return float(np.percentile(plane - scene.depth[rows, cols], 95))


def test_thin_objects_barely_show_in_depth(scenes):
    thin = [_relief(s) for s in scenes if s.spec.thin]
    thick = [_relief(s) for s in scenes if not s.spec.thin]
    assert len(thin) == 6 and len(thick) == 6
    assert max(thin) < 0.005 and min(thick) > 0.008
    for scene in scenes:  # the family names say the same
        assert (scene.spec.family in syn.THIN_FAMILIES) == scene.spec.thin


def test_sensor_depth_is_noisy_with_holes(scenes):
    for scene in scenes:
        holes = scene.sensor_depth == 0
        assert 0.0005 < holes.mean() < 0.1
        error = np.abs(scene.sensor_depth - scene.depth)[~holes]
        assert 0.0003 < error.mean() < 0.003 and error.max() < 0.02


def test_objects_come_in_every_family():
    rng = np.random.default_rng(0)
    thick = {syn.sample_object(rng, 0, False, 1.0).family for _ in range(200)}
    thin = {syn.sample_object(rng, 0, True, 1.0).family for _ in range(200)}
    assert thick == set(syn.THICK_FAMILIES) and thin == set(syn.THIN_FAMILIES)


def test_images_of_one_object_differ():
    scenes = [scene for _, scene in syn.iter_scenes(num_images=3, num_objects=1, image_size=SIZE)]
    assert len({id(s.spec) for s in scenes}) == 1
    assert not np.array_equal(scenes[0].rgb, scenes[1].rgb)
    assert abs(scenes[0].pose.rotation - scenes[1].pose.rotation) > 1e-3


# --------------------------------------------------------------------------------------------
# Determinism, caching, parameters
# --------------------------------------------------------------------------------------------


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_same_seed_gives_identical_bytes(tmp_path, cornell_dir):
    again = syn.generate_synthetic(tmp_path / "again", progress=False, workers=1, **CORNELL)
    assert _files(again) == _files(cornell_dir)
    other = syn.generate_synthetic(
        tmp_path / "other", progress=False, workers=1, **{**CORNELL, "seed": 1}
    )
    a, b = _files(cornell_dir), _files(other)
    assert a.keys() == b.keys() and a["01/pcd0100r.png"] != b["01/pcd0100r.png"]


@pytest.mark.slow
def test_worker_pool_writes_the_same_bytes(tmp_path, cornell_dir):
    pooled = syn.generate_synthetic(tmp_path / "pooled", progress=False, workers=2, **CORNELL)
    assert _files(pooled) == _files(cornell_dir)


def test_ensure_synthetic_caches_and_regenerates_incomplete(tmp_path):
    params = {"num_images": 2, "num_objects": 1, "image_size": (160, 200), "progress": False}
    first = syn.ensure_synthetic(tmp_path, **params)
    assert first.parent == tmp_path and first.name.startswith("cornell-")
    stamp = (first / syn.MANIFEST).stat().st_mtime_ns
    start = time.perf_counter()
    assert syn.ensure_synthetic(tmp_path, **params) == first
    assert time.perf_counter() - start < 0.5 and (first / syn.MANIFEST).stat().st_mtime_ns == stamp
    assert [p.name for p in tmp_path.iterdir()] == [first.name]  # no temporary folder left
    # An interrupted run (no manifest) is not trusted: it is regenerated.
    (first / syn.MANIFEST).unlink()
    (first / "leftover.txt").write_text("partial")
    assert syn.ensure_synthetic(tmp_path, **params) == first
    assert (first / syn.MANIFEST).is_file() and not (first / "leftover.txt").exists()
    assert syn.ensure_synthetic(tmp_path, **{**params, "seed": 5}) != first
    with pytest.raises(ValueError, match="unknown parameter"):
        syn.ensure_synthetic(tmp_path, num_images=2, colour="red")


def test_bad_parameters_are_refused(tmp_path):
    with pytest.raises(ValueError, match="layout"):
        syn.generate_synthetic(tmp_path / "a", num_images=2, layout="coco")
    with pytest.raises(ValueError, match="num_objects"):
        syn.generate_synthetic(tmp_path / "a", num_images=2, num_objects=3)
    with pytest.raises(ValueError, match="image_size"):
        syn.generate_synthetic(tmp_path / "a", num_images=2, image_size=(32, 32))
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(FileExistsError, match="not empty"):
        syn.generate_synthetic(tmp_path / "full", num_images=2)


# What the generator writes, pinned: pixel arrays (not PNG / TIFF bytes, which depend on the encoder
# libraries) and the text files. A change that alters them must bump GENERATOR_VERSION (part of the
# cache key, so stale caches are never reused) and then update these values and the folder names.
PINNED_VERSION = 3
PINNED_CORNELL = {
    "01/pcd0100r.png": "48210dd76fc885d3",
    "01/pcd0103d.tiff": "a19a04fd379b7a9e",
    "01/pcd0107cpos.txt": "1f6a9821296ca8eb",
    "01/pcd0105cneg.txt": "5ba6d6f10d37f446",
    "object_ids.csv": "22503c1827a6cb25",
    "manifest.json": "7d515a6c54d449b1",
}
PINNED_JACQUARD = {
    "synth0000/2_synth0000_RGB.png": "a5fbea2bb3449742",
    "synth0000/2_synth0000_stereo_depth.tiff": "6e28dadab3ed4fdb",
    "synth0000/2_synth0000_grasps.txt": "1a1b8b268ea824c4",
}
JACQUARD = {"num_images": 3, "num_objects": 1, "layout": "jacquard", "image_size": (256, 256)}


def _content_hash(path: Path) -> str:
    if path.suffix == ".png":
        data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED).tobytes()
    elif path.suffix == ".tiff":
        data = tifffile.imread(path).tobytes()
    else:
        data = path.read_bytes()
    return hashlib.sha256(data).hexdigest()[:16]


def test_generated_output_is_pinned(cornell_dir, tmp_path):
    assert syn.GENERATOR_VERSION == PINNED_VERSION, "update the pinned values below too"
    assert {k: _content_hash(cornell_dir / k) for k in PINNED_CORNELL} == PINNED_CORNELL
    jacquard = syn.generate_synthetic(tmp_path / "j", progress=False, workers=1, **JACQUARD)
    assert {k: _content_hash(jacquard / k) for k in PINNED_JACQUARD} == PINNED_JACQUARD
    # the cache folder names (params_key): unchanged parameters find their old caches
    assert syn.cache_name(**CORNELL) == "cornell-ac9cc183d7"
    assert syn.cache_name(**JACQUARD) == "jacquard-0a57092e3e"
    assert syn.cache_name(num_images=300) == "cornell-f7f41950fc"


def test_families_table_builds_every_family():
    rng = np.random.default_rng(1)
    for name, family in syn.FAMILIES.items():
        parts = syn.objects.build_family(name, syn.objects.Draw(rng, 1.0))
        assert parts and all(p.kind in ("rect", "ellipse", "ring") for p in parts), name
        assert all((p.height < 0.005) == family.thin for p in parts), name  # mm high iff thin
    assert abs(sum(syn.THICK_FAMILIES.values()) - 1) < 1e-9
    assert abs(sum(syn.THIN_FAMILIES.values()) - 1) < 1e-9
    with pytest.raises(ValueError, match="unknown object family"):
        syn.objects.build_family("teapot", syn.objects.Draw(rng, 1.0))


def test_thin_fraction_sets_the_number_of_thin_objects():
    specs = syn.object_specs(8, seed=0, thin_fraction=0.25, image_size=SIZE)
    assert sum(s.thin for s in specs) == 2 and [s.object_id for s in specs] == list(range(8))
