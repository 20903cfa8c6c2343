"""Online low-light val/test images equal the offline copy bit for bit; a copy is never darkened twice
by mistake, and what was applied is recorded."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vergnet.data.datamodule import GraspDataModule
from vergnet.data.lowlight import LowLightConfig, apply_lowlight
from vergnet.data.lowlight_copy import MANIFEST_NAME, make_lowlight_copy
from vergnet.data.synthetic import ensure_synthetic

GAMMA = {"mode": "gamma", "gamma": 1.8, "noise_std": 0.05, "seed": 3}
PHYSICAL = {"mode": "physical", "light_level": 0.2, "seed": 5}
SPLIT = {"mode": "image", "train_fraction": 0.6, "val_fraction": 0.25}


@pytest.fixture(scope="module")
def roots(tmp_path_factory):
    """{format: (clean root, {mode: offline copy root})} for a tiny synthetic set of each format."""
    base = tmp_path_factory.mktemp("exact")
    out = {}
    for fmt, size in (("cornell", (120, 160)), ("jacquard", (128, 128))):
        clean = ensure_synthetic(
            base / fmt, num_images=8, layout=fmt, image_size=size, seed=2, progress=False
        )
        copies = {
            name: make_lowlight_copy(clean, base / f"{fmt}-{name}", fmt, cfg, progress=False)["out"]
            for name, cfg in (("gamma", GAMMA), ("physical", PHYSICAL))
        }
        out[fmt] = (clean, copies)
    return out


def make_dm(root, fmt, lowlight, **kw):
    args = dict(
        format=fmt, root=str(root), input_size=64, lowlight=lowlight, split=SPLIT, crop_size=100
    )
    args.update(kw)
    dm = GraspDataModule(**args)
    dm.setup()
    return dm


def assert_same_inputs(online: GraspDataModule, offline: GraspDataModule, split: str) -> None:
    a, b = online.dataset(split), offline.dataset(split)
    assert [r.id for r in a.records] == [r.id for r in b.records] and len(a) > 0
    for i in range(len(a)):
        x, y = a[i], b[i]
        assert torch.equal(x["x"], y["x"]), (split, a.records[i].id)  # bit-identical
        assert torch.equal(x["rgb_dark"], y["rgb_dark"])
        assert torch.equal(x["matrix"], y["matrix"])
        assert torch.equal(a[i]["x"], x["x"])  # again, from the kept darkened window


@pytest.mark.parametrize("fmt", ["cornell", "jacquard"])
@pytest.mark.parametrize("mode", ["gamma", "physical"])
@pytest.mark.parametrize(
    "crop, crop_size", [("gt_center", 100), ("image_center", 64), ("mask_center", None)]
)
def test_online_val_test_equal_the_offline_copy(roots, fmt, mode, crop, crop_size):
    clean, copies = roots[fmt]
    cfg = GAMMA if mode == "gamma" else PHYSICAL
    kw = dict(eval_crop=crop, crop_size=crop_size, modality="rgbd")
    online = make_dm(clean, fmt, cfg, **kw)
    offline = make_dm(copies[mode], fmt, {"mode": "none"}, **kw)
    for split in ("val", "test", "all"):
        assert_same_inputs(online, offline, split)
    assert online.effective_lowlight["applied"] == "online"
    assert offline.effective_lowlight["applied"] == f"offline copy {copies[mode]}"
    for key, value in cfg.items():  # the copy's parameters are the effective condition
        assert offline.effective_lowlight[key] == value
    assert offline.describe()["lowlight"]["mode"] == mode


def test_training_images_are_rounded_like_files(roots):
    """A training crop that is a whole-pixel shift of the frame shows the darkened 8-bit codes."""
    clean, _ = roots["cornell"]
    dm = make_dm(
        clean,
        "cornell",
        GAMMA,
        crop_size=64,
        train_crop="image_center",  # (79.5, 59.5) -> (31.5, 31.5): a shift by 48 px
        augment={"rotate90": False, "zoom": [1.0, 1.0]},
    )
    item = dm.dataset("train")[(0, 1)]
    codes = item["rgb_dark"].numpy() * 255
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-4)
    assert item["rgb_dark"].mean() < item["rgb"].mean()


def test_real_samples_equal_their_offline_copy(shared_data, tmp_path):
    for fmt, kw in (
        ("cornell", dict(crop_size=224, input_size=224)),
        ("jacquard", dict(crop_size=None, input_size=96, eval_crop="mask_center")),
    ):
        src = shared_data / fmt
        copy = make_lowlight_copy(src, tmp_path / fmt, fmt, GAMMA, progress=False)["out"]
        split = {"mode": "image", "train_fraction": 0.5, "val_fraction": 0.0}
        online = make_dm(src, fmt, GAMMA, split=split, **kw)
        offline = make_dm(copy, fmt, {"mode": "none"}, split=split, **kw)
        assert_same_inputs(online, offline, "test")


# --------------------------------------------------------------------------------------------
# Double darkening
# --------------------------------------------------------------------------------------------


def test_darkening_a_copy_again_is_an_error_naming_the_manifest(roots):
    _, copies = roots["cornell"]
    with pytest.raises(ValueError, match=MANIFEST_NAME) as error:
        make_dm(copies["gamma"], "cornell", {"mode": "gamma", "gamma": 1.5})
    text = str(error.value)
    assert "lowlight=none" in text and "data.darken_dark_copy=true" in text
    assert "gamma 1.8" in text and "gamma 1.5" in text


def test_stacked_darkening_only_on_request_and_recorded(roots):
    clean, copies = roots["cornell"]
    g15 = {"mode": "gamma", "gamma": 1.5, "noise_std": 0.0}
    once = make_dm(copies["gamma"], "cornell", {"mode": "none"})
    twice = make_dm(copies["gamma"], "cornell", g15, darken_dark_copy=True)
    condition = twice.effective_lowlight
    assert condition["applied"] == f"offline copy {copies['gamma']} + online"
    assert condition["gamma"] == pytest.approx(1.8 * 1.5)
    assert [s["gamma"] for s in condition["stages"]] == [1.8, 1.5]
    assert twice.describe()["lowlight"] == condition
    a, b = once.dataset("test")[0]["rgb_dark"], twice.dataset("test")[0]["rgb_dark"]
    assert b.mean() < a.mean()  # really darkened twice
    plain = make_dm(clean, "cornell", {"mode": "none"})
    assert plain.effective_lowlight["applied"] == "none"


def test_mixed_conditions_of_train_and_test_folders_are_recorded(roots):
    clean, copies = roots["cornell"]
    dm = make_dm(
        clean,
        "cornell",
        {"mode": "none"},
        test_root=str(copies["gamma"]),
        split={"mode": "image", "val_fraction": 0.25},
    )
    assert dm.effective_lowlight["applied"] == f"offline copy {copies['gamma']}"
    assert dm.effective_lowlight["train_data"]["applied"] == "none"


def test_effective_gamma_of_two_stages_matches_brightness(roots):
    """The issue's numbers: a g = 1.5 copy darkened again at g = 1.5 is a g = 2.25 image."""
    clean, _ = roots["cornell"]
    rgb = make_dm(clean, "cornell", {"mode": "none"}).dataset("all").load
    record = make_dm(clean, "cornell", {"mode": "none"}).splits["all"][0]
    x = rgb(record).rgb.astype(np.float32) / 255
    cfg = LowLightConfig(mode="gamma", gamma=1.5, noise_std=0.0)
    twice = apply_lowlight(cfg, apply_lowlight(cfg, x))
    np.testing.assert_allclose(twice, x**2.25, atol=1e-5)
