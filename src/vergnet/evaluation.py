"""Evaluation through Lightning: ``trainer.test`` plus ``EvaluationWriter``, in training and eval.py.

``EvaluationWriter`` is a Lightning callback active during ``trainer.test``. Each test batch's
ranked grasps (returned by ``GraspModule.test_step``) are matched against the ground truth per
image; at the end of the test epoch the per-image outcomes of every process are gathered (DDP
included: the result equals one process's), and rank 0 writes into the run directory:

- ``metrics.json`` (``vergnet.results.EvaluationResult``): accuracy with its number of images and
  Wilson 95 % interval, the whole IoU x angle grid, decoding, crop / resize rules, the data source
  and its counted problems, the effective low-light condition, how the checkpoint was selected,
  inference time (median and IQR over repeats, threads, load average: indicative on a busy
  machine);
- ``per_image.csv``: id, success, best IoU, angle error, score and the top grasp per image, so
  two runs can be compared on the same images with a paired test (``src/report.py compare=``);
- ``best.png`` / ``worst.png``: panels of the best and worst cases; ``iterations.png``: the
  enhanced image after each curve iteration (the paper's Fig. 4) for the best case.

Training runs it once on its best checkpoint (``test=true``); ``python src/eval.py`` runs it on any
checkpoint and any folder. The data and decoding settings start from the checkpoint's own and
only the command line changes them: ``eval.py ckpt_path=... lowlight.gamma=1.8`` scores the same
test split under a darker condition; choosing another data source (``data=jacquard
data.root=<folder>``) keeps the checkpoint's network input (modality, input size, eval crop mode)
and takes the data source and its crop window from the command line.
"""

from __future__ import annotations

import copy
import logging
import os
import time
from pathlib import Path

import hydra
import lightning as L
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from vergnet.checkpoint import read_checkpoint
from vergnet.grasp_maps import DecodeConfig
from vergnet.metrics import per_image_grid_success, per_image_match
from vergnet.module import GraspModule
from vergnet.panels import evaluation_panels
from vergnet.results import EvaluationResult, write_per_image
from vergnet.viz import save_png

log = logging.getLogger(__name__)

SPLITS = ("test", "val", "train", "all")
# Data keys that say WHERE the images are; with another data source they come from the command
# line together, with the crop window, while the network input stays the checkpoint's.
SOURCE_KEYS = (
    "format",
    "root",
    "synthetic",
    "test_root",
    "test_format",
    "split",
    "depth_source",
    "id_map",
    "limit",
    "crop_size",
)


# --------------------------------------------------------------------------------------------
# Timing


def time_inference(
    module: GraspModule, input_size: int, channels: int, warmup: int = 5, repeats: int = 20
) -> dict:
    """Batch-1 latency of grasp path + decoding: median and IQR in ms over ``repeats`` calls.

    The median of many short calls is robust to a few interruptions by other processes; the load
    average at the start is recorded, since on a busy CPU all figures are indicative only.
    """
    device = module.device
    x = torch.randn(1, channels, input_size, input_size, device=device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    times = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    was_training = module.training
    module.eval()
    with torch.inference_mode():
        for i in range(warmup + max(1, repeats)):
            sync()
            start = time.perf_counter()
            module.decode(module(x), (input_size, input_size))
            sync()
            if i >= warmup:
                times.append((time.perf_counter() - start) * 1000)
    module.train(was_training)
    q1, median, q3 = np.percentile(times, [25, 50, 75])
    return {
        "median_ms": float(median),
        "iqr_ms": float(q3 - q1),
        "repeats": len(times),
        "threads": torch.get_num_threads(),
        "load_average_1min": float(load),
        "cpu_count": os.cpu_count(),
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
    }


# --------------------------------------------------------------------------------------------
# The writer


def _gather(items: list, trainer: L.Trainer) -> list:
    """Every process's list, concatenated on every process (one process: unchanged)."""
    if trainer.world_size <= 1 or not torch.distributed.is_initialized():
        return items
    everything: list = [None] * trainer.world_size
    torch.distributed.all_gather_object(everything, items)
    return [x for part in everything for x in part]


def _prune(entries: list[dict], n: int) -> list[dict]:
    """Keep only the n worst and n best entries by best IoU (bounded memory on large test sets)."""
    if len(entries) <= 2 * n:
        return entries
    entries.sort(key=lambda r: (r["best_iou"], r["id"]))
    return entries[:n] + entries[-n:]


class EvaluationWriter(L.Callback):
    """Write metrics.json, per_image.csv and panels for ``trainer.test`` (module docstring).

    Args:
        out_dir: the run directory. split: which split the test loop scores (recorded).
        datamodule: the GraspDataModule served (for its description and low-light condition).
        num_panels: rows of best.png / worst.png (0: none). timing: (warm-up, repeats).
        selection: how the checkpoint was chosen ("val", "test", "last", "init", "unknown").
        extra: more fields of ``EvaluationResult`` (experiment, tags, seed, overrides, ...).
    """

    def __init__(
        self,
        out_dir: str | Path,
        split: str = "test",
        datamodule=None,
        num_panels: int = 4,
        timing: tuple[int, int] = (5, 20),
        selection: str = "unknown",
        extra: dict | None = None,
    ):
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        self.out_dir = Path(out_dir)
        self.split = split
        self.datamodule = datamodule
        self.num_panels = int(num_panels)
        self.timing = timing
        self.selection = selection
        self.extra = dict(extra or {})
        self.result: EvaluationResult | None = None
        self._rows: list[dict] = []
        self._grid: list[list] = []
        self._panels: list[dict] = []

    def on_test_start(self, trainer, pl_module) -> None:
        self._rows, self._grid, self._panels = [], [], []

    def on_test_batch_end(self, trainer, module, outputs, batch, batch_idx, dataloader_idx=0):
        preds = [p.detach().cpu() for p in outputs["preds"]]
        scores = [s.detach().cpu() for s in outputs["scores"]]
        targets = [g.detach().cpu() for g in batch["grasps"]]
        m = module.hparams.metric
        top_k = int(m["top_k"])
        details = per_image_match(preds, targets, m["iou_threshold"], m["angle_threshold"], top_k)
        grid = per_image_grid_success(
            preds, targets, m["iou_thresholds"], m["angle_thresholds"], top_k
        )
        for i, d in enumerate(details):
            top = preds[i][0].tolist() if preds[i].shape[0] else [float("nan")] * 5
            self._rows.append(
                {
                    "id": batch["id"][i],
                    "success": int(d["success"]),
                    "best_iou": d["best_iou"],
                    "angle_error_deg": d["angle_error_deg"],
                    "score": float(scores[i][0]) if scores[i].numel() else float("nan"),
                    **dict(zip(("x", "y", "angle", "opening", "jaw"), top)),
                    "num_targets": int(targets[i].shape[0]),
                }
            )
            self._grid.append(grid[i].tolist())
            if self.num_panels > 0 and module.head.has_maps:
                entry = {
                    "id": batch["id"][i],
                    "best_iou": d["best_iou"],
                    "rgb_dark": batch["rgb_dark"][i].detach().cpu(),
                    "outputs": {
                        k: v[i : i + 1].detach().cpu() for k, v in outputs["outputs"].items()
                    },
                    "pred": preds[i],
                    "target": targets[i],
                }
                self._panels = _prune([*self._panels, entry], self.num_panels)

    def on_test_epoch_end(self, trainer, module) -> None:
        rows = _gather(self._rows, trainer)
        grids = _gather(self._grid, trainer)
        panels = _gather(self._panels, trainer)
        if not trainer.is_global_zero:
            return
        # One row per image: under DDP a sampler may have padded a shard with repeated images.
        unique: dict[str, tuple[dict, list]] = {}
        for row, grid in zip(rows, grids):
            unique.setdefault(row["id"], (row, grid))
        ids = sorted(unique)
        rows = [unique[i][0] for i in ids]
        grid = np.array([unique[i][1] for i in ids], dtype=bool).reshape(
            len(ids), len(module.hparams.metric["iou_thresholds"]), -1
        )
        self.result = self._result(module, rows, grid)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.result.write(self.out_dir)
        if rows:
            write_per_image(self.out_dir, rows)
        pictures = self._write_panels(module, panels)
        self._log_to_wandb(trainer, rows, pictures)
        r = self.result
        lo, hi = r.accuracy_ci95
        log.info(
            f"grasp accuracy {100 * r.grasp_accuracy:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] "
            f"(n={r.num_images} {self.split} images, {r.crop_mode} crop, checkpoint selected on "
            f"{r.checkpoint_selection}); {r.inference_ms_per_image:.1f} ms/image on "
            f"{r.inference_device}: {self.out_dir / 'metrics.json'}"
        )
        for warning in r.warnings:
            log.warning(warning)

    # --- pieces ---------------------------------------------------------------------------------

    def _result(self, module: GraspModule, rows: list[dict], grid: np.ndarray) -> EvaluationResult:
        m = module.hparams.metric
        dm = self.datamodule
        h = dm.hparams if dm is not None else {}
        channels = dm.in_channels if dm is not None else int(module.net.in_channels)
        timing = time_inference(module, int(h.get("input_size", 224)), channels, *self.timing)
        accuracy = grid.mean(axis=0).tolist() if len(rows) else np.zeros(grid.shape[1:]).tolist()
        flat = {
            f"iou{iou:g}_ang{ang:g}": accuracy[i][j]
            for i, iou in enumerate(m["iou_thresholds"])
            for j, ang in enumerate(m["angle_thresholds"])
        }
        warnings = list(self.extra.pop("warnings", []))
        if self.selection == "test":
            warnings.append(
                "the checkpoint was selected on the test split (val_fraction=0): this accuracy "
                "is optimistic"
            )
        describe = dm.describe() if dm is not None and hasattr(dm, "describe") else {}
        lowlight = getattr(dm, "effective_lowlight", None) or describe.get("lowlight", {})
        return EvaluationResult.from_counts(
            sum(r["success"] for r in rows),
            len(rows),
            model=module.hparams.model_name,
            split=self.split,
            iou_threshold=m["iou_threshold"],
            angle_threshold=m["angle_threshold"],
            top_k=int(m["top_k"]),
            grid={
                "iou_thresholds": list(m["iou_thresholds"]),
                "angle_thresholds": list(m["angle_thresholds"]),
                "accuracy": accuracy,
                "flat": flat,
            },
            decode=module.decode_cfg.to_dict(),
            crop_mode=str(h.get("eval_crop", "")),
            modality=str(h.get("modality", "")),
            lowlight=dict(lowlight),
            enhancement_trained=bool(module.use_enhancement),
            training={
                "loss": module.loss_cfg.to_dict(),
                "exposure_level": module.exposure_level,
            },
            data=describe,
            num_parameters=module.num_parameters,
            inference_ms_per_image=timing["median_ms"],
            inference_timing=timing,
            inference_device=timing["device"],
            checkpoint_selection=self.selection,
            warnings=warnings,
            **self.extra,
        )

    def _write_panels(self, module: GraspModule, panels: list[dict]) -> dict:
        """best.png / worst.png (Fig. 7/8 rows) and iterations.png (Fig. 4, VERGNet + B_FE)."""
        pictures = evaluation_panels(
            panels,
            module.decode_cfg.opening_scale,
            self.num_panels,
            getattr(module.net, "curve_iterations", None),
        )
        for name in ("best", "worst", "iterations"):
            if pictures.get(name) is not None:
                save_png(self.out_dir / f"{name}.png", pictures[name])
        return pictures

    def _log_to_wandb(self, trainer: L.Trainer, rows: list[dict], pictures: dict) -> None:
        from lightning.pytorch.loggers import WandbLogger

        loggers = [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]
        if not loggers:
            return
        try:
            from vergnet.wandb_logging import log_evaluation
        except ImportError:  # the wandb helpers are optional
            return
        for logger in loggers:
            log_evaluation(logger, self.result, rows, pictures, self.split)


# --------------------------------------------------------------------------------------------
# Settings from the checkpoint, changed only by the command line


def _merge_overrides(node: str, composed: dict, stored: dict, overrides: list[str]) -> dict:
    """``stored`` with only the command line's ``<node>.a.b=...`` leaves taken from ``composed``."""
    base = copy.deepcopy({k: v for k, v in dict(stored).items() if k in composed})
    for k in composed:
        base.setdefault(k, copy.deepcopy(composed[k]))  # keys newer than the checkpoint
    for item in overrides:
        key = item.split("=", 1)[0].lstrip("+~")
        if not key.startswith(node + "."):
            continue
        *parents, leaf = key.split(".")[1:]
        src, dst = composed, base
        for name in parents:
            src = src[name]
            if not isinstance(dst.get(name), dict):  # e.g. synthetic: null in the checkpoint
                dst[name] = copy.deepcopy(src)
            dst = dst[name]
        dst[leaf] = copy.deepcopy(src[leaf])
    return base


def _override_keys(overrides: list[str]) -> list[str]:
    return [o.split("=", 1)[0].lstrip("+~") for o in overrides]


def data_config(cfg: DictConfig, ckpt_data: dict | None, overrides: list[str]) -> dict:
    """The DataModule settings for evaluating a checkpoint (see the module docstring)."""
    composed = OmegaConf.to_container(cfg.data, resolve=True)
    composed.pop("_target_", None)
    if not cfg.get("data_from_checkpoint", True) or not ckpt_data:
        return composed
    keys = _override_keys(overrides)
    stored = dict(ckpt_data)
    new_source = "data" in keys or any(
        k.startswith(f"data.{s}") for k in keys for s in ("root", "format", "synthetic", "test_")
    )
    if new_source:
        for k in SOURCE_KEYS:
            if k in composed:
                stored[k] = copy.deepcopy(composed[k])
    if "lowlight" in keys:  # lowlight=<preset>: the preset as composed
        stored["lowlight"] = copy.deepcopy(composed["lowlight"])
    if "modality" in keys:
        stored["modality"] = composed["modality"]
    # lowlight.<key>=...: one value of the checkpoint's condition changes (the data reads lowlight)
    leaves = [
        f"data.{o.lstrip('+~')}" if o.lstrip("+~").startswith("lowlight.") else o for o in overrides
    ]
    return _merge_overrides("data", composed, stored, leaves)


def decode_config(cfg: DictConfig, stored: dict, overrides: list[str]) -> DecodeConfig:
    """The checkpoint's decoding settings with only the command line's decode overrides applied."""
    composed = OmegaConf.to_container(cfg.decode, resolve=True)
    if "decode" in _override_keys(overrides):  # decode=<preset>: the preset as composed
        return DecodeConfig(**composed)
    return DecodeConfig(**_merge_overrides("decode", composed, {**composed, **stored}, overrides))


def selection_of(ckpt_path: str | Path, data: dict | None) -> str:
    """How a checkpoint was chosen: "last" / "init" files, else "test" when validation ran on the
    test split (val_fraction 0 and no explicit validation ids), else "val"."""
    name = Path(str(ckpt_path)).name
    if name.startswith("last"):
        return "last"
    split = dict((data or {}).get("split") or {})
    if float(split.get("val_fraction", 0.1)) == 0.0 and not split.get("val_ids"):
        return "test"
    return "val" if data else "unknown"


def evaluate(cfg: DictConfig, overrides: list[str] | None = None) -> dict:
    """``python src/eval.py``: evaluate ``cfg.ckpt_path``; returns the metrics.json content."""
    from vergnet.data.datamodule import GraspDataModule

    overrides = list(overrides or [])
    if not cfg.get("ckpt_path"):
        raise ValueError(
            "ckpt_path is missing: python src/eval.py ckpt_path=<run>/checkpoints/<best>.ckpt"
        )
    split = cfg.get("split", "test")
    if split not in SPLITS:
        raise ValueError(f"split={split!r}: must be one of {', '.join(SPLITS)}")
    raw = read_checkpoint(cfg.ckpt_path)
    ckpt_data = raw.get("datamodule_hyper_parameters")
    decode = decode_config(cfg, raw["hyper_parameters"].get("decode") or {}, overrides)
    metric = OmegaConf.to_container(cfg.metric, resolve=True)
    module = GraspModule.from_checkpoint(cfg.ckpt_path, decode=decode.to_dict(), metric=metric)
    datamodule = GraspDataModule(**data_config(cfg, ckpt_data, overrides))
    writer = EvaluationWriter(
        cfg.paths.output_dir,
        split=split,
        datamodule=datamodule,
        num_panels=cfg.get("num_panels", 4) if cfg.get("save_panels", True) else 0,
        timing=(cfg.get("timing_warmup", 5), cfg.get("timing_repeats", 20)),
        selection=selection_of(cfg.ckpt_path, ckpt_data),
        extra={
            "checkpoint": str(cfg.ckpt_path),
            "experiment": cfg.get("experiment_name"),
            "tags": list(cfg.get("tags") or []),
            "seed": raw["hyper_parameters"].get("seed"),
            "overrides": overrides,
        },
    )
    loggers = [
        hydra.utils.instantiate(node)
        for node in (cfg.get("logger") or {}).values()
        if node and "_target_" in node
    ]
    trainer: L.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=[writer], logger=loggers or False
    )
    test_model(trainer, module, datamodule, split)
    if writer.result is None:
        raise RuntimeError("evaluation produced no result (no test batch ran?)")
    _finish_wandb(loggers)
    return writer.result.to_dict()


def test_model(trainer: L.Trainer, module: GraspModule, datamodule, split: str, ckpt_path=None):
    """``trainer.test`` on ``split`` of ``datamodule`` (its rank-sharded evaluation loader)."""
    datamodule.test_split = split
    return trainer.test(module, datamodule=datamodule, ckpt_path=ckpt_path)


def _finish_wandb(loggers: list) -> None:
    from lightning.pytorch.loggers import WandbLogger

    if any(isinstance(lg, WandbLogger) for lg in loggers):
        import wandb

        wandb.finish()


__all__ = [
    "EvaluationWriter",
    "SPLITS",
    "data_config",
    "decode_config",
    "evaluate",
    "selection_of",
    "test_model",
    "time_inference",
]
