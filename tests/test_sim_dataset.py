"""The simulated dataset: cached like the synthetic one, written in Jacquard's layout (the
project's reader and DataModule serve it unchanged), labels that are simulated successes and lie
across the object, train objects only, the same files whatever the workers."""

import hashlib
import json
import logging
import math
import re
import socket
import subprocess
import sys

import numpy as np
import pytest

from conftest import TINY, compose_config
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.jacquard import discover_jacquard_report, load_jacquard
from vergnet.sim.dataset import MANIFEST, ensure_sim_dataset
from vergnet.sim.objects import catalogue

PARAMS = {
    "num_images": 3,
    "num_objects": 3,
    "candidates": 4,
    "image_size": [240, 320],
    "progress": False,
}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("simdata")
    return ensure_sim_dataset(root, workers=1, **PARAMS)


def _digest(folder):
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    return {
        p.relative_to(folder).as_posix(): hashlib.sha1(p.read_bytes()).hexdigest() for p in files
    }


def test_cached_and_complete(dataset):
    manifest = json.loads((dataset / MANIFEST).read_text())
    assert dataset.name.startswith("sim-") and manifest["generator"] == "vergnet.sim.dataset"
    counts = manifest["counts"]
    assert counts["images"] == 3
    assert counts["candidates_kept"] == counts["trial_outcomes"].get("success", 0)
    assert sum(counts["trial_outcomes"].values()) == counts["candidates_tried"]
    stamp = (dataset / MANIFEST).stat().st_mtime_ns
    assert ensure_sim_dataset(dataset.parent, **PARAMS) == dataset  # reused, not regenerated
    assert (dataset / MANIFEST).stat().st_mtime_ns == stamp


def test_incomplete_folder_is_regenerated_and_bad_params_refused(tmp_path, caplog):
    small = {**PARAMS, "num_images": 1, "num_objects": 1, "candidates": 2}
    path = ensure_sim_dataset(tmp_path, **small)
    (path / MANIFEST).unlink()  # as if interrupted
    (path / "stale.txt").write_text("x")
    # the scratch folder of a generator killed hard: a pid that runs no more, on this host
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    host = re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname().split(".")[0])
    killed = tmp_path / f".{path.name}.tmp-{dead}@{host}.abc123"
    killed.mkdir()
    with caplog.at_level(logging.WARNING, logger="vergnet.data.scratch"):
        again = ensure_sim_dataset(tmp_path, **small)
    assert again == path and (path / MANIFEST).is_file() and not (path / "stale.txt").exists()
    assert not killed.exists()
    assert "removed stale simulated dataset generator scratch folder" in caplog.text
    assert "replacing" in caplog.text and "no manifest.json" in caplog.text
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['num_scenes'\]"):
        ensure_sim_dataset(tmp_path, num_scenes=3)
    with pytest.raises(ValueError, match="layout must be 'jacquard'"):
        ensure_sim_dataset(tmp_path, layout="cornell")
    with pytest.raises(ValueError, match="num_objects must be in"):
        ensure_sim_dataset(tmp_path, num_objects=5000)


def test_jacquard_reader_and_datamodule_serve_it(dataset):
    records, problems = discover_jacquard_report(dataset)
    assert len(records) == 3 and problems == []
    train_ids = {a.id for a in catalogue()["train"]}
    manifest = json.loads((dataset / MANIFEST).read_text())
    per_image = sum(len(o["images"]) for o in manifest["objects"])
    assert per_image == 3
    total = 0
    for record in records:
        assert record.object_id in train_ids  # test objects never appear
        sample = load_jacquard(record, depth="stereo")
        assert sample.rgb.shape == (240, 320, 3) and sample.mask.any()
        assert 0.4 < float(np.median(sample.depth)) < 0.8  # the camera is 0.5-0.7 m up
        total += len(sample.grasps)
    assert total == manifest["counts"]["positives"] > 0
    module = GraspDataModule(
        format="jacquard", root=str(dataset), input_size=64, crop_size=150,
        eval_crop="mask_center", train_crop="mask_center", depth_source="stereo",
        split={"mode": "object", "train_fraction": 0.67, "val_fraction": 0.0}, batch_size=2,
    )  # fmt: skip
    module.setup("fit")
    batch = next(iter(module.train_dataloader()))
    assert batch["x"].shape[1:] == (4, 64, 64)


def test_labels_lie_across_the_object(dataset):
    """A kept grasp is centred on the object with both fingers off it: checked against the
    mask, which the simulation that kept the grasp never looked at."""
    checked = good = 0
    for record in discover_jacquard_report(dataset)[0]:
        sample = load_jacquard(record)
        mask = sample.mask
        h, w = mask.shape
        for x, y, angle, opening, _ in sample.grasps.tolist():
            ux, uy = math.cos(angle), -math.sin(angle)
            fingers = [(x + s * opening / 2 * ux, y + s * opening / 2 * uy) for s in (-1, 1)]
            inside = [0 <= fx < w and 0 <= fy < h for fx, fy in fingers]
            centre_on = mask[int(round(y)), int(round(x))]
            fingers_off = all(
                ok and not mask[int(round(fy)), int(round(fx))]
                for ok, (fx, fy) in zip(inside, fingers)
            )
            checked += 1
            good += bool(centre_on and fingers_off)
    assert checked > 0 and good / checked >= 0.9, (good, checked)


def test_same_files_whatever_the_workers(dataset, tmp_path):
    two = ensure_sim_dataset(tmp_path, workers=2, **PARAMS)
    assert two.name == dataset.name
    assert _digest(two) == _digest(dataset)


def test_experiment_robot_sim_train_generates_and_trains(tmp_path, data_dir):
    """data=sim end to end: the DataModule's generator call makes the dataset, training runs."""
    from vergnet.training import train

    cfg = compose_config(
        "train",
        [*TINY, "experiment=robot_sim_train", "model=grconvnet", "data.synthetic.num_images=6",
         "data.synthetic.num_objects=6", "data.synthetic.candidates=2", "data.split.mode=object",
         "data.split.train_fraction=0.5", "data.split.val_fraction=0.34", "test=false"],
        tmp_path,
        tmp_path / "data",
    )  # fmt: skip
    assert cfg.data.synthetic.generator == "sim" and cfg.data.depth_source == "stereo"
    metrics = train(cfg)
    assert metrics["train/loss"] > 0
    made = list((tmp_path / "data" / "sim").glob("sim-*/manifest.json"))
    assert len(made) == 1
    assert json.loads(made[0].read_text())["params"]["image_size"] == [120, 160]
