"""Splits of one's own: every image (split=all), a test folder, id lists, generated test sets, and
validation that is really the test split (flagged)."""

from __future__ import annotations

import json
import logging

import pytest
import torch

from vergnet.data import sources
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.sample import DataError
from vergnet.data.synthetic import MANIFEST, ensure_synthetic, generate_synthetic

SIZE = (120, 160)


@pytest.fixture(scope="module")
def train_root(tmp_path_factory):
    return ensure_synthetic(
        tmp_path_factory.mktemp("train"), num_images=20, seed=1, image_size=SIZE, progress=False
    )


@pytest.fixture(scope="module")
def test_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("test") / "jacquard"
    generate_synthetic(
        out, num_images=5, layout="jacquard", image_size=(128, 128), seed=9, progress=False
    )
    return out


def make_dm(root, **kw):
    args = dict(root=str(root), input_size=64, crop_size=100, lowlight={"mode": "none"})
    args.update(kw)
    dm = GraspDataModule(**args)
    dm.setup()
    return dm


def test_split_all_is_every_image_unaugmented(train_root):
    dm = make_dm(train_root, split={"train_fraction": 0.75, "val_fraction": 0.2})
    everything = dm.dataset("all")
    assert len(everything) == 20 and not everything.train and everything.view.augment is None
    assert sorted(r.id for r in everything.records) == sorted(
        r.id for part in ("train", "val", "test") for r in dm.splits[part]
    )
    test = dm.dataset("test")
    position = {r.id: i for i, r in enumerate(everything.records)}
    for i, record in enumerate(test.records):  # the same fixed view as the test split
        a, b = test[i], everything[position[record.id]]
        torch.testing.assert_close(a["x"], b["x"], rtol=0, atol=0)
        torch.testing.assert_close(a["matrix"], b["matrix"])
    with pytest.raises(ValueError, match="split must be one of"):
        dm.dataset("holdout")
    fixed = dm.dataset("train", fixed=True)  # the training images as test images are scored
    assert not fixed.train and fixed.records == dm.splits["train"] and dm.dataset("train").train
    torch.testing.assert_close(fixed[0]["x"], everything[position[fixed.records[0].id]]["x"])
    batches = list(dm.eval_dataloader("train"))  # what eval.py split=train scores
    assert [i for b in batches for i in b["id"]] == [r.id for r in dm.splits["train"]]
    torch.testing.assert_close(batches[0]["x"][0], fixed[0]["x"])
    dm.test_split = "val"  # what evaluation.test_model sets for eval.py split=val
    assert [b["id"] for b in dm.test_dataloader()] == [b["id"] for b in dm.val_dataloader()]


def test_test_root_is_the_whole_test_set_in_its_own_format(train_root, test_folder):
    dm = make_dm(
        train_root,
        test_root=str(test_folder),
        test_format="jacquard",
        split={"mode": "image", "val_fraction": 0.25},
    )
    assert len(dm.splits["test"]) == 5 and {r.format for r in dm.splits["test"]} == {"jacquard"}
    assert len(dm.splits["train"]) == 15 and len(dm.splits["val"]) == 5  # all of root: train side
    assert dm.describe()["test_root"] == str(test_folder)
    assert dm.describe()["test_source"] == "folder"
    assert dm.dataset("test")[0]["x"].shape == (4, 64, 64)
    with pytest.raises(ValueError, match="no cornell images found.*set data.format=jacquard"):
        make_dm(train_root, test_root=str(test_folder))  # test_format missing: wrong reader
    with pytest.raises(ValueError, match="folds > 1 and data.test_root"):
        make_dm(train_root, test_root=str(test_folder), test_format="jacquard", split={"folds": 3})
    with pytest.raises(ValueError, match="data.test_root=.*is data.root"):
        make_dm(train_root, test_root=str(train_root))
    with pytest.raises(ValueError, match="data.test_format is set but data.test_root is not"):
        make_dm(train_root, test_format="jacquard")


def write_ids(path, ids, comment=True):
    lines = (["# image ids, one per line"] if comment else []) + list(ids) + [""]
    path.write_text("\n".join(lines))
    return str(path)


def test_lists_mode(train_root, tmp_path):
    ids = [f"pcd{100 + i:04d}" for i in range(20)]
    train = write_ids(tmp_path / "train.txt", ids[:12])
    val = write_ids(tmp_path / "val.txt", ids[12:14])
    test = write_ids(tmp_path / "test.txt", ids[14:18])
    dm = make_dm(
        train_root, split={"mode": "lists", "train_ids": train, "val_ids": val, "test_ids": test}
    )
    assert [r.id for r in dm.splits["train"]] == ids[:12]
    assert [r.id for r in dm.splits["val"]] == ids[12:14]
    assert [r.id for r in dm.splits["test"]] == ids[14:18]
    assert dm.summary.notes["in no split list, not used"] == ids[18:]
    # without val_ids: validation carved out of the training list
    dm = make_dm(
        train_root,
        split={"mode": "lists", "train_ids": train, "test_ids": test, "val_fraction": 0.25},
    )
    assert len(dm.splits["val"]) == 3 and len(dm.splits["train"]) == 9
    assert {r.id for r in dm.splits["train"] + dm.splits["val"]} == set(ids[:12])


@pytest.mark.parametrize(
    "lists, error, match",
    [
        ({"train_ids": ["pcd0100", "pcd9999"]}, DataError, r"train\.txt: line 3: image id 'pcd9999'"),
        ({"train_ids": ["pcd0100", "pcd0100"]}, DataError, r"line 3: 'pcd0100' already listed on line 2"),
        ({"test_ids": ["pcd0101", "pcd0100"]}, ValueError, r"share 1 image id.*pcd0100.*must not overlap"),
        ({"train_ids": []}, DataError, "holds no image id"),
    ],
)  # fmt: skip
def test_lists_errors_name_the_file_and_line(train_root, tmp_path, lists, error, match):
    files = {"train_ids": ["pcd0100", "pcd0102"], "test_ids": ["pcd0103"], **lists}
    split = {"mode": "lists"}
    for key, ids in files.items():
        split[key] = write_ids(tmp_path / f"{key.split('_')[0]}.txt", ids)
    with pytest.raises(error, match=match):
        make_dm(train_root, split=split)


def test_lists_need_their_files(train_root, tmp_path, test_folder):
    test = write_ids(tmp_path / "test.txt", ["pcd0103"])
    with pytest.raises(ValueError, match="needs data.split.train_ids"):
        make_dm(train_root, split={"mode": "lists", "test_ids": test})
    train = write_ids(tmp_path / "train.txt", ["pcd0100", "pcd0101"])
    with pytest.raises(ValueError, match="needs data.split.test_ids"):
        make_dm(train_root, split={"mode": "lists", "train_ids": train})
    with pytest.raises(ValueError, match="test_ids and data.test_root both"):
        make_dm(
            train_root,
            test_root=str(test_folder),
            test_format="jacquard",
            split={"mode": "lists", "train_ids": train, "test_ids": test},
        )
    with pytest.raises(ValueError, match="need data.split.mode=lists"):
        make_dm(train_root, split={"train_ids": train})


def test_validation_on_test_is_flagged(train_root, caplog):
    with caplog.at_level(logging.WARNING):
        dm = make_dm(train_root, split={"train_fraction": 0.8, "val_fraction": 0.0})
    assert dm.val_is_test and dm.num_val_images == len(dm.splits["test"]) == 4
    assert [r.id for r in dm.dataset("val").records] == [r.id for r in dm.splits["test"]]
    assert "validating on the test split" in caplog.text
    assert dm.describe()["val_is_test"] is True and dm.describe()["num_val_images"] == 4
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        dm = make_dm(train_root, split={"train_fraction": 0.7, "val_fraction": 0.1})
    assert not dm.val_is_test and dm.num_val_images == 1
    assert "validation has only 1 image(s)" in caplog.text


def test_generated_test_set_has_other_objects(tmp_path):
    dm = make_dm(
        tmp_path,
        synthetic={"num_images": 12, "test_images": 6, "seed": 2, "image_size": list(SIZE)},
        split={"train_fraction": 0.5, "val_fraction": 0.25},
    )
    assert len(dm.splits["test"]) == 6 and len(dm.splits["train"]) + len(dm.splits["val"]) == 12
    train_manifest = json.loads((dm.source.root / MANIFEST).read_text())
    test_manifest = json.loads((dm.source.test_root / MANIFEST).read_text())
    assert test_manifest["params"]["seed"] == 2 + sources.TEST_SEED_OFFSET
    assert test_manifest["params"]["num_images"] == 6
    assert train_manifest["params"]["image_size"] == test_manifest["params"]["image_size"]
    pixels = {id(r): dm.dataset("all").load(r).rgb.tobytes() for r in dm.splits["all"]}
    assert len(set(pixels.values())) == 18  # no test image repeats a training image
    assert dm.source.test_root.parent == dm.source.root.parent  # cached side by side
    assert "test: SYNTHETIC (6 images, seed 1000005)" in dm.source.line()
    with pytest.raises(ValueError, match="test_seed equals"):
        make_dm(tmp_path, synthetic={"num_images": 12, "test_images": 6, "test_seed": 0})
    with pytest.raises(ValueError, match="test_images must be an integer >= 0"):
        make_dm(tmp_path, synthetic={"num_images": 12, "test_images": -1})
