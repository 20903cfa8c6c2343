"""The DataModule and Dataset: batches, determinism, splits, crops, bad files, real samples."""

import math
import shutil

import numpy as np
import pytest
import torch

from vergnet.data.datamodule import GraspDataModule
from vergnet.data.preprocess import (
    choose_center,
    crop_matrix,
    network_input,
    prepare_frame,
    source_window,
)
from vergnet.data.sample import DataError
from vergnet.data.splits import split_records
from vergnet.data.synthetic import ensure_synthetic

GAMMA = {"mode": "gamma", "gamma": 1.5, "noise_std": 0.03}


@pytest.fixture(scope="module")
def synthetic_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    return ensure_synthetic(root, num_images=24, seed=3, image_size=(120, 160), progress=False)


def make_dm(root, **kw):
    args = dict(
        root=str(root),
        input_size=64,
        crop_size=100,
        lowlight=GAMMA,
        batch_size=4,
        split={"train_fraction": 0.75, "val_fraction": 0.25},
    )
    args.update(kw)
    dm = GraspDataModule(**args)
    dm.setup()
    return dm


def test_batch_contents(synthetic_root):
    dm = make_dm(synthetic_root, modality="rgbd")
    batch = next(iter(dm.train_dataloader()))
    assert batch["x"].shape == (4, 4, 64, 64)
    assert batch["rgb"].shape == batch["rgb_dark"].shape == (4, 3, 64, 64)
    assert set(batch["maps"]) == {"quality", "cos", "sin", "opening"}
    assert all(m.shape == (4, 1, 64, 64) for m in batch["maps"].values())
    assert isinstance(batch["grasps"], list) and all(g.shape[1] == 5 for g in batch["grasps"])
    assert len(batch["id"]) == 4 and batch["matrix"].shape == (4, 2, 3)
    assert batch["rgb_dark"].mean() < batch["rgb"].mean()  # darkened (g = 1.5)
    assert 0 <= batch["rgb_dark"].min() and batch["rgb_dark"].max() <= 1


@pytest.mark.parametrize("modality, channels", [("depth", 1), ("rgb", 3), ("rgbd", 4), ("rgd", 3)])
def test_modality_channels(synthetic_root, modality, channels):
    dm = make_dm(synthetic_root, modality=modality)
    assert dm.in_channels == channels and dm.dataset("val")[0]["x"].shape[0] == channels


def test_eval_is_deterministic_and_train_varies_by_item_seed(synthetic_root):
    a, b = make_dm(synthetic_root), make_dm(synthetic_root)
    for split in ("val", "test"):
        x1, x2 = a.dataset(split)[0], b.dataset(split)[0]
        torch.testing.assert_close(x1["x"], x2["x"])  # same noise: per-image seed
        torch.testing.assert_close(x1["matrix"], x2["matrix"])  # no augmentation
    train = a.dataset("train")
    torch.testing.assert_close(train[(0, 7)]["x"], train[(0, 7)]["x"])  # one seed, one item
    assert not torch.equal(train[(0, 7)]["x"], train[(0, 8)]["x"])  # noise and augmentation
    assert not torch.equal(train[(0, 7)]["matrix"], train[(0, 8)]["matrix"])


def test_grasps_follow_the_crop(synthetic_root):
    """The quality map's positive pixels lie where the transformed rectangles are."""
    dm = make_dm(synthetic_root)
    item = dm.dataset("train")[1]
    assert item["grasps"].shape[0] > 0
    q = item["maps"]["quality"][0]
    for g in item["grasps"]:
        x, y = int(round(g[0].item())), int(round(g[1].item()))
        assert q[min(max(y, 0), 63), min(max(x, 0), 63)] == 1  # every centre is a positive pixel


def test_window_darkening_equals_full_frame_darkening(synthetic_root):
    """Without noise, darkening only the training crop's source window gives the full-frame result
    (gamma curve, then rounding to 8 bits as an image file stores it)."""
    dm = make_dm(synthetic_root, lowlight={"mode": "gamma", "gamma": 1.8, "noise_std": 0.0})
    ds = dm.dataset("train")
    item = ds[(0, 5)]
    sample = ds.load(ds.records[0])
    rgb = sample.rgb.astype(np.float32) / 255.0 if sample.rgb.dtype == np.uint8 else sample.rgb
    dark = np.round(rgb**1.8 * 255).astype(np.uint8).astype(np.float32) / 255
    full = prepare_frame(dark, sample.depth, item["matrix"].double(), 64, "rgbd")
    torch.testing.assert_close(item["x"], full["x"], atol=2e-6, rtol=0)
    x0, y0, x1, y1 = source_window(item["matrix"].double(), 64, sample.depth.shape)
    assert (x1 - x0) * (y1 - y0) < sample.depth.size  # it is a real saving


def test_lowlight_modes_reach_the_batch(synthetic_root):
    none = make_dm(synthetic_root, lowlight={"mode": "none"}).dataset("val")[0]
    torch.testing.assert_close(none["rgb"], none["rgb_dark"])
    phys = make_dm(synthetic_root, lowlight={"mode": "physical", "light_level": 0.1}).dataset(
        "val"
    )[0]
    assert phys["rgb_dark"].mean() < 0.2 * phys["rgb"].mean() + 0.02


def test_object_split_and_kfold(synthetic_root):
    dm = make_dm(
        synthetic_root, split={"mode": "object", "train_fraction": 0.7, "val_fraction": 0.2}
    )
    objects = {k: {r.object_id for r in v} for k, v in dm.splits.items()}
    assert not (objects["train"] & objects["test"]) and not (objects["val"] & objects["test"])
    records = dm.splits["train"] + dm.splits["val"] + dm.splits["test"]
    tests = [split_records(records, folds=4, fold=k, val_fraction=0.0)["test"] for k in range(4)]
    ids = [r.id for t in tests for r in t]
    assert sorted(ids) == sorted(r.id for r in records)  # the folds partition the images


def test_crop_modes(synthetic_root):
    gt = make_dm(synthetic_root, eval_crop="gt_center").dataset("test")[0]["matrix"]
    img = make_dm(synthetic_root, eval_crop="image_center").dataset("test")[0]["matrix"]
    assert not torch.allclose(gt, img)
    # image_center: the frame centre maps to the input centre
    center = torch.tensor([(160 - 1) / 2, (120 - 1) / 2], dtype=torch.float32)
    mapped = img[:, :2] @ center + img[:, 2]
    torch.testing.assert_close(mapped, torch.tensor([31.5, 31.5]), atol=1e-4, rtol=0)
    # mask_center from depth: a box standing out of a tilted plane
    yy, xx = np.mgrid[0:120, 0:160]
    depth = 0.7 + 0.0005 * yy + 0.0002 * xx
    depth[20:50, 100:140] -= 0.05
    cx, cy = choose_center("mask_center", (120, 160), depth=depth.astype(np.float32))
    assert abs(cx - 119.5) < 1 and abs(cy - 34.5) < 1


def test_corrupt_image_error_and_skip(synthetic_root, tmp_path):
    root = tmp_path / "broken"
    shutil.copytree(synthetic_root, root)
    victim = sorted(root.rglob("*r.png"))[2]
    victim.write_bytes(victim.read_bytes()[:200])  # truncated PNG
    with pytest.raises(DataError, match=victim.name):
        make_dm(root)
    dm = make_dm(root, skip_bad=True)
    assert dm.summary.skipped_images == 1 and dm.summary.images == 23
    assert victim.name in dm.summary.problems[0]


def test_real_cornell_summary(shared_data):
    dm = GraspDataModule(
        root=str(shared_data / "cornell"),
        input_size=224,
        lowlight=GAMMA,
        split={"train_fraction": 0.5, "val_fraction": 0.0},
    )
    dm.setup()
    assert dm.summary.images == 18 and dm.summary.skipped_rectangles == 1  # pcd0165's NaN rectangle
    item = dm.dataset("test")[0]
    assert item["x"].shape == (4, 224, 224) and item["grasps"].shape[0] > 0


def test_real_jacquard_mask_center(shared_data):
    dm = GraspDataModule(
        format="jacquard",
        root=str(shared_data / "jacquard"),
        input_size=96,
        crop_size=None,
        eval_crop="mask_center",
        lowlight=GAMMA,
        split={"mode": "object", "train_fraction": 0.5, "val_fraction": 0.0},
    )
    dm.setup()
    ds = dm.dataset("test")
    sample = ds.load(ds.records[0])
    ys, xs = np.nonzero(sample.mask)
    m = ds[0]["matrix"]
    mapped = m[:, :2] @ torch.tensor([xs.mean(), ys.mean()], dtype=torch.float32) + m[:, 2]
    torch.testing.assert_close(mapped, torch.tensor([47.5, 47.5]), atol=1e-3, rtol=0)


def test_crop_matrix_hand_case_and_unknown_crop():
    with pytest.raises(ValueError, match="crop mode"):
        choose_center("random", (10, 10))
    # a 20 px window centred on (5, 5) resized to 10 px: x' = (x - 5) / 2 + 4.5
    m = crop_matrix((5.0, 5.0), 20, 10)
    torch.testing.assert_close(
        m, torch.tensor([[0.5, 0.0, 2.0], [0.0, 0.5, 2.0]], dtype=torch.float64)
    )
    # zoom 0.5 halves the window (objects look twice as big); rotation by 90 degrees turns axes
    z = crop_matrix((5.0, 5.0), 20, 10, zoom=0.5)
    torch.testing.assert_close(z[:, :2], torch.eye(2, dtype=torch.float64))
    r = crop_matrix((5.0, 5.0), 10, 10, rotation=math.pi / 2)
    torch.testing.assert_close(
        r[:, :2], torch.tensor([[0.0, 1.0], [-1.0, 0.0]], dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_fixed_views_cache_their_crop(synthetic_root):
    dm = make_dm(synthetic_root, eval_crop="mask_center")
    ds = dm.dataset("test")
    first = ds[0]["matrix"]
    assert 0 in ds._fixed
    torch.testing.assert_close(ds[0]["matrix"], first)
    train = dm.dataset("train")
    train[0]
    assert not train._fixed  # training views are augmented: never cached


def test_rgd_is_red_green_and_depth_hand_built():
    """Redmon & Angelova's input: depth in place of blue, each channel normalised as elsewhere."""
    rgb = np.empty((4, 4, 3), np.float32)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 0.2, 0.5, 0.8  # image mean 0.5
    depth = np.full((4, 4), 0.7, np.float32)
    depth[0, 0] = 0.9  # depth mean (15 * 0.7 + 0.9) / 16 = 0.7125
    x = network_input(rgb, depth, "rgd")
    assert x.shape == (3, 4, 4)
    torch.testing.assert_close(x[0], torch.full((4, 4), -0.3))
    torch.testing.assert_close(x[1], torch.zeros(4, 4))
    expected = torch.full((4, 4), 0.7 - 0.7125)
    expected[0, 0] = 0.9 - 0.7125
    torch.testing.assert_close(x[2], expected)
    far = np.full((4, 4), 3.0, np.float32)
    far[0, 0] = 0.5  # clipped to [-1, 1] like the depth channel everywhere
    assert network_input(rgb, far, "rgd")[2].min() == -1.0


def test_rgd_batches_are_rgbd_channels_reordered(synthetic_root):
    rgbd = make_dm(synthetic_root, modality="rgbd").dataset("test")[0]
    rgd = make_dm(synthetic_root, modality="rgd").dataset("test")[0]
    torch.testing.assert_close(rgd["x"], rgbd["x"][[1, 2, 0]], rtol=0, atol=0)
    torch.testing.assert_close(rgd["rgb"], rgbd["rgb"])  # the clean picture stays RGB
