"""Every bad data input in one table: what is wrong, how it is met, what must happen.

Each row damages a copy of a small, clean dataset (or passes a bad setting) and states the outcome:
an error whose text names the file or key, or, with ``data.skip_bad=true``, the image counted and
named in the summary under its reason. Rows that already worked before stay here so none comes back.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
import tifffile
import torch

from vergnet.data.datamodule import GraspDataModule
from vergnet.data.sample import DataError
from vergnet.data.synthetic import ensure_synthetic

VICTIM = {"cornell": "pcd0103", "jacquard": "0_synth0001"}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    base = tmp_path_factory.mktemp("clean")
    return {
        "cornell": ensure_synthetic(
            base / "c", num_images=12, image_size=(120, 160), seed=1, progress=False
        ),
        "jacquard": ensure_synthetic(
            base / "j", num_images=12, layout="jacquard", image_size=(128, 128), progress=False
        ),
    }


def files(root: Path, fmt: str, suffix: str) -> Path:
    stem = VICTIM[fmt]
    (path,) = root.rglob(f"{stem}{suffix}")
    return path


# --- damage: (root, fmt) -> None ---------------------------------------------------------------


def truncate_rgb(root, fmt):
    path = files(root, fmt, "r.png" if fmt == "cornell" else "_RGB.png")
    path.write_bytes(path.read_bytes()[:300])


def empty_rgb(root, fmt):
    files(root, fmt, "r.png").write_bytes(b"")


def garbage_depth(root, fmt):
    files(root, fmt, "d.tiff").write_bytes(b"II*\x00garbage" * 10)


def small_depth(root, fmt):
    name = "d.tiff" if fmt == "cornell" else "_perfect_depth.tiff"
    tifffile.imwrite(files(root, fmt, name), np.full((40, 50), 0.6, np.float32))


def small_mask(root, fmt):
    import cv2

    cv2.imwrite(str(files(root, fmt, "_mask.png")), np.zeros((20, 20), np.uint8))


def cpos(text):
    def damage(root, fmt):
        files(root, fmt, "cpos.txt").write_text(text)

    return damage


def one_nan_rectangle(root, fmt):
    path = files(root, fmt, "cpos.txt")
    path.write_text(path.read_text() + "NaN NaN\n1 2\n3 4\n5 6\n")


def shift_rectangles(root, fmt):
    if fmt == "cornell":
        path = files(root, fmt, "cpos.txt")
        lines = [
            f"{float(x) + 2000:.2f} {y}"
            for x, y in (ln.split() for ln in path.read_text().splitlines())
        ]
        path.write_text("\n".join(lines) + "\n")
    else:
        path = files(root, fmt, "_grasps.txt")
        rows = [ln.split(";") for ln in path.read_text().splitlines()]
        path.write_text("".join(f"{float(r[0]) * 8};{';'.join(r[1:])}\n" for r in rows))


def jacquard_grasps(text):
    def damage(root, fmt):
        files(root, fmt, "_grasps.txt").write_text(text)

    return damage


def remove(suffix):
    def damage(root, fmt):
        files(root, fmt, suffix).unlink()

    return damage


def every_image_bad(root, fmt):
    for path in root.rglob("*cpos.txt"):
        path.write_text("")


# (case, format, damage, extra DataModule arguments, expectation); an expectation is
# ("error", pattern) with skip_bad=false; ("skip", kind) when skip_bad=true must skip it under kind;
# ("skip+error", kind, pattern) both; ("note", kind): kept with a note; ("nan", n) rectangles.
CASES = [
    ("truncated png", "cornell", truncate_rgb, {}, ("skip+error", "unreadable file", r"pcd0103r\.png: truncated PNG")),
    ("truncated jacquard png", "jacquard", truncate_rgb, {}, ("skip+error", "unreadable file", r"_RGB\.png: truncated PNG")),
    ("empty png", "cornell", empty_rgb, {}, ("skip+error", "unreadable file", r"pcd0103r\.png: file is empty")),
    ("garbage tiff", "cornell", garbage_depth, {}, ("skip+error", "unreadable file", r"pcd0103d\.tiff: (cannot read TIFF|TIFF has no readable image)")),
    ("rgb / depth sizes differ", "cornell", small_depth, {}, ("skip+error", "image sizes differ", r"depth shape \(40, 50\) != RGB shape")),
    ("jacquard depth size", "jacquard", small_depth, {}, ("skip+error", "image sizes differ", r"perfect_depth\.tiff: depth shape")),
    ("jacquard mask size", "jacquard", small_mask, {}, ("skip+error", "image sizes differ", r"mask shape \(20, 20\)")),
    ("no positive rectangle", "cornell", cpos(""), {}, ("skip+error", "no positive rectangle", r"pcd0103cpos\.txt: no positive rectangle")),
    ("only NaN rectangles", "cornell", cpos("NaN NaN\n1 2\n3 4\n5 6\n"), {}, ("skip+error", "no positive rectangle", r"no positive rectangle.*1 dropped as NaN")),
    ("one NaN rectangle", "cornell", one_nan_rectangle, {}, ("nan", 1)),
    ("line count", "cornell", cpos("1 2\n3 4\n5 6\n7 8\n9 10\n"), {}, ("skip+error", "unreadable file", r"cpos\.txt: 5 lines is not a multiple of 4")),
    ("non-numeric", "cornell", cpos("1 2\n3 x\n5 6\n7 8\n"), {}, ("skip+error", "unreadable file", r"cpos\.txt: line 2: non-numeric")),
    ("labels off the frame", "cornell", shift_rectangles, {}, ("skip+error", "rectangle outside the frame", r"centre outside the 160x120 frame")),
    ("jacquard labels off the frame", "jacquard", shift_rectangles, {}, ("skip+error", "rectangle outside the frame", r"centre outside the 128x128 frame")),
    ("jacquard non-finite", "jacquard", jacquard_grasps("1;2;3;nan;5\n"), {}, ("skip+error", "unreadable file", r"_grasps\.txt: line 1: non-finite")),
    ("jacquard no grasps", "jacquard", jacquard_grasps(""), {}, ("skip+error", "no positive rectangle", r"_grasps\.txt: no positive rectangle")),
    ("missing cpos", "cornell", remove("cpos.txt"), {}, ("skip", "missing labels")),
    ("missing depth", "cornell", remove("d.tiff"), {}, ("skip", "missing depth")),
    ("missing cneg", "cornell", remove("cneg.txt"), {}, ("note", "no negatives")),
    ("missing jacquard grasps", "jacquard", remove("_grasps.txt"), {}, ("skip", "missing labels")),
    ("missing jacquard mask", "jacquard", remove("_mask.png"), {}, ("note", "no mask")),
    ("every image bad", "cornell", every_image_bad, {"skip_bad": True}, ("error", r"data\.split leaves the train side empty")),
]  # fmt: skip


def dm_args(root, fmt, **kw):
    args = dict(
        format=fmt,
        root=str(root),
        input_size=64,
        crop_size=100 if fmt == "cornell" else None,
        split={"mode": "image", "train_fraction": 0.75, "val_fraction": 0.25},
    )
    args.update(kw)
    return args


@pytest.mark.parametrize("case, fmt, damage, extra, expect", CASES, ids=[c[0] for c in CASES])
def test_bad_files(clean, tmp_path, case, fmt, damage, extra, expect):
    root = tmp_path / fmt
    shutil.copytree(clean[fmt], root)
    damage(root, fmt)
    kind = expect[0]
    if kind in ("error", "skip+error"):
        pattern = expect[-1]
        with pytest.raises((DataError, ValueError), match=pattern):
            GraspDataModule(**dm_args(root, fmt, **extra)).setup()
        if kind == "error":
            return
    dm = GraspDataModule(**dm_args(root, fmt, skip_bad=True, **extra))
    dm.setup()
    summary = dm.summary.as_dict()
    if kind in ("skip", "skip+error"):
        assert summary["skipped"][expect[1]]["images"] == [VICTIM[fmt]], summary["skipped"]
        assert dm.summary.skipped_images == 1 and dm.summary.images == 11
        assert VICTIM[fmt] not in [r.id for r in dm.splits["all"]]
        assert expect[1] in str(dm.summary) and VICTIM[fmt] in str(dm.summary)  # the log
        assert dm.describe()["summary"]["skipped"][expect[1]]["count"] == 1  # metrics.json
    elif kind == "note":
        assert summary["notes"][expect[1]]["images"] == [VICTIM[fmt]]
        assert dm.summary.skipped_images == 0 and dm.summary.images == 12
    elif kind == "nan":
        assert dm.summary.skipped_rectangles == expect[1] and dm.summary.skipped_images == 0


# --- folders ---------------------------------------------------------------------------------


def test_folder_problems(clean, tmp_path, caplog):
    with pytest.raises(ValueError, match=r"data\.root=.*nowhere is not a directory"):
        GraspDataModule(**dm_args(tmp_path / "nowhere", "cornell")).setup()
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"no cornell images found$"):
        GraspDataModule(**dm_args(tmp_path / "empty", "cornell")).setup()
    with pytest.raises(
        ValueError,
        match="no cornell images found; it holds 12 jacquard images: set data.format=jacquard",
    ):
        GraspDataModule(**dm_args(clean["jacquard"], "cornell")).setup()
    mixed = tmp_path / "mixed"
    shutil.copytree(clean["cornell"], mixed)
    shutil.copytree(clean["jacquard"] / "synth0000", mixed / "synth0000")
    with caplog.at_level(logging.WARNING):
        dm = GraspDataModule(**dm_args(mixed, "cornell"))
        dm.setup()
    assert dm.summary.other_formats == {"jacquard": 4} and dm.summary.images == 12
    assert "4 jacquard images beside the 12 cornell images are ignored" in caplog.text
    assert dm.describe()["summary"]["other_formats"] == {"jacquard": 4}


# --- settings --------------------------------------------------------------------------------

SETTINGS = [
    ({"format": "coco"}, r"data\.format must be one of \('cornell', 'jacquard'\)"),
    ({"test_format": "coco"}, r"data\.test_format must be one of"),
    ({"modality": "thermal"}, r"data\.modality must be one of"),
    ({"root": None}, r"data\.root is missing"),
    ({"crop_size": 0}, r"data\.crop_size must be a positive number of frame pixels, or null"),
    ({"crop_size": -100}, r"data\.crop_size must be a positive number"),
    ({"input_size": 30}, r"data\.input_size must be a multiple of 4"),
    ({"input_size": 8}, r"data\.input_size must be a multiple of 4 and >= 16"),
    ({"batch_size": 0}, r"data\.batch_size must be >= 1"),
    ({"eval_batch_size": 0}, r"data\.eval_batch_size must be >= 1 or null"),
    ({"num_workers": -1}, r"data\.num_workers must be >= 0"),
    ({"opening_scale": 0}, r"data\.opening_scale must be > 0"),
    ({"limit": 0}, r"data\.limit must be >= 1 or null"),
    ({"seed": 1.5}, r"data\.seed must be an integer"),
    ({"verify": "sometimes"}, r"data\.verify must be auto, full or quick"),
    ({"cache": "maybe"}, r"data\.cache must be auto, true or false"),
    ({"depth_source": "laser"}, r"data\.depth_source must be perfect or stereo"),
    ({"eval_crop": "random"}, r"data\.eval_crop must be one of"),
    ({"augment": {"zoom": [0.0, 1.0]}}, r"data\.augment\.zoom must be \[low, high\] > 0"),
    ({"augment": {"zoom": [1.0, 0.5]}}, r"data\.augment\.zoom must be 0 < low <= high"),
    ({"augment": {"center_jitter": -1}}, r"data\.augment\.center_jitter must be >= 0"),
    ({"augment": {"flip": True}}, r"data\.augment\.flip: unknown key"),
    ({"split": {"train_frac": 0.5}}, r"data\.split\.train_frac: unknown key"),
    ({"split": {"mode": "random"}}, r"data\.split\.mode must be one of"),
    ({"split": {"train_fraction": 1.5}}, r"data\.split\.train_fraction must be in \(0, 1\)"),
    ({"split": {"val_fraction": 1.0}}, r"data\.split\.val_fraction must be in \[0, 1\)"),
    ({"split": {"folds": 3, "fold": 3}}, r"data\.split\.fold must be in \[0, folds=3\)"),
    ({"lowlight": {"mode": "gamma", "gamma": 0}}, r"lowlight\.gamma must be a finite number > 0"),
    ({"lowlight": {"mode": "gamma", "gamma": -1}}, r"lowlight\.gamma"),
    ({"lowlight": {"mode": "gamma", "noise_std": -0.1}}, r"lowlight\.noise_std must be >= 0"),
    ({"lowlight": {"mode": "dark"}}, r"lowlight\.mode must be one of"),
    ({"lowlight": {"gama": 1.5}}, r"lowlight\.gama: unknown key"),
    ({"synthetic": {"colour": "red"}}, r"data\.synthetic \(tabletop generator\): ensure_synthetic: unknown parameter"),
    ({"synthetic": {"num_images": 0}}, r"num_images must be a positive integer"),
    ({"synthetic": {"generator": "teapot"}}, r"data\.synthetic\.generator must be one of"),
    ({"synthetic": {"test_images": 2.5}}, r"data\.synthetic\.test_images must be an integer"),
]  # fmt: skip


@pytest.mark.parametrize("args, pattern", SETTINGS, ids=[p for _, p in SETTINGS])
def test_bad_settings(clean, tmp_path, args, pattern):
    root = tmp_path / "generated" if "synthetic" in args else clean["cornell"]
    with pytest.raises(ValueError, match=pattern):
        GraspDataModule(**{**dm_args(root, "cornell"), **args}).setup()


# --- failures at load time (verify=quick) ----------------------------------------------------


def quick_dm(root, **kw):
    dm = GraspDataModule(
        **dm_args(root, "cornell", verify="quick", cache=False, batch_size=3, **kw)
    )
    dm.setup()
    return dm


@pytest.mark.parametrize("workers", [0, 2])
def test_training_image_failing_at_load_is_replaced_and_counted(clean, tmp_path, workers, caplog):
    root = tmp_path / "c"
    shutil.copytree(clean["cornell"], root)
    dm = quick_dm(root, skip_bad=True, num_workers=workers)
    victim = dm.splits["train"][1]
    victim.rgb_path.write_bytes(victim.rgb_path.read_bytes()[:300])  # corrupt after set-up
    ids = []
    with caplog.at_level(logging.WARNING):
        for epoch in range(2):
            loader = dm.train_dataloader()
            loader.sampler.set_epoch(epoch)
            for batch in loader:
                batch = dm.on_before_batch_transfer(batch, 0)  # Lightning's hook, main process
                assert "load_failures" not in batch
                ids += batch["id"]
    assert victim.id not in ids and len(ids) == 2 * len(dm.splits["train"])
    assert len(dm.summary.load_failures) == 1 and victim.id in dm.summary.load_failures[0]
    assert dm.describe()["summary"]["load_failures"]["count"] == 1
    assert caplog.text.count("failed to load and was replaced") == 1  # once, not every epoch
    # the replacement is deterministic: the next image, with the failed one's seed
    dataset = dm.dataset("train")
    index = dm.splits["train"].index(victim)
    a, b = dataset[(index, 5)], dataset[(index, 5)]
    assert a["id"] == dm.splits["train"][index + 1].id and torch.equal(a["x"], b["x"])


def test_training_image_failing_at_load_without_skip_bad_stops(clean, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(clean["cornell"], root)
    dm = quick_dm(root)
    victim = dm.splits["train"][0]
    (victim.grasps_path).write_text("")
    with pytest.raises(DataError, match=r"no positive rectangle.*set data\.skip_bad=true"):
        list(dm.train_dataloader())


def test_quick_check_still_checks_every_scored_image(clean, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(clean["cornell"], root)
    dm = quick_dm(root)
    victim = dm.splits["test"][0]
    victim.rgb_path.write_bytes(b"")
    with pytest.raises(DataError, match="file is empty"):
        quick_dm(root)
    dm = quick_dm(root, skip_bad=True)
    assert dm.summary.skipped["unreadable file"] == [victim.id]
    assert dm.summary.verified.startswith("quick")
