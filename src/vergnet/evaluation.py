"""``evaluate(cfg)``: score a checkpoint on the test split and write what a paper table needs.

Writes into the run's output directory:

- ``metrics.json``: grasp accuracy at the configured thresholds, the whole IoU x angle grid, the
  decoding parameters, crop mode, data and low-light parameters, model name, parameter count, and
  inference milliseconds per image (grasp path + decoding, batch 1, measured after warm-up);
- ``per_image.csv``: id, success, best IoU, angle error and the top predicted grasp per image;
- ``best.png`` / ``worst.png``: panels of the best and worst cases (darkened input with predicted
  and ground-truth rectangles, enhanced image when the model has the branch, Q / angle / opening).

The data and decoding configurations start from the checkpoint's own (Lightning stores the
DataModule's hyper-parameters in it, the module its decode settings) and only the keys given on the
command line change them, so ``python src/eval.py ckpt_path=... data.lowlight.gamma=1.8`` evaluates
the same test split under a darker condition and nothing else. The metric thresholds (``metric=``)
always come from the command line / eval.yaml: the paper's 0.25 / 30 degrees by default.
"""

from __future__ import annotations

import copy
import csv
import json
import logging
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from vergnet.checkpoint import read_checkpoint, resolve_device
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.dataset import collate_grasp_batch
from vergnet.grasp_maps import DecodeConfig
from vergnet.heads import decode_with, has_enhancement
from vergnet.metrics import GraspAccuracy, GraspAccuracyGrid, per_image_match
from vergnet.module import GraspModule
from vergnet.viz import image_grid, output_panel, save_png

log = logging.getLogger(__name__)


def _merge_overrides(
    node: str, composed: dict, stored: dict, overrides: list[str], groups=()
) -> dict:
    """``stored`` (from the checkpoint) with only the command line's changes to ``node`` applied.

    ``<node>.a.b=...`` changes that one value; a group choice in ``groups`` (``lowlight=g1.8``)
    replaces its whole sub-node; choosing ``<node>=<option>`` itself takes ``composed`` as is.
    """
    base = copy.deepcopy({k: v for k, v in dict(stored).items() if k in composed})
    for item in overrides:
        key = item.split("=", 1)[0].lstrip("+~")
        if key == node:
            return composed
        if key in groups:
            base[key] = copy.deepcopy(composed[key])
        elif key.startswith(node + "."):
            *parents, leaf = key.split(".")[1:]
            src, dst = composed, base
            for name in parents:
                src = src[name]
                if not isinstance(dst.get(name), dict):  # e.g. synthetic: null in the checkpoint
                    dst[name] = copy.deepcopy(src)
                dst = dst[name]
            dst[leaf] = copy.deepcopy(src[leaf])
    return base


def data_config(cfg: DictConfig, ckpt_data: dict | None, overrides: list[str]) -> dict:
    """The checkpoint's data config with only the command line's data overrides applied."""
    composed = OmegaConf.to_container(cfg.data, resolve=True)
    composed.pop("_target_", None)
    if not cfg.get("data_from_checkpoint", True) or not ckpt_data:
        return composed
    # lowlight.* is the one address of the low-light node; the data config reads it.
    overrides = [
        f"data.{o.lstrip('+~')}" if o.lstrip("+~").startswith("lowlight.") else o for o in overrides
    ]
    return _merge_overrides("data", composed, ckpt_data, overrides, groups=("lowlight", "modality"))


def decode_config(cfg: DictConfig, stored: dict, overrides: list[str]) -> DecodeConfig:
    """The checkpoint's decoding settings with only the command line's decode overrides applied."""
    composed = OmegaConf.to_container(cfg.decode, resolve=True)
    return DecodeConfig(**_merge_overrides("decode", composed, {**composed, **stored}, overrides))


def _timed_inference(module: GraspModule, x: torch.Tensor, warmup: int, repeats: int) -> float:
    """Median milliseconds per image of grasp path + decoding for one input batch."""
    times = []
    size = tuple(x.shape[-2:])
    sync = torch.cuda.synchronize if x.is_cuda else (lambda: None)
    with torch.inference_mode():
        for i in range(warmup + repeats):
            sync()
            start = time.perf_counter()
            module.decode(module(x), size)
            sync()
            if i >= warmup:
                times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1000 / x.shape[0]


def _panels(records: list[dict], opening_scale: float, path: Path, title: str) -> None:
    rows = [
        output_panel(
            r["rgb_dark"],
            r["outputs"],
            0,
            r["pred"],
            r["target"],
            opening_scale,
            title=f"{r['id']} iou={r['best_iou']:.2f}",
        )
        for r in records
    ]
    if rows:
        save_png(path, image_grid(rows, ncols=1))
        log.info(f"{title}: {path}")


def _prune(entries: list[dict], n: int) -> list[dict]:
    """Keep only the n worst and n best entries by best IoU (bounded memory on large test sets)."""
    if len(entries) <= 2 * n:
        return entries
    entries.sort(key=lambda r: r["best_iou"])
    return entries[:n] + entries[-n:]


def evaluate_module(
    module: GraspModule,
    datamodule: GraspDataModule,
    out_dir: str | Path,
    metric: dict,
    split: str = "test",
    batch_size: int = 8,
    num_panels: int = 4,
    timing: tuple[int, int] = (5, 20),
    extra: dict | None = None,
) -> dict:
    """Score ``module`` on one split of ``datamodule``; write metrics.json, per_image.csv, panels."""
    device = module.device
    top_k = int(metric.get("top_k", 1))
    decode_cfg = decode_with(module.decode_cfg, top_k)
    datamodule.prepare_data()
    datamodule.setup("test")
    loader = torch.utils.data.DataLoader(
        datamodule.dataset(split),
        batch_size=batch_size,
        shuffle=False,
        num_workers=datamodule.hparams.num_workers,
        collate_fn=collate_grasp_batch,
    )
    acc = GraspAccuracy(metric["iou_threshold"], metric["angle_threshold"], top_k)
    grid = GraspAccuracyGrid(
        tuple(metric["iou_thresholds"]), tuple(metric["angle_thresholds"]), top_k
    )
    # The enhancement head runs only for the pictures; grasps never depend on it.
    with_enhanced = has_enhancement(module.net) and num_panels > 0
    rows, kept = [], []
    module.eval()
    with torch.inference_mode():
        for batch in tqdm(loader, desc=f"evaluating {split}"):
            x = batch["x"].to(device)
            outputs = module(x, rgb_dark=batch["rgb_dark"].to(device) if with_enhanced else None)
            preds, scores = module.head.decode(outputs, tuple(x.shape[-2:]), decode_cfg)
            preds = [p.cpu() for p in preds]
            acc.update(preds, batch["grasps"])
            grid.update(preds, batch["grasps"])
            details = per_image_match(
                preds, batch["grasps"], metric["iou_threshold"], metric["angle_threshold"], top_k
            )
            for i, d in enumerate(details):
                top = preds[i][0].tolist() if preds[i].shape[0] else [float("nan")] * 5
                rows.append(
                    {
                        "id": batch["id"][i],
                        "success": int(d["success"]),
                        "best_iou": d["best_iou"],
                        "angle_error_deg": d["angle_error_deg"],
                        "score": float(scores[i][0]) if scores[i].numel() else float("nan"),
                        **dict(zip(("x", "y", "angle", "opening", "jaw"), top)),
                        "num_targets": int(batch["grasps"][i].shape[0]),
                    }
                )
                if not module.head.has_maps or num_panels <= 0:
                    continue
                entry = {
                    "id": batch["id"][i],
                    "best_iou": d["best_iou"],
                    "rgb_dark": batch["rgb_dark"][i],
                    "outputs": {k: v[i : i + 1].cpu() for k, v in outputs.items()},
                    "pred": preds[i],
                    "target": batch["grasps"][i],
                }
                kept = _prune([*kept, entry], num_panels)

    size = datamodule.hparams.input_size
    probe = torch.randn(1, datamodule.in_channels, size, size, device=device)
    ms = _timed_inference(module, probe, *timing)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    h = datamodule.hparams
    result = {
        "model": module.hparams.model_name,
        "num_parameters": module.num_parameters,
        "split": split,
        "num_images": len(rows),
        "grasp_accuracy": float(acc.compute()) if rows else 0.0,
        "iou_threshold": metric["iou_threshold"],
        "angle_threshold": metric["angle_threshold"],
        "top_k": top_k,
        "grid": {
            "iou_thresholds": list(grid.iou_thresholds),
            "angle_thresholds": list(grid.angle_thresholds),
            "accuracy": grid.compute().tolist(),
            "flat": grid.compute_dict(),
        },
        "decode": decode_cfg.to_dict(),
        "crop_mode": h.eval_crop,
        "modality": h.modality,
        "lowlight": datamodule.lowlight.to_dict(),
        "enhancement_trained": bool(module.use_enhancement),
        "data": datamodule.describe(),
        "inference_ms_per_image": ms,
        "inference_device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        **(extra or {}),
    }
    (out / "metrics.json").write_text(json.dumps(result, indent=2))
    if rows:
        with open(out / "per_image.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    if kept:
        kept.sort(key=lambda r: r["best_iou"])
        scale = module.decode_cfg.opening_scale
        _panels(kept[:num_panels], scale, out / "worst.png", "worst cases")
        _panels(kept[::-1][:num_panels], scale, out / "best.png", "best cases")
    log.info(
        f"grasp accuracy {result['grasp_accuracy']:.4f} on {len(rows)} {split} images "
        f"({result['crop_mode']} crop), {ms:.1f} ms/image on {result['inference_device']}: "
        f"{out / 'metrics.json'}"
    )
    return result


def evaluate(cfg: DictConfig, overrides: list[str] | None = None) -> dict:
    """``python src/eval.py``: evaluate ``cfg.ckpt_path``; returns the metrics.json content."""
    if not cfg.get("ckpt_path"):
        raise ValueError(
            "ckpt_path is missing: python src/eval.py ckpt_path=<run>/checkpoints/<best>.ckpt"
        )
    raw = read_checkpoint(cfg.ckpt_path)
    ckpt_data = raw.get("datamodule_hyper_parameters")
    # Decoding follows the checkpoint unless overridden; the metric thresholds come from this config.
    decode = decode_config(cfg, raw["hyper_parameters"].get("decode") or {}, overrides or [])
    module = GraspModule.from_checkpoint(cfg.ckpt_path, decode=decode.to_dict())
    module.eval().to(resolve_device(cfg.get("device", "auto")))
    datamodule = GraspDataModule(**data_config(cfg, ckpt_data, overrides or []))
    return evaluate_module(
        module,
        datamodule,
        cfg.paths.output_dir,
        OmegaConf.to_container(cfg.metric, resolve=True),
        split=cfg.get("split", "test"),
        batch_size=cfg.get("batch_size", 8),
        num_panels=cfg.get("num_panels", 4) if cfg.get("save_panels", True) else 0,
        timing=(cfg.get("timing_warmup", 5), cfg.get("timing_repeats", 20)),
        extra={
            "checkpoint": str(cfg.ckpt_path),
            "experiment": cfg.get("experiment_name"),
            "tags": list(cfg.get("tags") or []),
        },
    )
