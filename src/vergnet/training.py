"""``train(cfg)``: everything ``python src/train.py`` does, as a function (lightning-hydra-template).

Seed, instantiate data, model, callbacks, loggers and trainer from the composed config; fit; test
the best checkpoint; return the logged metrics so sweepers can read ``optimized_metric``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import hydra
import lightning as L
import torch
from lightning.pytorch.utilities import rank_zero_info, rank_zero_only
from omegaconf import DictConfig, OmegaConf

from vergnet.evaluation import evaluate_module
from vergnet.module import GraspModule

log = logging.getLogger(__name__)


def instantiate_group(cfg: DictConfig | None) -> list:
    """Instantiate every ``_target_`` node of a config group (callbacks, loggers)."""
    if not cfg:
        return []
    return [hydra.utils.instantiate(node) for node in cfg.values() if node and "_target_" in node]


def build_module(cfg: DictConfig) -> GraspModule:
    """The LightningModule the config describes (optionally warm-started from ``init_from``)."""
    module = GraspModule(
        net=cfg.model.net,
        model_name=cfg.model.name,
        enhancement=cfg.enhancement,
        loss=cfg.loss,
        optimizer=cfg.optimizer,
        scheduler=cfg.get("scheduler"),
        decode=cfg.decode,
        metric=cfg.metric,
        seed=cfg.get("seed") or 0,
    )
    if cfg.get("require_init") and not cfg.get("init_from"):
        raise ValueError(
            f"init_from is missing: experiment={cfg.get('experiment_name')} starts from trained "
            "weights, pass init_from=<run>/checkpoints/<best>.ckpt"
        )
    if cfg.get("init_from"):
        state = torch.load(cfg.init_from, map_location="cpu", weights_only=False)["state_dict"]
        missing, unexpected = module.load_state_dict(state, strict=False)
        rank_zero_info(
            f"initialised from {cfg.init_from} ({len(missing)} missing, {len(unexpected)} unexpected keys)"
        )
    return module


@rank_zero_only
def _log_hyperparameters(loggers: list, cfg: DictConfig, datamodule, module: GraspModule) -> None:
    params = {
        k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
        for k, v in cfg.items()
        if k != "hydra"
    }
    params["data_summary"] = datamodule.summary.as_dict()
    params["num_parameters"] = module.num_parameters
    for logger in loggers:
        logger.log_hyperparams(params)


def _to_float(metrics: dict) -> dict[str, float]:
    return {k: float(v) for k, v in metrics.items()}


def train(cfg: DictConfig) -> dict[str, float]:
    """Fit (and test) one configuration; returns every metric logged, as floats."""
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    start = time.perf_counter()

    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")  # plain dicts: safe checkpoints
    module = build_module(cfg)
    callbacks = instantiate_group(cfg.get("callbacks"))
    loggers = instantiate_group(cfg.get("logger"))
    trainer: L.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False
    )

    datamodule.prepare_data()
    datamodule.setup("fit")
    if loggers:
        _log_hyperparameters(loggers, cfg, datamodule, module)
    rank_zero_info(f"model {cfg.model.name}: {module.num_parameters:,} parameters")

    metrics: dict[str, float] = {}
    if cfg.get("train"):
        trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
        metrics.update(_to_float(trainer.callback_metrics))

    best = ""
    if cfg.get("test"):
        ckpt = trainer.checkpoint_callback.best_model_path if trainer.checkpoint_callback else ""
        best = ckpt or ""
        if not best:
            rank_zero_info(
                "no best checkpoint (fast_dev_run or no checkpoint callback): testing current weights"
            )
        trainer.test(module, datamodule=datamodule, ckpt_path=best or None)
        metrics.update(_to_float(trainer.callback_metrics))

    if cfg.get("test") and cfg.get("evaluate", True) and trainer.is_global_zero:
        _evaluate_best(cfg, module, datamodule, best, metrics, time.perf_counter() - start)
    metrics["time/total_s"] = time.perf_counter() - start
    _write_summary(cfg, trainer, metrics, best)
    _finish_wandb(loggers)
    return metrics


def _finish_wandb(loggers: list) -> None:
    """Close the wandb run: a Hydra multirun runs its jobs in one process, one wandb run each."""
    from lightning.pytorch.loggers import WandbLogger

    if any(isinstance(lg, WandbLogger) for lg in loggers):
        import wandb

        wandb.finish()


def _evaluate_best(
    cfg: DictConfig, module: GraspModule, datamodule, best: str, metrics: dict, elapsed: float
) -> None:
    """metrics.json / per_image.csv / panels for the tested checkpoint, for report.py."""
    if best:
        module = GraspModule.from_checkpoint(best).to(module.device)
    evaluate_module(
        module,
        datamodule,
        cfg.paths.output_dir,
        OmegaConf.to_container(cfg.metric, resolve=True),
        split=cfg.get("eval_split", "test"),
        extra={
            "checkpoint": best,
            "experiment": cfg.get("experiment_name"),
            "tags": list(cfg.get("tags") or []),
            "train_time_s": elapsed,
            "val_grasp_accuracy": metrics.get("val/grasp_acc"),
        },
    )


@rank_zero_only
def _write_summary(cfg: DictConfig, trainer: L.Trainer, metrics: dict, best: str) -> None:
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    last = (
        Path(trainer.checkpoint_callback.last_model_path) if trainer.checkpoint_callback else None
    )
    summary = {
        "metrics": metrics,
        "best_checkpoint": best,
        "last_checkpoint": str(last) if last else "",
        "output_dir": str(out),
    }
    (out / "train_summary.json").write_text(json.dumps(summary, indent=2))
    rank_zero_info(
        f"output: {out}\n  best checkpoint: {best or '-'}\n"
        f"  metrics: {out / 'metrics.json'} (per image: per_image.csv; panels: best.png, worst.png)\n"
        f"  {cfg.optimized_metric} = {metrics.get(cfg.optimized_metric, float('nan')):.4f}"
        f"  test/grasp_acc = {metrics.get('test/grasp_acc', float('nan')):.4f}"
        f"  ({metrics['time/total_s']:.0f} s)"
    )
