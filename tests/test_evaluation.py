"""Evaluation of a checkpoint: metrics.json, per-image CSV, panels, data overrides, multirun."""

import csv
import json

import pytest
from omegaconf import open_dict

import cli
from conftest import compose_config
from vergnet.evaluation import data_config, evaluate
from vergnet.training import train


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from conftest import TINY

    out = tmp_path_factory.mktemp("train")
    data = tmp_path_factory.mktemp("data")
    cfg = compose_config("train", [*TINY, "lowlight.noise_std=0.05", "test=false"], out, data)
    train(cfg)
    summary = json.loads((out / "train_summary.json").read_text())
    return summary["best_checkpoint"], data


def eval_cfg(tmp_path, data_dir, ckpt, *overrides):
    cfg = compose_config("eval", [f"ckpt_path={ckpt}", *overrides], tmp_path, data_dir)
    with open_dict(cfg):
        cfg.timing_repeats = 2
    return cfg


def test_metrics_json_per_image_and_panels(tmp_path, checkpoint):
    ckpt, data_dir = checkpoint
    result = evaluate(eval_cfg(tmp_path, data_dir, ckpt), overrides=[])
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(result))
    for key in (
        "grasp_accuracy",
        "grid",
        "decode",
        "crop_mode",
        "lowlight",
        "model",
        "num_parameters",
        "inference_ms_per_image",
        "data",
        "enhancement_trained",
        "checkpoint",
    ):
        assert key in saved, key
    assert saved["model"] == "vergnet" and saved["crop_mode"] == "gt_center"
    assert len(saved["grid"]["accuracy"]) == 3 and len(saved["grid"]["accuracy"][0]) == 3
    assert saved["decode"]["min_distance"] == 5  # the checkpoint's decode (eval.yaml says 20)
    # the training recipe the checkpoint was made with (the defaults here)
    assert saved["training"]["loss"]["reduction"] == "sum"
    assert saved["training"]["exposure_level"] == 0.6
    rows = list(csv.DictReader(open(tmp_path / "per_image.csv")))
    assert len(rows) == saved["num_images"] == 4
    assert sum(int(r["success"]) for r in rows) / len(rows) == pytest.approx(
        saved["grasp_accuracy"]
    )
    assert (tmp_path / "best.png").is_file() and (tmp_path / "worst.png").is_file()
    assert (tmp_path / "iterations.png").is_file()  # Fig. 4: VERGNet trained with B_FE


def test_data_overrides_change_only_what_was_given(tmp_path, checkpoint):
    ckpt, data_dir = checkpoint
    cfg = eval_cfg(tmp_path, data_dir, ckpt, "lowlight.gamma=1.8", "data.eval_crop=image_center")
    import torch

    stored = torch.load(ckpt, weights_only=True)["datamodule_hyper_parameters"]
    merged = data_config(cfg, stored, ["lowlight.gamma=1.8", "data.eval_crop=image_center"])
    assert merged["lowlight"]["gamma"] == 1.8 and merged["eval_crop"] == "image_center"
    assert merged["lowlight"]["noise_std"] == 0.05  # the checkpoint's, not eval.yaml's 0.03
    assert merged["input_size"] == 64  # the checkpoint's, not eval.yaml's
    result = evaluate(cfg, overrides=["lowlight.gamma=1.8", "data.eval_crop=image_center"])
    assert result["lowlight"]["gamma"] == 1.8 and result["crop_mode"] == "image_center"


def test_decode_override(tmp_path, checkpoint):
    ckpt, data_dir = checkpoint
    cfg = eval_cfg(tmp_path, data_dir, ckpt, "decode.threshold=0.5")
    result = evaluate(cfg, overrides=["decode.threshold=0.5"])
    assert result["decode"]["threshold"] == 0.5 and result["decode"]["min_distance"] == 5


def test_missing_checkpoint_is_a_clear_error(tmp_path, checkpoint):
    _, data_dir = checkpoint
    with pytest.raises(ValueError, match="no such checkpoint file"):
        evaluate(eval_cfg(tmp_path, data_dir, tmp_path / "nope.ckpt"), overrides=[])


def test_eval_multirun_over_gammas(tmp_path, checkpoint):
    ckpt, data_dir = checkpoint
    sweep = tmp_path / "sweep"
    cli.run(
        "eval.py",
        "-m",
        f"ckpt_path={ckpt}",
        "lowlight.gamma=1.2,1.8",
        "timing_repeats=2",
        "num_panels=1",
        f"paths.data_dir={data_dir}",
        f"hydra.sweep.dir={sweep}",
    )
    gammas = sorted(
        json.loads((sweep / j / "metrics.json").read_text())["lowlight"]["gamma"] for j in "01"
    )
    assert gammas == [1.2, 1.8]
