"""Robot inference: camera frames in, ranked grasps in the camera's own pixels out.

``GraspDetector`` crops and normalises each frame exactly as evaluation does (``vergnet.inference.frames``,
bit for bit what ``vergnet.data.preprocess`` gives the test set: GUIDE §4, GR-ConvNet's camera
path differed from its training path), with the checkpoint's own modality, input size and crop
size; runs the network on a backend; decodes the maps; and maps the grasps back to the frame with
the inverse crop matrix::

    detector = GraspDetector.from_checkpoint("runs/.../checkpoints/last.ckpt")
    result = detector.detect(rgb, depth_mm, depth_unit="mm", top_k=3)
    best = result.best  # Grasp(x, y, angle, opening, jaw, quality), frame pixels

Backends: "torch" (the checkpoint, ``vergnet.inference.torch_backend``) or "onnx" (the file
``src/export.py`` writes and its sidecar, ``vergnet.inference.onnx_backend``: onnxruntime and numpy, the
process never imports torch). Both give the same grasps. ``num_threads`` sets the intra-op
threads explicitly (``vergnet.inference.threads``: 1 on machines with <= 2 cores, else min(4, cores // 2)):
PyTorch's default, one per core, collapses when other processes share the cores.

Inputs: RGB ``(H, W, 3)`` uint8 (0-255) or float in [0, 1]; depth ``(H, W)`` in metres
(``depth_unit="m"``, the default), centimetres or millimetres (``"cm"``, ``"mm"``, e.g. a
RealSense's uint16 frames), or ``"auto"``, which accepts only a median depth that is a 0.1-3 m
tabletop in exactly one unit (``vergnet.inference.frames``). Depth holes stored as 0 (or negative) are
inpainted as the dataset readers do; NaN / inf pixels are refused (mark them 0 if they are holes).

Frames: the crop window is ``crop_size`` frame pixels as in training (the whole shorter side when
the checkpoint has none); a frame side under half of it (or under 16 px), a crop centre outside
the frame, a depth with several channels are refused with a ValueError saying what to pass. Every
returned grasp centre lies inside the frame: where the crop window reaches past the frame edge,
peaks are picked only on the input pixels that lie in the frame. A camera with another resolution
or distance than the training data sees objects at another scale.

Crop centre: ``image_center`` or ``mask_center`` (the object-mask centroid when a mask is given,
else the pixels standing out of the table plane in depth). The default is the checkpoint's
``eval_crop`` when that is label-free, else ``image_center``: ``gt_center`` needs ground-truth
grasps, which a robot does not have. An explicit ``(x, y)`` centre in frame pixels is accepted
too. No low-light transform is applied: frames are used as the camera delivers them.

The enhancement head (VERGNet's B_FE) does not run unless ``return_enhanced=True`` (torch only):
grasps never depend on it (GUIDE §1). The ``src/predict.py`` job lives in ``vergnet.prediction``.
This module imports numpy and OpenCV only; a backend brings torch or onnxruntime.
"""

from __future__ import annotations

import logging
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from vergnet.decode_config import DecodeConfig
from vergnet.inference.detections import Detections, Grasp, transform_rows, warp_to_frame
from vergnet.inference.frames import (
    LABEL_FREE_CROPS,
    MODALITY_CHANNELS,
    check_center,
    check_depth,
    check_frame_size,
    check_mask,
    check_rgb,
    crop_matrix,
    describe,
    invert_affine,
    label_free_center,
    prepare,
    resolve_crop,
    split_batch,
    valid_pixels,
)

log = logging.getLogger(__name__)

BACKENDS = ("auto", "torch", "onnx")
__all__ = ["BACKENDS", "Detections", "Grasp", "GraspDetector", "check_depth", "check_rgb"]
__all__ += ["warp_to_frame"]


def _decode_config(base: DecodeConfig, decode) -> DecodeConfig:
    """``decode``: None (keep ``base``), a DecodeConfig, or a mapping of fields overriding ``base``
    (None values are ignored)."""
    if decode is None:
        return base
    if isinstance(decode, DecodeConfig):
        return decode
    values = {k: v for k, v in dict(decode).items() if v is not None}
    known = {f.name for f in fields(DecodeConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"decode: unknown key(s) {unknown}; DecodeConfig has {sorted(known)}")
    return DecodeConfig(**{**base.to_dict(), **values})


def _backend_name(path: Path, backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "onnx" if path.suffix == ".onnx" else "torch"
    if backend == "torch" and path.suffix == ".onnx":
        raise ValueError(f"{path}: an ONNX file needs backend='onnx' (or 'auto')")
    return backend


class GraspDetector:
    """Grasps for camera frames, preprocessed exactly as evaluation preprocesses the test set.

    Args:
        module: a ``GraspModule`` or a bare grasp network (``forward(x, rgb_dark=None) -> dict``)
            for the torch backend, or a backend object (``OnnxBackend``).
        modality: "rgbd" | "depth" | "rgb" (the network's input channels).
        input_size: network input side, px. crop_size: crop window side in frame px (None: the
            frame's shorter side).
        crop: default crop centre: "image_center", "mask_center" or (x, y) frame px.
        decode: decoding parameters: a DecodeConfig or a dict overriding the module's.
        device: where the network runs ("auto", "cpu", "cuda", ...); None keeps the module's.
        opening_scale: the training data's opening scale; must equal the decoder's.
        info: extra settings recorded by ``settings()`` (e.g. the checkpoint path).
        num_threads: intra-op threads (None: ``vergnet.inference.threads.default_threads()``).

    ``last_timing``: milliseconds of the last ``detect`` call: "preprocess_ms" (checks, crop,
    normalisation), "network_ms" (grasp path, plus the enhancement head when asked), "decode_ms"
    (peaks, map-back to the frame) and "total_ms", and the number of "frames".
    """

    def __init__(
        self,
        module,
        modality: str,
        input_size: int,
        crop_size: float | None = None,
        crop="image_center",
        decode: dict | DecodeConfig | None = None,
        device=None,
        opening_scale: float | None = None,
        info: dict | None = None,
        num_threads: int | None = None,
    ):
        if modality not in MODALITY_CHANNELS:
            raise ValueError(
                f"modality must be one of {sorted(MODALITY_CHANNELS)}, got {modality!r}"
            )
        if int(input_size) < 16 or int(input_size) % 4:
            raise ValueError(f"input_size must be a multiple of 4 and >= 16, got {input_size}")
        if crop_size is not None and not crop_size > 0:
            raise ValueError(f"crop_size must be > 0 or None, got {crop_size}")
        if getattr(module, "is_backend", False):
            self.backend = module
        else:
            from vergnet.inference.torch_backend import TorchBackend

            self.backend = TorchBackend(module, device, num_threads)
        self.modality = modality
        self.input_size = int(input_size)
        self.crop_size = crop_size
        self.decode_cfg = _decode_config(self.backend.decode_cfg or DecodeConfig(), decode)
        if opening_scale is not None and float(opening_scale) != self.decode_cfg.opening_scale:
            raise ValueError(
                f"decode.opening_scale={self.decode_cfg.opening_scale} differs from the training "
                f"data's opening_scale={opening_scale}: openings would come out scaled wrongly"
            )
        self.crop = resolve_crop("image_center" if crop is None else crop)  # check it now
        self.info = dict(info or {})
        self.last_timing: dict[str, float] = {}

    # --- what the backend holds ------------------------------------------------------------------

    @property
    def net(self):
        """The torch network (None on the ONNX backend)."""
        return self.backend.net

    @property
    def module(self):
        return getattr(self.backend, "module", None)

    @property
    def device(self):
        return self.backend.device

    @property
    def head(self) -> str:
        """ "maps" or "regression" (``vergnet.heads``)."""
        return self.backend.head

    @property
    def has_enhancement(self) -> bool:
        return self.backend.has_enhancement

    @property
    def num_threads(self) -> int:
        return self.backend.num_threads

    # --- construction from files -----------------------------------------------------------------

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device="auto",
        decode: dict | DecodeConfig | None = None,
        crop=None,
        num_threads: int | None = None,
        backend: str = "auto",
    ) -> GraspDetector:
        """A detector for a training checkpoint (torch backend) or its ONNX export.

        ``backend``: "torch" (the ``.ckpt``), "onnx" (the ``.onnx`` file, or the export beside the
        ``.ckpt``: ``<dir>/<stem>.onnx``, with its ``.onnx.json`` sidecar), or "auto" ("onnx"
        for a ``.onnx`` path, else "torch"). Modality, input and crop size come from the
        checkpoint's DataModule hyper-parameters (or the sidecar), the crop mode from its
        ``eval_crop`` when that is label-free (else ``image_center``), unless ``crop`` is given.
        """
        path = Path(path)
        if _backend_name(path, backend) == "onnx":
            from vergnet.inference.onnx_backend import OnnxBackend, onnx_file_for

            runner = OnnxBackend(onnx_file_for(path), device=device, num_threads=num_threads)
            s = runner.settings
            return cls(
                runner,
                modality=s["modality"],
                input_size=s["input_size"],
                crop_size=s["crop_size"],
                crop=s["crop"] if crop is None else crop,
                decode=_decode_config(runner.decode_cfg, decode),
                opening_scale=s["opening_scale"],
                info=runner.info,
            )
        from vergnet.checkpoint import load_checkpoint, resolve_device

        ckpt = load_checkpoint(path, resolve_device(str(device)))
        data = ckpt.data
        if not data:
            raise ValueError(
                f"{path}: the checkpoint holds no DataModule hyper-parameters (modality, input "
                "size, crop size); use GraspDetector(module, modality=..., input_size=...)"
            )
        eval_crop = data.get("eval_crop", "image_center")
        if crop is None:
            crop = eval_crop if eval_crop in LABEL_FREE_CROPS else "image_center"
            if eval_crop not in LABEL_FREE_CROPS:
                log.info(
                    f"checkpoint evaluated with eval_crop={eval_crop} (needs ground-truth grasps); "
                    "inference crops at the image centre instead"
                )
        return cls(
            ckpt.net,
            modality=data["modality"],
            input_size=data["input_size"],
            crop_size=data.get("crop_size"),
            crop=crop,
            decode=_decode_config(ckpt.decode_config(), decode),
            opening_scale=data.get("opening_scale"),
            info={"backend": "torch", "checkpoint": str(path), "model": ckpt.model_name,
                  "eval_crop": eval_crop},
            num_threads=num_threads,
        )  # fmt: skip

    # --- settings --------------------------------------------------------------------------------

    def settings(self) -> dict:
        """Everything that defines the outputs, JSON-ready (recorded with every prediction)."""
        crop = self.crop if isinstance(self.crop, str) else [float(c) for c in self.crop]
        return {
            "backend": self.backend.name,
            **self.info,
            "modality": self.modality,
            "input_size": self.input_size,
            "crop_size": self.crop_size,
            "crop": crop,
            "head": self.head,
            "decode": self.decode_cfg.to_dict(),
            "device": str(self.device),
            "num_threads": self.num_threads,
        }

    # --- preprocessing ---------------------------------------------------------------------------

    def prepare(
        self, rgb, depth, depth_unit: str = "m", crop=None, mask=None, where: str = ""
    ) -> dict:
        """One frame -> {"x": (C, S, S) float32, "rgb": (3, S, S) float32 [0, 1], "matrix":
        (2, 3) float64 (frame -> input px), "valid": (S, S) bool (input pixels inside the
        frame), "center": (x, y), "crop_mode", "shape": (H, W)}.

        ``rgb`` may be None for modality "depth", ``depth`` None for "rgb" (zeros stand in).
        """
        prefix = f"{where}: " if where else ""
        if rgb is None and self.modality != "depth":
            raise ValueError(f"{prefix}rgb is required for modality {self.modality!r}")
        if depth is None and self.modality != "rgb":
            raise ValueError(f"{prefix}depth is required for modality {self.modality!r}")
        rgb_f = check_rgb(rgb, f"{where} rgb".strip()) if rgb is not None else None
        depth_m = (
            check_depth(depth, depth_unit, f"{where} depth".strip()) if depth is not None else None
        )
        if rgb_f is not None and depth_m is not None and rgb_f.shape[:2] != depth_m.shape:
            raise ValueError(
                f"{prefix}rgb is {rgb_f.shape[0]}x{rgb_f.shape[1]} but depth is "
                f"{depth_m.shape[0]}x{depth_m.shape[1]} (H x W): register the depth to the colour "
                "image first"
            )
        shape = rgb_f.shape[:2] if rgb_f is not None else depth_m.shape
        check_frame_size(shape, self.crop_size, where)
        if rgb_f is None:
            rgb_f = np.zeros((*shape, 3), np.float32)
        mask = check_mask(mask, shape, f"{where} mask".strip())
        mode = resolve_crop(self.crop if crop is None else crop)
        if isinstance(mode, str):
            center = label_free_center(mode, shape, mask, depth_m)
        else:
            center, mode = mode, "center"
            check_center(center, shape, where)
        if depth_m is None:
            depth_m = np.zeros(shape, np.float32)
        matrix = crop_matrix(center, self.crop_size or min(shape), self.input_size)
        frame = prepare(rgb_f, depth_m, matrix, self.input_size, self.modality)
        valid = valid_pixels(matrix, self.input_size, shape)
        return {**frame, "matrix": matrix, "valid": valid, "center": center, "crop_mode": mode,
                "shape": shape}  # fmt: skip

    def _frames(self, rgb, depth, mask) -> tuple[list | None, list | None, list | None, bool, int]:
        rgbs, rgb_batched = split_batch(rgb, "rgb", 3)
        depths, depth_batched = split_batch(depth, "depth", 2)
        if rgbs is None and depths is None:
            raise ValueError("detect needs rgb and/or depth")
        if rgbs is not None and depths is not None:
            if rgb_batched != depth_batched:
                raise ValueError(
                    f"rgb is {describe(rgbs, rgb_batched)} but depth is "
                    f"{describe(depths, depth_batched)}: pass both as one frame or both as batches"
                )
            if len(rgbs) != len(depths):
                raise ValueError(f"got {len(rgbs)} rgb frames but {len(depths)} depth frames")
        batched = rgb_batched if rgbs is not None else depth_batched
        n = len(rgbs) if rgbs is not None else len(depths)
        masks, _ = split_batch(mask, "mask", 2)
        if masks is not None and len(masks) != n:
            raise ValueError(f"got {len(masks)} masks for {n} frames")
        return rgbs, depths, masks, batched, n

    # --- detection -------------------------------------------------------------------------------

    def detect(
        self,
        rgb,
        depth,
        top_k: int = 1,
        depth_unit: str = "m",
        crop=None,
        return_enhanced: bool = False,
        return_maps: bool = False,
        mask=None,
    ) -> Detections | list[Detections]:
        """Grasps for one frame (-> ``Detections``) or a batch (-> list of ``Detections``).

        rgb: (H, W, 3) uint8 / float [0, 1], or a batch: a list of such frames (sizes may differ)
        or an array (B, H, W, 3). depth: (H, W) in ``depth_unit`` ("m", "cm", "mm" or "auto"),
        or a batch likewise. crop: this call's crop centre ("image_center" | "mask_center" |
        (x, y)); mask: an (H, W) object mask (or a list) for "mask_center". ``return_enhanced``
        also runs the enhancement head (VERGNet, torch backend); ``return_maps`` keeps Q / angle /
        opening maps. Grasps are in the original frame's pixels, inside the frame, best first, at
        most ``top_k`` per frame.
        """
        if isinstance(top_k, bool) or not isinstance(top_k, (int, np.integer)) or top_k < 1:
            raise ValueError(f"top_k must be an integer >= 1, got {top_k!r}")
        if return_enhanced and not self.has_enhancement:
            what = "the ONNX export" if self.backend.name == "onnx" else type(self.net).__name__
            raise ValueError(f"return_enhanced=True, but {what} has no enhancement head")
        if return_enhanced and rgb is None:
            raise ValueError("return_enhanced=True needs the rgb image")
        start = time.perf_counter()
        rgbs, depths, masks, batched, n = self._frames(rgb, depth, mask)
        frames = [
            self.prepare(
                rgbs[i] if rgbs is not None else None,
                depths[i] if depths is not None else None,
                depth_unit,
                crop,
                masks[i] if masks is not None else None,
                where=f"frame {i}" if batched else "",
            )
            for i in range(n)
        ]
        x = np.stack([f["x"] for f in frames])
        rgb_in = np.stack([f["rgb"] for f in frames]) if return_enhanced else None
        t_pre = time.perf_counter()
        outputs = self.backend.run(x, rgb_in)
        t_net = time.perf_counter()
        cfg = replace(self.decode_cfg, top_k=int(top_k))
        valid = np.stack([f["valid"] for f in frames])
        preds, scores = self.backend.decode(outputs, self.input_size, cfg, valid)
        results = [
            self._detections(f, preds[i], scores[i], outputs, i, return_enhanced, return_maps)
            for i, f in enumerate(frames)
        ]
        end = time.perf_counter()
        self.last_timing = {
            "preprocess_ms": (t_pre - start) * 1000,
            "network_ms": (t_net - t_pre) * 1000,
            "decode_ms": (end - t_net) * 1000,
            "total_ms": (end - start) * 1000,
            "frames": n,
        }
        return results if batched else results[0]

    __call__ = detect

    def _detections(self, frame, pred, score, outputs, i, enhanced, maps) -> Detections:
        """One frame's decoded rows (input px) -> Detections in frame px, inside the frame."""
        g_in = np.asarray(pred, np.float64).reshape(-1, 5)
        g_frame = transform_rows(g_in, invert_affine(frame["matrix"]))
        h, w = frame["shape"]
        eps = 1e-6  # px: rounding of the inverse map; centres are then clipped onto the frame
        x, y = g_frame[:, 0], g_frame[:, 1]
        inside = (x >= -eps) & (x <= w - 1 + eps) & (y >= -eps) & (y <= h - 1 + eps)
        g_frame[:, 0] = np.clip(x, 0.0, w - 1)
        g_frame[:, 1] = np.clip(y, 0.0, h - 1)
        q = np.asarray(score, np.float64).reshape(-1)
        grasps = [
            Grasp(*map(float, row), quality=float(s))
            for row, s, keep in zip(g_frame, q, inside)
            if keep
        ]
        det = Detections(
            grasps=grasps,
            image_size=(int(h), int(w)),
            input_size=self.input_size,
            crop_center=(float(frame["center"][0]), float(frame["center"][1])),
            crop_mode=frame["crop_mode"],
            matrix=frame["matrix"],
            input_grasps=g_in[inside],
            dropped=int((~inside).sum()),
        )
        if det.dropped:
            log.debug(f"{det.dropped} grasp(s) decoded outside the {h}x{w} frame left out")
        if enhanced:
            det.enhanced = self.backend.enhanced(outputs, i)
            det.enhanced_frame = det.to_frame(det.enhanced)
        if maps and self.backend.has_maps:
            det.maps = self.backend.maps(outputs, i, self.decode_cfg.opening_scale)
        return det
