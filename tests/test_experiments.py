"""The paper's experiments as configs, multirun end to end, Optuna / SLURM configs, wandb offline."""

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

import cli
from conftest import CONF, TINY
from vergnet.training import build_module, train
from wandb_records import summarize, wait_for_runs


def compose_train(*overrides: str, hydra_cfg: bool = True):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=hydra_cfg)


def sweep_params(cfg) -> dict:
    return dict(cfg.hydra.sweeper.params)


@pytest.mark.parametrize(
    "name, axes",
    [
        ("table1_cornell", {"model": 5, "lowlight": 3}),
        ("table2_jacquard", {"model": 5, "lowlight": 3}),
        ("thresholds", {"model": 2, "lowlight": 3}),
        ("ablation", {"ablation": 3, "seed": 3}),
    ],
)
@pytest.mark.parametrize("scale", ["cpu", "smoke", "full"])
def test_experiments_compose_at_every_scale(name, axes, scale):
    cfg = compose_train(f"experiment={name}", f"scale={scale}")
    assert cfg.experiment_name == name and cfg.seed == 1
    # One cell runs on its own; the grid is a multirun (-m) over the sweeper's params.
    assert cfg.hydra.mode is None
    params = sweep_params(cfg)
    assert {k: len(str(v).split(",")) for k, v in params.items()} == axes
    # A size preset never changes the data source: the table experiments pick the real dataset
    # at every scale, the ablation keeps the default (synthetic) data.
    assert (cfg.data.synthetic is None) == (name != "ablation")
    if name == "ablation":  # a separate 1,000-image test set, 300 (96 at smoke) training images
        assert cfg.data.synthetic.test_images == 1000
        assert cfg.data.synthetic.num_images == (96 if scale == "smoke" else 300)
    if scale == "cpu":  # half-width networks
        assert cfg.width == 0.5 and cfg.data.input_size == 112
    elif scale == "smoke":
        assert cfg.width == 0.25 and cfg.trainer.max_epochs == 3
    else:  # the papers' sizes
        assert cfg.width == 1.0
        assert cfg.data.input_size == (300 if name in ("table2_jacquard", "thresholds") else 224)


def test_a_table_experiment_on_synthetic_data_is_an_explicit_choice():
    cfg = compose_train("experiment=table1_cornell", "data=synthetic", "scale=cpu")
    assert cfg.data.synthetic is not None and cfg.data.format == "cornell"
    cfg = compose_train("experiment=thresholds", "data=synthetic_jacquard", "scale=cpu")
    assert cfg.data.synthetic is not None and cfg.data.format == "jacquard"


@pytest.mark.parametrize(
    "job, modality, bfe",
    [
        ("depth_baseline", "depth", False),
        ("rgbd_baseline", "rgbd", False),
        ("rgbd_bfe", "rgbd", True),
    ],
)
def test_ablation_rows_are_table_three(job, modality, bfe):
    cfg = compose_train("experiment=ablation", f"ablation={job}")
    assert cfg.model.name == "vergnet"
    assert cfg.data.modality == modality and cfg.enhancement.enabled is bfe
    assert cfg.model.net.in_channels == (1 if modality == "depth" else 4)
    assert cfg.lowlight.gamma == 1.5
    assert compose_train("experiment=ablation").data.modality == "rgbd"  # the default cell


def test_ablation_grid_runs_cells_as_a_multirun(tmp_path, data_dir):
    sweep_dir = tmp_path / "multirun"
    cli.run(
        "train.py",
        *["-m", "experiment=ablation", "ablation=depth_baseline,rgbd_bfe", "seed=1", "debug=fdr",
         *TINY, "synthetic_test_images=0", f"paths.data_dir={data_dir}",
         f"paths.log_dir={tmp_path / 'logs'}", f"hydra.sweep.dir={sweep_dir}"],
    )  # fmt: skip
    rows = [json.loads((sweep_dir / j / "metrics.json").read_text()) for j in "01"]
    assert [(r["modality"], r["enhancement_trained"], r["seed"]) for r in rows] == [
        ("depth", False, 1),
        ("rgbd", True, 1),
    ]
    assert not (sweep_dir / "2").exists()


def test_finetune_needs_a_checkpoint_and_lowers_lr():
    cfg = compose_train("experiment=finetune", "init_from=some.ckpt", "scale=cpu")
    assert cfg.optimizer.lr == pytest.approx(1e-4) and cfg.init_from == "some.ckpt"
    with pytest.raises(ValueError, match="init_from is missing"):
        build_module(compose_train("experiment=finetune"))


def test_optuna_and_slurm_configs_compose():
    cfg = compose_train("hparams_search=optuna")
    assert "OptunaSweeper" in cfg.hydra.sweeper._target_
    assert cfg.hydra.sweeper.direction == "maximize" and cfg.optimized_metric == "val/grasp_acc"
    assert set(sweep_params(cfg)) >= {
        "optimizer.lr",
        "loss.lam",
        "loss.mu",
        "enhancement.exposure_weight",
        "enhancement.color_weight",
        "enhancement.smoothness_weight",
        "width",
    }
    slurm = compose_train("hydra/launcher=slurm", "trainer=ddp")
    assert "SlurmLauncher" in slurm.hydra.launcher._target_
    assert slurm.hydra.launcher.tasks_per_node == slurm.trainer.devices


def test_tiny_multirun_two_jobs(tmp_path, data_dir):
    sweep_dir = tmp_path / "multirun"
    cli.run(
        "train.py",
        *[
            "-m",
            "model=vergnet,grconvnet",
            "debug=fdr",
            *TINY,
            f"paths.data_dir={data_dir}",
            f"paths.log_dir={tmp_path / 'logs'}",
            f"hydra.sweep.dir={sweep_dir}",
        ],
    )
    for job, model in (("0", "vergnet"), ("1", "grconvnet")):
        out = sweep_dir / job
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["model"] == model
        assert 0.0 <= metrics["grasp_accuracy"] <= 1.0
        assert (out / "train_summary.json").is_file() and (out / "per_image.csv").is_file()
        assert (out / ".hydra" / "overrides.yaml").read_text().count(f"model={model}") == 1


def test_wandb_offline_run_directory(tiny_train_cfg, monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_DATA_DIR", str(tmp_path / "wandb-data"))  # artifact staging
    monkeypatch.delenv("WANDB_RUN_ID", raising=False)
    cfg = tiny_train_cfg(
        "logger=wandb", "callbacks.panels.every_n_epochs=1", "callbacks.panels.num_samples=2"
    )
    train(cfg)
    out = Path(cfg.paths.output_dir)
    # wandb's service may still be writing after finish() returned (issue 12): wait for the
    # run's exit record and a stable size before parsing.
    runs = wait_for_runs(out, count=1)
    assert len(runs) == 1, "one wandb run per job"
    record = summarize(runs[0])
    for key in (
        "val/grasp_acc",
        "train/loss_epoch",
        "val/enhance",
        "val/enh_spatial",
        "test/grasp_acc",
        "val/grid/iou0.3_ang25",
        "trainer/global_step",
        "val/panels",  # Fig. 7/8 panels
        "val/enhancement_steps",  # Fig. 4
        "val/grid_table",  # the threshold grid, as a table
        "val/grid_heatmap",  # and as a picture
        "test/grid_table",
        "eval/test/grasp_accuracy",  # the evaluation writer's metrics.json (log_evaluation)
        "eval/test/per_image",
        "eval/test/grid_heatmap",
        "eval/test/panels/best",
    ):
        assert key in record["history"], key
    (panel,) = record["values"]["val/panels"]
    assert panel["_type"] == "images/separated" and panel["width"] > 1000  # 5 tiles of 256 px
    assert {"enhancement", "data", "model", "optimizer"} <= record["config"]  # hyper-parameters
    assert record["metrics"]["val/grasp_acc"].summary.max  # the runs table shows the best epoch
    run = record["run"]
    assert run.run_group == "default" and run.display_name == "vergnet-rgbd-g1.5-bfe_True-s42"
    assert {"model:vergnet", "modality:rgbd", "gamma:1.5", "bfe:True"} <= set(run.tags)
    assert run.run_id == (out / "wandb_run_id.txt").read_text().strip()  # stored for a resume
    assert list(out.glob("panels/epoch_*.png"))  # and as PNGs
    assert list(out.glob("panels/epoch_*_steps.png"))


def test_optuna_two_trials(tmp_path, data_dir):
    cli.run(
        "train.py",
        *[
            "-m",
            "hparams_search=optuna",
            "hydra.sweeper.n_trials=2",
            "hydra.sweeper.sampler.n_startup_trials=2",
            *TINY,
            "trainer.max_epochs=1",
            f"paths.data_dir={data_dir}",
            f"paths.log_dir={tmp_path / 'logs'}",
            f"hydra.sweep.dir={tmp_path / 'optuna'}",
        ],
    )
    assert (tmp_path / "optuna" / "optimization_results.yaml").is_file()
