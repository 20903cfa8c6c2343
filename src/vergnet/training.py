"""``train(cfg)``: everything ``python src/train.py`` does, as a function (lightning-hydra-template).

Check the config, seed, instantiate data, model, callbacks, loggers and trainer; fit (resuming
from ``ckpt_path`` or fine-tuning from ``init_from``); then ``trainer.test`` of the best checkpoint
with the evaluation writer (metrics.json, per_image.csv, panels); return the logged metrics so
sweepers can read ``optimized_metric``. Data generation happens in ``prepare_data``, which
Lightning runs on one process only; every process of a DDP run takes the same path to the end.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import hydra
import lightning as L
from lightning.pytorch.utilities import rank_zero_info, rank_zero_only
from omegaconf import DictConfig, OmegaConf, open_dict

from vergnet.checkpoint import network_state, read_checkpoint, settings_difference, state_mismatch
from vergnet.configs import check_overrides
from vergnet.evaluation import EvaluationWriter, selection_of, test_model
from vergnet.io import atomic_write_text
from vergnet.module import GraspModule
from vergnet.runs import (
    LastCheckpoint,
    last_checkpoint_after_selection,
    model_checkpoint,
    route_lightning_logs,
)

log = logging.getLogger(__name__)

# Command-line keys that choose the network or its input: with init_from they must agree with the
# checkpoint (the checkpoint's values are taken otherwise).
MODEL_KEYS = ("model", "width", "modality", "data.modality", "data.input_size")


def command_line_overrides() -> list[str]:
    """The task overrides of the running Hydra job ([] outside Hydra, e.g. in tests)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    return list(HydraConfig.get().overrides.task)


def instantiate_group(cfg: DictConfig | None) -> list:
    """Instantiate every ``_target_`` node of a config group (callbacks, loggers)."""
    if not cfg:
        return []
    return [hydra.utils.instantiate(node) for node in cfg.values() if node and "_target_" in node]


# --------------------------------------------------------------------------------------------
# Starting from a checkpoint: fine-tuning (init_from) and resuming (ckpt_path)


def adopt_init_settings(cfg: DictConfig, overrides: list[str]) -> None:
    """``init_from``: take the network and its input settings from the checkpoint, in place.

    When the command line names one of them explicitly (``model=``, ``width=``, ``modality=``,
    ``data.input_size=``) with a value the checkpoint does not have, refuse in one line.
    """
    raw = read_checkpoint(cfg.init_from)
    hp, data = raw["hyper_parameters"], raw.get("datamodule_hyper_parameters") or {}
    ckpt = {"model.net": dict(hp["net"]), "model.name": hp.get("model_name")}
    ckpt.update({f"data.{k}": data[k] for k in ("modality", "input_size") if k in data})
    here = {
        "model.net": OmegaConf.to_container(cfg.model.net, resolve=True),
        "model.name": cfg.model.name,
        "data.modality": cfg.data.modality,
        "data.input_size": cfg.data.input_size,
    }
    keys = [o.split("=", 1)[0].lstrip("+~") for o in overrides]
    explicit = any(k == m or k.startswith(m + ".") for k in keys for m in MODEL_KEYS)
    differ = [k for k in ckpt if k in here and ckpt[k] != here[k]]
    if differ and explicit and cfg.get("init_strict", True):
        lines = []
        for k in differ:
            if k == "model.net":
                lines += settings_difference(ckpt[k], here[k])
            else:
                lines.append(f"{k}: {ckpt[k]!r} vs {here[k]!r}")
        raise ValueError(
            f"init_from={cfg.init_from}: the checkpoint's network differs from the one asked for "
            f"(checkpoint vs command line: {'; '.join(lines)}); drop those overrides to fine-tune "
            "the checkpoint's network, or pass init_strict=false for a partial load"
        )
    if differ and not explicit:
        with open_dict(cfg):
            cfg.model.net = ckpt["model.net"]
            cfg.model.name = ckpt["model.name"]
            for k in ("modality", "input_size"):
                if f"data.{k}" in ckpt:
                    cfg.data[k] = ckpt[f"data.{k}"]
        rank_zero_info(f"init_from: network and input settings from the checkpoint ({differ})")


def load_init_weights(module: GraspModule, path: str, strict: bool = True) -> int:
    """Copy ``path``'s network weights into ``module``; returns how many tensors were loaded.

    Strict: any missing, unexpected or mis-sized tensor is an error listing them. Not strict:
    the tensors whose name and shape match are loaded, and their number is reported.
    """
    raw = read_checkpoint(path)
    state = network_state(raw["state_dict"])
    problem = state_mismatch(module.net, state)
    if problem and strict:
        raise ValueError(
            f"init_from={path}: the weights do not fit the network: {problem} "
            "(init_strict=false loads the tensors that match)"
        )
    own = module.net.state_dict()
    usable = {k: v for k, v in state.items() if k in own and tuple(v.shape) == tuple(own[k].shape)}
    module.net.load_state_dict(usable, strict=False)
    rank_zero_info(
        f"init_from={path}: loaded {len(usable)} of {len(own)} tensors"
        + (f" (partial: {problem})" if problem else "")
    )
    return len(usable)


def check_resume(cfg: DictConfig) -> None:
    """``ckpt_path`` must be a checkpoint of the same network this config builds."""
    raw = read_checkpoint(cfg.ckpt_path)
    theirs = dict(raw["hyper_parameters"]["net"])
    ours = OmegaConf.to_container(cfg.model.net, resolve=True)
    diff = settings_difference(theirs, ours)
    if diff:
        raise ValueError(
            f"ckpt_path={cfg.ckpt_path}: cannot resume, the checkpoint's network differs from this "
            f"config's (checkpoint vs config: {'; '.join(diff)}); resume with the run's own "
            "settings, or use init_from to fine-tune from it"
        )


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
        load_init_weights(module, cfg.init_from, strict=bool(cfg.get("init_strict", True)))
    return module


def check_config(cfg: DictConfig, overrides: list[str]) -> None:
    """What must hold before anything is built; every message names the key."""
    check_overrides(cfg, overrides)
    if cfg.get("ckpt_path") and cfg.get("init_from"):
        raise ValueError(
            "ckpt_path (resume a run) and init_from (fine-tune from weights) exclude each other"
        )
    split = cfg.get("eval_split", "test")
    from vergnet.evaluation import SPLITS

    if split not in SPLITS:
        raise ValueError(f"eval_split={split!r}: must be one of {', '.join(SPLITS)}")
    # The optimiser's keys are checked now, not after the data is loaded.
    from vergnet.module import _partial

    _partial(OmegaConf.to_container(cfg.optimizer, resolve=True), "optimizer")
    if cfg.get("scheduler"):
        _partial(OmegaConf.to_container(cfg.scheduler, resolve=True), "scheduler")


# --------------------------------------------------------------------------------------------
# The run


class _RunInfo(L.Callback):
    """At fit start (data set up): log the hyper-parameters with the data summary."""

    def __init__(self, cfg: DictConfig):
        self.cfg = cfg

    @rank_zero_only
    def on_fit_start(self, trainer, module) -> None:
        params = {
            k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
            for k, v in self.cfg.items()
            if k != "hydra"
        }
        dm = trainer.datamodule
        params["data_summary"] = dm.summary.as_dict() if hasattr(dm, "summary") else {}
        params["num_parameters"] = module.num_parameters
        for logger in trainer.loggers:
            logger.log_hyperparams(params)
        rank_zero_info(f"model {self.cfg.model.name}: {module.num_parameters:,} parameters")


def _selection(datamodule, best: str) -> tuple[str, list[str]]:
    """("val" | "test" | "last", warnings) for the checkpoint the post-fit test scores."""
    warnings = []
    if not best:
        return "last", warnings
    if getattr(datamodule, "val_is_test", None) is not None:
        selection = "test" if datamodule.val_is_test else "val"
    else:
        selection = selection_of(best, dict(datamodule.hparams))
    splits = getattr(datamodule, "splits", {}) or {}
    n_val = getattr(datamodule, "num_val_images", None)
    if n_val is None:
        n_val = len(splits.get("val") or splits.get("test") or [])
    if 0 < n_val <= 2:
        warnings.append(
            f"the validation set has {n_val} image(s): the 'best' checkpoint is chosen by luck"
        )
    return selection, warnings


def train(cfg: DictConfig) -> dict[str, float]:
    """Fit (and test) one configuration; returns every metric logged, as floats."""
    overrides = command_line_overrides()
    check_config(cfg, overrides)
    route_lightning_logs()
    if cfg.get("init_from"):
        adopt_init_settings(cfg, overrides)
    if cfg.get("ckpt_path"):
        check_resume(cfg)
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    start = time.perf_counter()

    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")  # plain dicts: safe checkpoints
    module = build_module(cfg)
    callbacks = [*instantiate_group(cfg.get("callbacks")), _RunInfo(cfg)]
    callbacks = last_checkpoint_after_selection(callbacks)
    writer = None
    if cfg.get("test"):
        writer = EvaluationWriter(
            cfg.paths.output_dir,
            split=cfg.get("eval_split", "test"),
            datamodule=datamodule,
            num_panels=cfg.evaluation.num_panels,
            timing=(cfg.evaluation.timing_warmup, cfg.evaluation.timing_repeats),
            extra={
                "experiment": cfg.get("experiment_name"),
                "tags": list(cfg.get("tags") or []),
                "seed": cfg.get("seed"),
                "overrides": overrides,
            },
        )
        callbacks.append(writer)
    loggers = instantiate_group(cfg.get("logger"))
    trainer: L.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False
    )

    metrics: dict[str, float] = {}
    selector = model_checkpoint(trainer)
    if cfg.get("train"):
        trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
        metrics.update(_to_float(trainer.callback_metrics))
        if (  # resumed after its last epoch, fit validates nothing: report the best score so far
            cfg.optimized_metric not in metrics
            and selector is not None
            and getattr(selector, "monitor", None) == cfg.optimized_metric
            and selector.best_model_score is not None
        ):
            metrics[cfg.optimized_metric] = float(selector.best_model_score)

    best = (selector.best_model_path if selector else "") or ""
    if writer is not None:
        if not best:
            rank_zero_info(
                "no best checkpoint (fast_dev_run or no validation): testing the weights"
            )
        selection, warnings = _selection(datamodule, best)
        writer.selection = selection
        writer.extra.update(
            checkpoint=best,
            train_time_s=time.perf_counter() - start,
            val_grasp_accuracy=metrics.get("val/grasp_acc"),
            warnings=warnings,
        )
        test_model(trainer, module, datamodule, writer.split, ckpt_path=best or None)
        metrics.update(_to_float(trainer.callback_metrics))
    metrics["time/total_s"] = time.perf_counter() - start
    _write_summary(cfg, trainer, metrics, best)
    _finish_wandb(loggers)
    return metrics


def _to_float(metrics: dict) -> dict[str, float]:
    return {k: float(v) for k, v in metrics.items()}


def _finish_wandb(loggers: list) -> None:
    """Close the wandb run: a Hydra multirun runs its jobs in one process, one wandb run each."""
    from lightning.pytorch.loggers import WandbLogger

    if any(isinstance(lg, WandbLogger) for lg in loggers):
        import wandb

        wandb.finish()


def _symlink(link: Path, target: Path) -> None:
    """Point ``link`` at ``target`` (relative), replacing an older link atomically."""
    temp = link.with_name(f".{link.name}.tmp")
    temp.unlink(missing_ok=True)
    temp.symlink_to(os.path.relpath(target, link.parent))
    os.replace(temp, link)


def _stable_links(cfg: DictConfig, out: Path, best: str) -> None:
    """``checkpoints/best.ckpt`` -> the best checkpoint, and ``<log_dir>/<task>/latest`` -> this
    run (single runs only), so commands in the README have a path that does not change."""
    if best and Path(best).is_file():
        _symlink(Path(best).parent / "best.ckpt", Path(best))
    log_dir = Path(cfg.paths.log_dir) / str(cfg.task_name)
    if out.parent == log_dir / "runs":
        _symlink(log_dir / "latest", out)


@rank_zero_only
def _write_summary(cfg: DictConfig, trainer: L.Trainer, metrics: dict, best: str) -> None:
    out = Path(cfg.paths.output_dir)
    last = next((cb for cb in trainer.callbacks if isinstance(cb, LastCheckpoint)), None)
    summary = {
        "metrics": metrics,
        "best_checkpoint": best,
        "last_checkpoint": last.last_model_path if last else "",
        "output_dir": str(out),
        "world_size": trainer.world_size,
        "epochs": trainer.current_epoch,
        "global_step": trainer.global_step,
    }
    atomic_write_text(out / "train_summary.json", json.dumps(summary, indent=2))
    _stable_links(cfg, out, best)
    test_key = "test/grasp_acc"  # the test loop's key, whichever split it scored (eval_split)
    rank_zero_info(
        f"output: {out}\n  best checkpoint: {best or '-'}\n"
        f"  last checkpoint: {summary['last_checkpoint'] or '-'}\n"
        f"  metrics: {out / 'metrics.json'} (per image: per_image.csv; panels: best.png, worst.png)\n"
        f"  {cfg.optimized_metric} = {metrics.get(cfg.optimized_metric, float('nan')):.4f}"
        f"  {test_key} = {metrics.get(test_key, float('nan')):.4f}"
        f"  ({metrics['time/total_s']:.0f} s)"
    )
