"""Training end to end: configs compose, every model trains, resume, determinism, DDP on CPU."""

import csv
import json
from pathlib import Path

import lightning as L
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import InstantiationException
from hydra.utils import instantiate

import cli
from conftest import CONF, TINY
from vergnet.models import MODEL_NAMES
from vergnet.training import build_module, train


def compose_default(*overrides: str):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=list(overrides))


def test_default_job_config():
    cfg = compose_default()
    assert cfg.model.name == "vergnet"
    assert cfg.data.modality == "rgbd" and cfg.data.format == "cornell"
    assert cfg.data.synthetic is not None  # the embedded synthetic dataset
    assert cfg.lowlight.mode == "gamma" and cfg.lowlight.gamma == 1.5
    assert cfg.enhancement.enabled is True
    assert cfg.model.net.in_channels == 4
    assert cfg.optimizer._target_ == "torch.optim.Adam" and cfg.optimizer.lr == pytest.approx(1e-3)
    assert cfg.scheduler._target_.endswith("CosineAnnealingLR") and cfg.scheduler.T_max is None
    assert (cfg.loss.lam, cfg.loss.mu) == (1.0, 0.9)
    e = cfg.enhancement
    assert (e.exposure_weight, e.color_weight, e.smoothness_weight) == (10, 5, 1600)


@pytest.mark.parametrize(
    "overrides, channels",
    [(["modality=depth"], 1), (["modality=rgb"], 3), (["data.modality=rgbd"], 4)],
)
def test_modality_group_sets_input_channels(overrides, channels):
    cfg = compose_default(*overrides)
    assert cfg.model.net.in_channels == channels
    assert build_module(cfg).net.in_channels == channels


def test_lowlight_presets_and_plain_keys():
    assert compose_default("lowlight=g1.8").lowlight.gamma == 1.8
    assert compose_default("lowlight=none").lowlight.mode == "none"
    assert compose_default("lowlight=physical").lowlight.mode == "physical"
    assert compose_default("lowlight.gamma=1.33").lowlight.gamma == 1.33


def test_enhancement_switch():
    assert build_module(compose_default()).use_enhancement
    assert not build_module(compose_default("enhancement=off")).use_enhancement
    # baselines have no branch: the switch is ignored, not an error
    assert not build_module(compose_default("model=grconvnet")).use_enhancement


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_fast_dev_run_every_model(model, tiny_train_cfg):
    cfg = tiny_train_cfg(f"model={model}", "debug=fdr")
    metrics = train(cfg)
    assert "test/grasp_acc" in metrics and 0.0 <= metrics["test/grasp_acc"] <= 1.0
    assert metrics["train/loss"] > 0


def test_train_then_test_writes_checkpoint_and_summary(tiny_train_cfg):
    cfg = tiny_train_cfg()
    metrics = train(cfg)
    tmp = Path(cfg.paths.output_dir)
    summary = json.loads((tmp / "train_summary.json").read_text())
    assert summary["best_checkpoint"].endswith(".ckpt")
    assert (tmp / "checkpoints" / "last.ckpt").is_file()
    link = tmp / "checkpoints" / "best.ckpt"  # a stable name for the best checkpoint
    assert link.is_symlink() and link.resolve() == Path(summary["best_checkpoint"]).resolve()
    for key in (
        "val/grasp_acc",
        "test/grasp_acc",
        "train/enhance",
        "train/grasp",
        "test/grid/iou0.25_ang30",
    ):
        assert key in metrics, key
    # the checkpoint rebuilds its network without the Hydra config
    from vergnet.module import GraspModule

    module = GraspModule.load_from_checkpoint(summary["best_checkpoint"], weights_only=False)
    x = torch.zeros(1, 4, 64, 64)
    assert module(x)["quality"].shape == (1, 1, 64, 64)
    raw = torch.load(
        summary["best_checkpoint"], weights_only=True
    )  # plain types only: safe to load
    assert raw["datamodule_hyper_parameters"]["modality"] == "rgbd"


def test_enhancement_off_logs_no_enhancement_terms(tiny_train_cfg):
    metrics = train(tiny_train_cfg("enhancement=off", "test=false"))
    assert "train/grasp" in metrics and not any(k.startswith("train/enh") for k in metrics)


def test_overfit_one_batch_reduces_grasp_loss(tiny_train_cfg):
    """A sound pipeline fits one fixed batch: the grasp loss falls by more than half."""
    cfg = tiny_train_cfg(
        "model=grconvnet",
        "data.augment.rotate90=false",
        "data.augment.zoom=[1.0,1.0]",
        "scheduler=none",
    )
    datamodule = instantiate(cfg.data, _convert_="all")
    datamodule.setup()
    module = build_module(cfg)
    batch = next(iter(datamodule.train_dataloader()))
    start = module._losses(batch, module(batch["x"]))["grasp"].item()
    trainer = L.Trainer(
        max_epochs=25,
        overfit_batches=1,
        limit_val_batches=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        accelerator="cpu",
        devices=1,
    )
    trainer.fit(module, datamodule=datamodule)
    module.eval()
    end = module._losses(batch, module(batch["x"]))["grasp"].item()
    assert end < 0.5 * start, (start, end)


def test_same_seed_same_metrics(tiny_train_cfg, tmp_path):
    a = train(tiny_train_cfg("trainer.deterministic=true", "test=false"))
    b = train(tiny_train_cfg("trainer.deterministic=true", "test=false"))
    for key in ("train/loss_epoch", "val/loss", "val/grasp_acc"):
        assert a[key] == b[key], key


class Crash(RuntimeError):
    pass


class _Interrupt(L.pytorch.Callback):
    """Kills training abruptly after ``at`` optimizer steps (a crash or a pre-empted job)."""

    def __init__(self, at: int):
        self.at = at

    def on_train_batch_end(self, trainer, *args):
        if trainer.global_step >= self.at:
            raise Crash("simulated interruption")


def test_resume_from_last_checkpoint(tiny_train_cfg, tmp_path):
    steps_per_epoch = 2  # limit_train_batches in the tiny config
    full = tiny_train_cfg("trainer.max_epochs=2", "test=false")

    # An uninterrupted 2-epoch run for reference.
    datamodule = instantiate(full.data, _convert_="all")
    trainer = instantiate(full.trainer, logger=False, enable_checkpointing=False)
    trainer.fit(build_module(full), datamodule=datamodule)
    assert trainer.global_step == 2 * steps_per_epoch

    # Interrupted in epoch 2: last.ckpt holds epoch 1.
    ckpt_dir = tmp_path / "checkpoints"
    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=ckpt_dir, save_last=True)
    trainer = instantiate(
        full.trainer, logger=False, callbacks=[ckpt, _Interrupt(steps_per_epoch + 1)]
    )
    with pytest.raises(Crash):
        trainer.fit(build_module(full), datamodule=instantiate(full.data, _convert_="all"))
    assert trainer.global_step == steps_per_epoch + 1 and (ckpt_dir / "last.ckpt").is_file()
    assert torch.load(ckpt_dir / "last.ckpt", weights_only=True)["global_step"] == steps_per_epoch

    # Resume through train(cfg) with ckpt_path: it continues to the same number of steps.
    resumed = tiny_train_cfg(
        "trainer.max_epochs=2", "test=false", f"ckpt_path={ckpt_dir / 'last.ckpt'}"
    )
    datamodule = instantiate(resumed.data, _convert_="all")
    trainer = instantiate(resumed.trainer, logger=False, enable_checkpointing=False)
    trainer.fit(build_module(resumed), datamodule=datamodule, ckpt_path=resumed.ckpt_path)
    assert trainer.global_step == 2 * steps_per_epoch
    assert trainer.current_epoch == 2


def test_config_errors_name_the_key(tiny_train_cfg):
    cases = {
        "data.modality=thermal": "data.modality",
        "lowlight.gamma=0": "lowlight.gamma",
        "lowlight.noise_std=-0.1": "lowlight.noise_std",
        "data.eval_crop=random": "data.eval_crop",
        "data.split.train_fraction=1.5": "train_fraction",
    }
    for override, key in cases.items():
        cfg = tiny_train_cfg(override)
        with pytest.raises((ValueError, InstantiationException), match=key.replace(".", r"\.")):
            dm = instantiate(cfg.data, _convert_="all")
            dm.setup()


def test_missing_root_and_empty_dataset(tiny_train_cfg, tmp_path):
    cfg = tiny_train_cfg("data.synthetic=null", f"data.root={tmp_path / 'nowhere'}")
    with pytest.raises((ValueError, InstantiationException), match="data.root"):
        instantiate(cfg.data, _convert_="all").setup()
    (tmp_path / "empty").mkdir()
    cfg = tiny_train_cfg("data.synthetic=null", f"data.root={tmp_path / 'empty'}")
    with pytest.raises(ValueError, match="no cornell images"):
        instantiate(cfg.data, _convert_="all").setup()


def test_split_that_leaves_a_side_empty(tiny_train_cfg):
    cfg = tiny_train_cfg(
        "data.limit=2", "data.split.train_fraction=0.9", "data.split.val_fraction=0.5"
    )
    with pytest.raises(ValueError, match="empty"):
        instantiate(cfg.data, _convert_="all").setup()


def test_ddp_cpu_two_processes_finish_with_the_one_process_metrics(tmp_path, data_dir):
    """Two gloo processes train and test through the CLI (world size 2, asserted from the run):
    the run ends with exit 0, one output dir, and a metrics.json / per_image.csv identical to a
    one-process evaluation of the same checkpoint on the same images."""
    run_dir = tmp_path / "run"
    cli.run(
        "train.py",
        "trainer=ddp_cpu",
        *TINY,
        "trainer.devices=2",  # after TINY, which sets 1
        "trainer.strategy=ddp",
        "data.batch_size=2",
        "decode.threshold=-1000",  # an untrained net: keep every peak, so rows carry numbers
        "trainer.limit_test_batches=null",  # 4 test images: 2 per rank
        f"paths.data_dir={data_dir}",
        f"paths.log_dir={tmp_path / 'logs'}",
        f"hydra.run.dir={run_dir}",
    )
    summary = json.loads((run_dir / "train_summary.json").read_text())
    assert summary["world_size"] == 2
    assert (run_dir / "train_ddp_process_1.log").is_file()  # rank 1 ran, in the same directory
    ddp = json.loads((run_dir / "metrics.json").read_text())
    assert ddp["num_images"] == 4
    assert summary["metrics"]["test/grasp_acc"] == pytest.approx(ddp["grasp_accuracy"])
    one = tmp_path / "eval"
    cli.run(
        "eval.py",
        f"ckpt_path={summary['best_checkpoint']}",
        "logger=csv",
        "trainer.accelerator=cpu",
        "timing_repeats=2",
        f"paths.data_dir={data_dir}",
        f"hydra.run.dir={one}",
    )
    single = json.loads((one / "metrics.json").read_text())
    for key in ("num_images", "num_successes", "grasp_accuracy", "grid", "accuracy_ci95"):
        assert ddp[key] == single[key], key
    # Same images, same outcomes; numbers agree to float32 precision (other batch compositions).
    rows = [list(csv.DictReader(open(d / "per_image.csv"))) for d in (run_dir, one)]
    assert [(r["id"], r["success"]) for r in rows[0]] == [(r["id"], r["success"]) for r in rows[1]]
    for a, b in zip(*rows):
        for key in ("best_iou", "score", "x", "y", "opening"):
            assert float(a[key]) == pytest.approx(float(b[key]), rel=1e-5, abs=1e-4), key
    assert not (tmp_path / "logs").exists() or not any(
        (tmp_path / "logs").rglob("train_summary.json")
    )


def test_overfit_check_reads_the_grasp_loss(caplog):
    import logging
    from types import SimpleNamespace

    from vergnet.runs import OverfitCheck

    caplog.set_level(logging.INFO)
    for history, warned in (([2.0, 0.5, 0.1], False), ([2.0, 1.5, 1.0], True)):
        check = OverfitCheck(min_reduction=10)
        trainer = SimpleNamespace(is_global_zero=True, callback_metrics={})
        for value in history:
            trainer.callback_metrics = {"train/grasp_epoch": torch.tensor(value),
                                        "train/enhance_epoch": torch.tensor(29.85)}  # fmt: skip
            check.on_train_epoch_end(trainer, None)
        caplog.clear()
        check.on_train_end(trainer, None)
        record = caplog.records[-1]
        assert f"grasp loss 2 -> {history[-1]:.4g}" in record.message and "floor" in record.message
        assert (record.levelno == logging.WARNING) == warned


def test_resuming_a_finished_run_reports_its_best_validation_score(tiny_train_cfg, tmp_path):
    """Fit has nothing left to do, so no validation runs: the summary gives the checkpoint's best
    score, not NaN, and the test still runs on the best checkpoint."""
    first = train(tiny_train_cfg("test=false"))
    last = tmp_path / "checkpoints" / "last.ckpt"
    best = json.loads((tmp_path / "train_summary.json").read_text())["best_checkpoint"]
    states = torch.load(last, weights_only=False)["callbacks"]
    selection = next(v for k, v in states.items() if k.startswith("ModelCheckpoint"))
    assert best and selection["best_model_path"] == best  # last.ckpt knows this epoch's best
    again = train(tiny_train_cfg(f"ckpt_path={last}"))
    assert again["val/grasp_acc"] == pytest.approx(first["val/grasp_acc"])
    assert "test/grasp_acc" in again
