"""One registry of dataset formats: reader and writer side by side; everything asks the registry."""

from __future__ import annotations

import dataclasses
import math
import sys
import types

import numpy as np
import pytest
import torch

from vergnet.data import formats
from vergnet.data.cornell import load_cornell, write_cornell_sample
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.formats import format_names, get_format, reader_for
from vergnet.data.jacquard import discover_jacquard, load_jacquard, write_jacquard_sample
from vergnet.data.lowlight_copy import make_lowlight_copy
from vergnet.data.synthetic import generate_synthetic


def frame(h=48, w=64, seed=0):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    depth = np.full((h, w), 1.2, np.float32)
    mask = np.zeros((h, w), bool)
    mask[16:32, 20:44] = True
    depth[mask] = 1.17
    grasps = np.array([[32.0, 24.0, 0.4, 30.0, 8.0], [30.5, 22.25, -1.2, 20.0, 6.0]])
    return rgb, depth, mask, grasps


def test_registry_lists_and_refuses():
    assert format_names() == ("cornell", "jacquard")
    cornell = get_format("cornell")
    assert cornell.image_id("x/pcd0100r.png") == "pcd0100" and cornell.default_image_size == (
        480,
        640,
    )
    assert get_format("jacquard").image_id("a/0_abc_RGB.png") == "0_abc"
    assert not cornell.is_rgb("0_abc_RGB.png") and not get_format("jacquard").is_rgb("pcd0100r.png")
    with pytest.raises(ValueError, match=r"data\.format must be one of \('cornell', 'jacquard'\)"):
        get_format("coco")
    with pytest.raises(ValueError, match="not a cornell RGB file"):
        cornell.image_id("pcd0100d.tiff")


def test_jacquard_writer_round_trip(tmp_path):
    """What a simulator calls: write_jacquard_sample, then the reader gives the same sample."""
    rgb, depth, mask, grasps = frame()
    stereo = depth.copy()
    stereo[0, :5] = 0.0  # no reading
    stereo[1, :5] = np.nan
    stem = write_jacquard_sample(
        tmp_path, 3, "mug_7", rgb, depth, stereo, mask, torch.from_numpy(grasps).float()
    )
    assert stem == "3_mug_7" and (tmp_path / "mug_7" / "3_mug_7_RGB.png").is_file()
    (record,) = discover_jacquard(tmp_path)
    assert record.id == stem and record.object_id == "mug_7"
    sample = load_jacquard(record)
    np.testing.assert_array_equal((sample.rgb * 255).round().astype(np.uint8), rgb)
    np.testing.assert_array_equal(sample.depth, depth)
    np.testing.assert_array_equal(sample.mask, mask)
    back = sample.grasps.double()
    np.testing.assert_allclose(back[:, [0, 1, 3, 4]], grasps[:, [0, 1, 3, 4]], atol=1e-3)
    gap = (back[:, 2] - torch.from_numpy(grasps[:, 2])).abs() % math.pi
    assert (torch.minimum(gap, math.pi - gap) < 1e-4).all()
    raw = load_jacquard(record, depth="stereo")  # -1 pixels inpainted
    assert np.isfinite(raw.depth).all() and (raw.depth > 1).all()
    import tifffile

    written = tifffile.imread(tmp_path / "mug_7" / "3_mug_7_stereo_depth.tiff")
    assert (written[:2, :5] == -1).all()  # 0 and NaN are written as Jacquard's -1


@pytest.mark.parametrize(
    "change, match",
    [
        ({"rgb_uint8": np.zeros((48, 64, 3), np.float32)}, "rgb_uint8 must be an"),
        ({"perfect_depth_m": np.zeros((10, 10), np.float32)}, r"perfect_depth_m shape \(10, 10\)"),
        ({"mask_bool": np.zeros((48, 63), bool)}, "mask_bool shape"),
        ({"number": -1}, "number must be a non-negative integer"),
        ({"object_name": "a/b"}, "object_name must be a non-empty folder name"),
        ({"grasps": np.array([[1.0, 2, 3, np.inf, 5]])}, "non-finite"),
    ],
)
def test_jacquard_writer_refuses_bad_arrays(tmp_path, change, match):
    rgb, depth, mask, grasps = frame()
    args = dict(
        out_dir=tmp_path, number=0, object_name="obj", rgb_uint8=rgb, perfect_depth_m=depth,
        stereo_depth_m=depth, mask_bool=mask, grasps=grasps,
    )  # fmt: skip
    with pytest.raises(ValueError, match=match):
        write_jacquard_sample(**{**args, **change})


def test_cornell_writer_round_trip(tmp_path):
    rgb, depth, _, grasps = frame()
    stem = write_cornell_sample(tmp_path, 123, rgb, depth, grasps, grasps[:1] + [5, 0, 0, 0, 0])
    assert stem == "pcd0123" and (tmp_path / "01" / "pcd0123cneg.txt").is_file()
    discover, _ = reader_for("cornell")
    (record,) = discover(tmp_path)
    sample = load_cornell(record)
    np.testing.assert_array_equal((sample.rgb * 255).round().astype(np.uint8), rgb)
    assert sample.grasps.shape == (2, 5) and sample.negatives.shape == (1, 5)
    np.testing.assert_allclose(sample.grasps[:, :2].double(), grasps[:, :2], atol=0.01)
    with pytest.raises(ValueError, match="positives must be grasp rows"):
        write_cornell_sample(tmp_path, 5, rgb, depth, np.zeros((2, 4)))


def test_a_third_format_is_one_module_and_one_registry_line(tmp_path, monkeypatch):
    """A format named 'cornell2' (Cornell's files under another name): the DataModule, the
    generator and low-light copies take it without any other change."""
    module = types.ModuleType("fake_cornell2")
    module.FORMAT = dataclasses.replace(get_format("cornell"), name="cornell2")
    monkeypatch.setitem(sys.modules, "fake_cornell2", module)
    monkeypatch.setitem(formats.FORMAT_MODULES, "cornell2", "fake_cornell2")
    out = generate_synthetic(
        tmp_path / "gen", num_images=6, layout="cornell2", image_size=(120, 160), progress=False
    )
    dm = GraspDataModule(
        format="cornell2", root=str(out), input_size=32, crop_size=100,
        split={"train_fraction": 0.5, "val_fraction": 0.3},
    )  # fmt: skip
    dm.setup()
    assert dm.summary.images == 6
    copy = make_lowlight_copy(out, tmp_path / "dark", "cornell2", {"mode": "gamma"}, progress=False)
    assert copy["counts"]["rgb_darkened"] == 6


def test_preview_uses_the_registry(tmp_path):
    from vergnet.data.preview import main

    root = generate_synthetic(
        tmp_path / "j", num_images=2, layout="jacquard", image_size=(128, 128), progress=False
    )
    out = main(
        [
            "--layout",
            "jacquard",
            "--root",
            str(root),
            "--out",
            str(tmp_path / "g.png"),
            "--num",
            "2",
        ]
    )
    assert out.is_file()
