"""wandb as its users expect: WANDB_MODE and the offline switch, resumed run ids, best-value
summaries, and evaluations logged as tables and pictures (offline runs, parsed from their files)."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import hydra
import numpy as np
import pytest
import wandb
from hydra.errors import InstantiationException

from conftest import TINY, compose_config
from vergnet.results import PER_IMAGE_FIELDS, EvaluationResult
from vergnet.stats import wilson_interval
from vergnet.training import train
from vergnet.wandb_logging import (
    RUN_ID_FILE,
    WandbLogger,
    log_evaluation,
    read_run_id,
    resolve_mode,
    run_id_for,
)
from wandb_records import summarize, wait_for_runs

ENV = ("WANDB_MODE", "WANDB_RUN_ID", "WANDB_OFFLINE_DEFAULT")


@pytest.fixture
def env(monkeypatch, tmp_path):
    """No wandb variables from the caller's shell; every run this test starts is finished."""
    for name in ENV:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_DATA_DIR", str(tmp_path / "wandb-data"))  # artifact staging
    yield monkeypatch
    if wandb.run is not None:
        wandb.finish()


def composed(tmp_path: Path, data_dir: Path, *overrides: str):
    """(the composed tiny train config with logger=wandb, its instantiated WandbLogger)."""
    cfg = compose_config("train", [*TINY, "logger=wandb", *overrides], tmp_path, data_dir)
    return cfg, hydra.utils.instantiate(cfg.logger.wandb)


@pytest.mark.parametrize(
    "variable, mode",
    [
        (None, "offline"),  # the default when unset
        ("", "offline"),
        ("online", "online"),
        ("offline", "offline"),
        ("disabled", "disabled"),
        ("dryrun", "offline"),  # wandb's older names
        ("run", "online"),
    ],
)
def test_the_mode_follows_WANDB_MODE(env, tmp_path, data_dir, variable, mode):
    if variable is not None:
        env.setenv("WANDB_MODE", variable)
    cfg, logger = composed(tmp_path, data_dir)
    assert cfg.logger.wandb.mode == ("offline" if variable is None else variable)
    assert isinstance(logger, WandbLogger) and logger.mode == mode
    assert logger._wandb_init["mode"] == mode  # what wandb.init receives
    assert logger._offline is False  # Lightning's flag would overwrite WANDB_MODE=dryrun


@pytest.mark.parametrize(
    "variable, overrides, mode",
    [
        (None, ["logger.wandb.offline=false"], "online"),  # the older documented switch
        ("online", ["logger.wandb.offline=true"], "offline"),  # it wins over WANDB_MODE
        ("offline", ["logger.wandb.mode=online"], "online"),  # an explicit key beats the env
        (None, ["logger.wandb.mode=disabled"], "disabled"),
    ],
)
def test_config_keys_choose_the_mode(env, tmp_path, data_dir, variable, overrides, mode):
    if variable is not None:
        env.setenv("WANDB_MODE", variable)
    _, logger = composed(tmp_path, data_dir, *overrides)
    assert logger.mode == mode and logger._wandb_init["mode"] == mode


def test_bad_settings_are_errors_that_name_them(env, tmp_path, data_dir):
    env.setenv("WANDB_MODE", "sometimes")
    with pytest.raises((ValueError, InstantiationException), match="WANDB_MODE"):
        composed(tmp_path, data_dir)
    env.delenv("WANDB_MODE")
    env.setenv("WANDB_OFFLINE_DEFAULT", "false")  # the old, never-working variable
    with pytest.raises((ValueError, InstantiationException), match="WANDB_OFFLINE_DEFAULT"):
        composed(tmp_path, data_dir)
    env.delenv("WANDB_OFFLINE_DEFAULT")
    with pytest.raises((ValueError, InstantiationException), match="log_model"):
        composed(tmp_path, data_dir, "logger.wandb.log_model=true")  # offline: nothing to upload
    with pytest.raises((ValueError, InstantiationException), match="summaries"):
        composed(tmp_path, data_dir, "logger.wandb.summaries={val/loss:lowest}")
    with pytest.raises(ValueError, match="offline"):
        resolve_mode(offline="false")  # a string is not a switch


class _FakeRun:
    def __init__(self):
        self.metrics = {}

    def define_metric(self, name, **options):
        self.metrics[name] = options


def test_online_reaches_wandb_init_and_the_environment_is_left_alone(env, tmp_path, data_dir):
    """No network: wandb.init is replaced; Lightning's own path to it is what runs."""
    env.setenv("WANDB_MODE", "online")
    calls = []

    def fake_init(**kwargs):
        calls.append(kwargs)
        return _FakeRun()

    env.setattr(wandb, "init", fake_init)
    _, logger = composed(tmp_path, data_dir)
    run = logger.experiment
    assert len(calls) == 1 and calls[0]["mode"] == "online" and calls[0]["resume"] == "allow"
    assert calls[0]["id"] == (tmp_path / RUN_ID_FILE).read_text().strip()
    assert os.environ["WANDB_MODE"] == "online"  # not rewritten to "dryrun"
    assert run.metrics["val/grasp_acc"]["summary"] == "max"
    assert run.metrics["val/loss"]["summary"] == "min"
    assert run.metrics["val/grasp_acc"]["step_metric"] == "trainer/global_step"


def test_an_explicit_offline_mode_beats_WANDB_MODE_online_in_wandb_itself(env, tmp_path):
    env.setenv("WANDB_MODE", "online")  # were it read, this test would try the network
    logger = WandbLogger(save_dir=str(tmp_path), mode="offline", project="vergnet-test")
    run = logger.experiment
    assert run.offline and run.settings.mode == "offline"
    wandb.finish()


def test_only_training_resumes_a_wandb_run(env, tmp_path, data_dir):
    ckpt = str(tmp_path / "old" / "checkpoints" / "last.ckpt")
    train_cfg = compose_config(
        "train", [*TINY, "logger=wandb", f"ckpt_path={ckpt}"], tmp_path, data_dir
    )
    assert train_cfg.logger.wandb.resume_from == ckpt
    assert (
        compose_config(
            "train", [*TINY, "logger=wandb"], tmp_path, data_dir
        ).logger.wandb.resume_from
        is None
    )
    eval_cfg = compose_config("eval", [f"ckpt_path={ckpt}"], tmp_path, data_dir)
    assert eval_cfg.logger.wandb.resume_from is None  # eval.py scores ckpt_path in its own run


def test_run_ids_are_stored_and_read_back(env, tmp_path, caplog):
    first, second, third = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    run_id = run_id_for(first)
    assert read_run_id(first) == run_id and len(run_id) == 8
    assert run_id_for(second, first / "checkpoints" / "last.ckpt") == run_id  # resumed
    assert read_run_id(second) == run_id  # and stored in the new run directory
    assert run_id_for(first, "last") == run_id  # Lightning's name: this run's own checkpoints
    with caplog.at_level(logging.WARNING, logger="vergnet.wandb_logging"):
        fresh = run_id_for(third, tmp_path / "old" / "checkpoints" / "last.ckpt")
    assert fresh != run_id and "new wandb run" in caplog.text
    assert run_id_for(third) != fresh  # no checkpoint: a new run, always
    assert run_id_for(third, run_id="fixed-1") == "fixed-1"
    env.setenv("WANDB_RUN_ID", "sweep42")  # wandb agent's run
    assert run_id_for(third, first / "checkpoints" / "last.ckpt") == "sweep42"
    (third / RUN_ID_FILE).write_text("not an id!\n")
    with pytest.raises(ValueError, match=RUN_ID_FILE):
        read_run_id(third)


def test_a_resumed_training_continues_the_same_wandb_run(env, tmp_path, data_dir):
    """Two offline trainings, the second resumed from the first's last.ckpt into a NEW run dir."""
    env.setenv("WANDB_MODE", "offline")
    common = ["logger=wandb", "test=false", "++callbacks.panels=null"]
    first, second = tmp_path / "first", tmp_path / "second"
    cfg = compose_config("train", [*TINY, *common, "trainer.max_epochs=1"], first, data_dir)
    train(cfg)
    last = first / "checkpoints" / "last.ckpt"
    cfg = compose_config(
        "train", [*TINY, *common, "trainer.max_epochs=2", f"ckpt_path={last}"], second, data_dir
    )
    train(cfg)
    (run_a,), (run_b,) = wait_for_runs(first), wait_for_runs(second)
    a, b = summarize(run_a), summarize(run_b)
    run_id = read_run_id(first)
    assert a["run"].run_id == b["run"].run_id == run_id == read_run_id(second)
    steps_a, steps_b = a["values"]["trainer/global_step"], b["values"]["trainer/global_step"]
    assert max(steps_b) > max(steps_a) == 2  # the resumed run goes on counting steps
    for record in (a, b):
        assert record["metrics"]["val/grasp_acc"].summary.max
        assert record["metrics"]["val/loss"].summary.min


def _result(checkpoint: Path | str = "") -> EvaluationResult:
    grid = {
        "iou_thresholds": [0.25, 0.3],
        "angle_thresholds": [20.0, 30.0],
        "accuracy": [[0.5, 0.75], [0.25, 0.5]],
    }
    return EvaluationResult.from_counts(
        3,
        4,
        model="vergnet",
        split="test",
        iou_threshold=0.25,
        angle_threshold=30.0,
        top_k=1,
        grid=grid,
        inference_ms_per_image=12.5,
        checkpoint=str(checkpoint),
        checkpoint_selection="val",
    )


def _rows() -> list[dict]:
    rows = []
    for i in range(4):
        row = dict.fromkeys(PER_IMAGE_FIELDS, 0.5)
        row.update(id=f"img{i}", success=int(i != 2), num_targets=3)
        rows.append(row)
    rows[3]["angle_error_deg"] = float("nan")  # no prediction: non-finite values are nulls
    return rows


def test_log_evaluation_writes_tables_and_pictures_to_the_run(env, tmp_path):
    logger = WandbLogger(save_dir=str(tmp_path), mode="offline", project="vergnet-test")
    rng = np.random.default_rng(0)
    picture = rng.integers(0, 255, (40, 60, 3), dtype=np.uint8)
    panels = {"best": picture, "worst": picture[:20], "iterations": picture, "per_image": {}}
    panels["per_image"]["img1"] = picture[:, :30]
    trained = tmp_path / "trained"  # the evaluated checkpoint's run, with its wandb run id
    (trained / "checkpoints").mkdir(parents=True)
    (trained / RUN_ID_FILE).write_text("trained1\n")
    result = _result(trained / "checkpoints" / "best.ckpt")
    keys = log_evaluation(logger, result, _rows(), panels, "test")
    wandb.finish()
    (path,) = wait_for_runs(tmp_path)
    record = summarize(path)
    expected = {
        "eval/test/grasp_accuracy",
        "eval/test/accuracy_ci95_low",
        "eval/test/accuracy_ci95_high",
        "eval/test/num_images",
        "eval/test/num_successes",
        "eval/test/inference_ms_per_image",
        "eval/test/per_image",
        "eval/test/grid_table",
        "eval/test/grid_heatmap",
        "eval/test/panels/best",
        "eval/test/panels/worst",
        "eval/test/panels/iterations",
    }
    assert set(keys) == expected and expected <= record["history"]
    conditions = record["config_values"]["eval/test"]
    assert conditions["checkpoint_wandb_run"] == "trained1"  # links the evaluated training run
    assert conditions["checkpoint_selection"] == "val" and conditions["model"] == "vergnet"
    summary = record["summary"]
    assert summary["eval/test/grasp_accuracy"] == 0.75 and summary["eval/test/num_images"] == 4
    low, high = wilson_interval(3, 4)
    assert summary["eval/test/accuracy_ci95_low"] == pytest.approx(low)
    assert summary["eval/test/accuracy_ci95_high"] == pytest.approx(high)
    files = path.parent / "files"

    def table(key):
        (value,) = record["values"][key]
        assert value["_type"] == "table-file"
        return json.loads((files / value["path"]).read_text())

    per_image = table("eval/test/per_image")
    assert per_image["columns"] == [*PER_IMAGE_FIELDS, "panel"]
    ids = [row[0] for row in per_image["data"]]
    assert ids == ["img0", "img1", "img2", "img3"]
    successes = [row[PER_IMAGE_FIELDS.index("success")] for row in per_image["data"]]
    assert successes == [1, 1, 0, 1]
    assert per_image["data"][3][PER_IMAGE_FIELDS.index("angle_error_deg")] is None
    # The pictures in a table travel in its artifact (offline: staged until `wandb sync`).
    (entries,) = [e for name, e in record["artifacts"].items() if "testper_image" in name]
    (staged_table,) = [Path(v) for k, v in entries.items() if k.endswith(".table.json")]
    staged = json.loads(staged_table.read_text())
    panel_cells = [row[-1] for row in staged["data"]]
    assert panel_cells[0] is None and panel_cells[2] is None and panel_cells[3] is None
    assert panel_cells[1]["_type"] == "image-file" and panel_cells[1]["width"] == 30
    assert Path(entries[panel_cells[1]["path"]]).is_file()
    grid = table("eval/test/grid_table")
    assert grid["columns"] == ["iou_threshold", "angle<20", "angle<30"]
    assert grid["data"] == [[0.25, 0.5, 0.75], [0.3, 0.25, 0.5]]
    (best,) = record["values"]["eval/test/panels/best"]
    assert (best["width"], best["height"]) == (60, 40) and (files / best["path"]).is_file()
    (worst,) = record["values"]["eval/test/panels/worst"]
    assert worst["height"] == 20
    (heatmap,) = record["values"]["eval/test/grid_heatmap"]
    assert heatmap["_type"] == "image-file" and (files / heatmap["path"]).is_file()


def test_log_evaluation_refuses_what_it_cannot_log(env, tmp_path):
    logger = WandbLogger(save_dir=str(tmp_path), mode="offline", project="vergnet-test")
    with pytest.raises(ValueError, match="unknown panels"):
        log_evaluation(logger, _result(), _rows(), {"middle": np.zeros((2, 2, 3))}, "test")
    rows = _rows()
    del rows[1]["best_iou"]
    with pytest.raises(ValueError, match="row 1 has no .'best_iou'."):
        log_evaluation(logger, _result(), rows, {}, "test")
    with pytest.raises(TypeError, match="WandbLogger"):
        log_evaluation(object(), _result(), _rows(), {}, "test")
    assert wandb.run is None  # nothing was started for a refused call
