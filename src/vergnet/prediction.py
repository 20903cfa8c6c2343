"""The predict job (``src/predict.py``): image files in, ``<id>.json`` + ``<id>.png`` out.

Single frames (``rgb=... depth=...``) or a folder of Cornell / Jacquard files (``input_dir=...``,
read with the dataset readers exactly as evaluation reads them) go through ``GraspDetector``
(``backend=torch`` with the checkpoint, or ``backend=onnx`` with its export; ``num_threads``);
each image gets its grasps as JSON and an overlay (rectangles over the RGB beside the Q map).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np

from vergnet.inference import Detections, GraspDetector
from vergnet.inference.frames import invert_affine

log = logging.getLogger(__name__)


def read_depth_file(path: str | Path, depth_unit: str = "m") -> tuple[np.ndarray, str]:
    """A depth file -> (array, its unit). ``.tiff`` / ``.tif``: float metres (``read_depth``) or,
    with ``depth_unit`` "mm" / "auto", the values as stored; ``.npy``: as stored, in
    ``depth_unit``; ``.png``: 16-bit millimetres (the unit is always "mm")."""
    from vergnet.data.depth import read_depth, read_tiff
    from vergnet.data.sample import DataError

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"depth={path}: no such file")
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        if depth_unit == "m":
            return read_depth(path), "m"
        return read_tiff(path), depth_unit
    if suffix == ".npy":
        return np.load(path, allow_pickle=False), depth_unit
    if suffix == ".png":
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DataError(path, "cannot decode PNG")
        if image.ndim != 2 or image.dtype != np.uint16:
            raise DataError(
                path,
                f"depth PNG must be single-channel 16-bit millimetres, got {image.dtype} "
                f"shape {image.shape}",
            )
        if depth_unit not in ("mm", "auto"):
            log.info(f"{path.name}: 16-bit PNG depth is read as millimetres")
        return image, "mm"
    raise ValueError(f"depth={path}: unsupported depth file type {suffix!r} (tiff, npy or png)")


def overlay(rgb: np.ndarray, det: Detections, labels=None) -> np.ndarray:
    """The PNG of one prediction -> uint8 RGB: the frame with the crop window (white), ground truth
    when given and the predicted grasps (the project's colours, ``vergnet.viz``: ground truth
    green with yellow jaws, predictions magenta on top, the best one thicker), next to the quality
    map warped onto the frame, and the enhanced image when there is one."""
    from vergnet.viz import PRED_COLOR, colorize, draw_grasps, draw_truth_and_prediction, image_grid

    s = det.input_size - 1
    window = np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]])
    inv = invert_affine(det.matrix)
    corners = window @ inv[:, :2].T + inv[:, 2]
    rows = det.as_array()

    def decorate(image):
        empty = np.zeros((0, 5))
        canvas = draw_truth_and_prediction(image, rows[1:], labels if labels is not None else empty)
        canvas = draw_grasps(canvas, rows[:1], PRED_COLOR, 3)
        cv2.polylines(canvas, [np.rint(corners).astype(np.int32)], True, (255, 255, 255), 1)
        return canvas

    panels, names = [decorate(rgb)], ["input + grasps"]
    if det.maps is not None:
        q = colorize(det.to_frame(np.clip(det.maps["quality"], 0.0, 1.0)), 0.0, 1.0, "viridis")
        panels.append(decorate(q))
        names.append("quality")
    if det.enhanced_frame is not None:
        panels.append(decorate(np.clip(det.enhanced_frame, 0.0, 1.0)))
        names.append("enhanced")
    return image_grid(panels, ncols=len(panels), labels=names)


def _inputs(cfg):
    """(a generator of frames {"id", "rgb", "depth", "unit", "mask", "labels", "files"}, count)."""
    from vergnet.data.datamodule import reader_for
    from vergnet.data.depth import read_rgb

    if cfg.get("input_dir"):
        root = Path(cfg.input_dir)
        if not root.is_dir():
            raise FileNotFoundError(f"input_dir={root}: not a directory")
        discover, load = reader_for(
            cfg.get("format", "cornell"), depth_source=cfg.get("depth_source", "perfect")
        )
        records = discover(root)
        if cfg.get("limit"):
            records = records[: int(cfg.limit)]
        if not records:
            raise ValueError(f"input_dir={root}: no {cfg.get('format', 'cornell')} images found")

        def frames():
            for record in records:  # the dataset readers: the same loading as evaluation
                sample = load(record)
                yield {
                    "id": record.id,
                    "rgb": sample.rgb,
                    "depth": sample.depth,
                    "unit": "m",
                    "mask": sample.mask,
                    "labels": sample.grasps if cfg.get("draw_labels", True) else None,
                    "files": {
                        "rgb": str(record.rgb_path),
                        "depth": str(record.depth_path) if record.depth_path else None,
                    },
                }

        return frames, len(records)
    if not cfg.get("rgb") and not cfg.get("depth"):
        raise ValueError(
            "give rgb=<file> depth=<file>, or input_dir=<folder> (format=cornell|jacquard)"
        )

    def single():
        rgb = read_rgb(cfg.rgb) if cfg.get("rgb") else None
        depth, unit = (None, "m")
        if cfg.get("depth"):
            depth, unit = read_depth_file(cfg.depth, cfg.get("depth_unit", "m"))
        name = Path(cfg.rgb or cfg.depth).stem
        yield {
            "id": name,
            "rgb": rgb,
            "depth": depth,
            "unit": unit,
            "mask": None,
            "labels": None,
            "files": {"rgb": cfg.get("rgb"), "depth": cfg.get("depth")},
        }

    return single, 1


def predict(cfg) -> dict:
    """The predict job (conf/predict.yaml): per image ``<id>.json`` and ``<id>.png`` in
    ``cfg.paths.output_dir``; returns the summary written to ``summary.json``."""
    from omegaconf import OmegaConf
    from tqdm.auto import tqdm

    from vergnet.viz import save_png

    if not cfg.get("ckpt_path"):
        raise ValueError(
            "ckpt_path is missing: python src/predict.py ckpt_path=<run>/checkpoints/last.ckpt"
        )
    decode = cfg.get("decode")
    decode = OmegaConf.to_container(decode, resolve=True) if decode is not None else None
    crop = cfg.get("crop")
    if crop is not None and not isinstance(crop, str):
        crop = tuple(crop)
    detector = GraspDetector.from_checkpoint(
        cfg.ckpt_path,
        cfg.get("device", "auto"),
        decode,
        crop,
        num_threads=cfg.get("num_threads"),
        backend=cfg.get("backend", "auto"),
    )
    frames, count = _inputs(cfg)
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    top_k = int(cfg.get("top_k", 1))
    enhanced = bool(cfg.get("return_enhanced", False))
    settings = {**detector.settings(), "top_k": top_k, "return_enhanced": enhanced}
    settings["decode"]["top_k"] = top_k  # this run's, not the checkpoint's
    rows, timings = [], []
    for frame in tqdm(frames(), total=count, desc="predicting", disable=count < 2):
        det = detector.detect(
            frame["rgb"],
            frame["depth"],
            top_k=top_k,
            depth_unit=frame["unit"],
            mask=frame["mask"],
            return_enhanced=enhanced,
            return_maps=True,
        )
        timings.append(detector.last_timing)
        record = {
            "id": frame["id"],
            "files": frame["files"],
            **det.to_dict(),
            "timing_ms": detector.last_timing,
            "settings": {**settings, "depth_unit": frame["unit"]},
        }
        (out / f"{frame['id']}.json").write_text(json.dumps(record, indent=2))
        rgb = (
            frame["rgb"]
            if frame["rgb"] is not None
            else frame["depth"] / max(frame["depth"].max(), 1e-6)
        )
        save_png(out / f"{frame['id']}.png", overlay(rgb, det, frame["labels"]))
        best = det.best
        rows.append(
            {"id": frame["id"], "num_grasps": len(det), "best": best.to_dict() if best else None}
        )
    summary = {
        "output_dir": str(out),
        "num_images": len(rows),
        "settings": settings,
        "mean_timing_ms": {
            k: float(np.mean([t[k] for t in timings]))
            for k in ("preprocess_ms", "network_ms", "decode_ms", "total_ms")
        }
        if timings
        else {},
        "images": rows,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    log.info(f"{len(rows)} image(s) -> {out}")
    return summary
