"""Robot inference: camera frames in, ranked grasps in the camera's own pixels out.

``GraspDetector`` wraps a trained network and runs evaluation's preprocessing, the same functions
(``vergnet.data.preprocess``: ``choose_center`` -> ``crop_matrix`` -> ``prepare_frame``), with the
checkpoint's own modality, input size and crop size, so a robot sees exactly what the test set saw
(GUIDE §4: GR-ConvNet's camera path differed from its training path). Then it runs the grasp path,
decodes the maps (``vergnet.grasp_maps``) and maps the grasps back to the original frame with the
inverse crop matrix (``preprocess.invert_affine`` + ``grasp.transform_grasps``)::

    detector = GraspDetector.from_checkpoint("runs/.../checkpoints/last.ckpt")
    result = detector.detect(rgb, depth_mm, depth_unit="mm", top_k=3)
    best = result.best  # Grasp(x, y, angle, opening, jaw, quality), frame pixels

Inputs: RGB ``(H, W, 3)`` uint8 (0-255) or float in [0, 1]; depth ``(H, W)`` in metres
(``depth_unit="m"``, the default) or millimetres (``"mm"``, e.g. a RealSense's uint16 frames);
``"auto"`` guesses millimetres when the median valid depth exceeds 20 (no tabletop is 20 m away,
few are closer than 20 mm): a guess, so state the unit when you know it. Depth holes stored as 0
(or negative) are inpainted with ``vergnet.data.depth.inpaint_depth``, as the dataset readers do;
NaN / inf pixels are refused (mark them 0 if they are holes). Any frame size: the crop window is
``crop_size`` frame pixels as in training (the whole shorter side when the checkpoint has none);
a camera with another resolution or distance than the training data sees objects at another scale.

Crop centre (the network sees a square window of the frame): ``image_center`` or ``mask_center``
(the object-mask centroid when a mask is given, else the pixels standing out of the table plane in
depth). The default is the checkpoint's ``eval_crop`` when that is label-free, else
``image_center``: ``gt_center`` needs ground-truth grasps, which a robot does not have. An explicit
``(x, y)`` centre in frame pixels is accepted too. No low-light transform is applied: frames are
used as the camera delivers them.

The enhancement head (VERGNet's B_FE) does not run unless ``return_enhanced=True``: grasps never
depend on it (GUIDE §1). The ``src/predict.py`` job (files in, JSON and overlays out) lives in
``vergnet.prediction``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import Tensor, nn

from vergnet.checkpoint import load_checkpoint, resolve_device
from vergnet.config import MODALITY_CHANNELS
from vergnet.data.depth import inpaint_depth, invalid_depth
from vergnet.data.preprocess import choose_center, crop_matrix, invert_affine, prepare_frame
from vergnet.grasp import GRASP_FIELDS, grasps_to_corners, transform_grasps
from vergnet.grasp_maps import DecodeConfig
from vergnet.heads import has_enhancement, head_of

log = logging.getLogger(__name__)

DEPTH_UNITS = ("m", "mm", "auto")
LABEL_FREE_CROPS = ("image_center", "mask_center")
MM_MEDIAN = 20.0  # "auto": a median valid depth above this is millimetres (see module docstring)


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass
class Grasp:
    """One grasp in frame pixels: centre (x column, y row), angle (radians, [-pi/2, pi/2),
    anticlockwise on screen), gripper opening and jaw size (px), and the network's quality (the
    smoothed Q at the peak; 1.0 for AlexNet, which predicts no quality)."""

    x: float
    y: float
    angle: float
    opening: float
    jaw: float
    quality: float

    def as_row(self) -> list[float]:
        """``[x, y, angle, opening, jaw]``: the project's grasp row."""
        return [self.x, self.y, self.angle, self.opening, self.jaw]

    def corners(self) -> list[list[float]]:
        """The rectangle's 4 corners ``[[x, y], ...]`` (p0->p1 along the opening, Cornell order)."""
        return grasps_to_corners(torch.tensor(self.as_row(), dtype=torch.float64)).tolist()

    def to_dict(self) -> dict:
        return {
            **{f.name: float(getattr(self, f.name)) for f in fields(self)},
            "corners": self.corners(),
        }


@dataclass
class Detections:
    """The grasps found in one frame, best first, and how the frame was cropped.

    ``matrix`` Tensor[2, 3] float64 maps frame pixels to network-input pixels (``input_size``
    square); ``crop_center`` (x, y) frame px. Optional extras, all in network-input pixels unless
    named ``*_frame``: ``enhanced`` (S, S, 3) float [0, 1] and ``enhanced_frame`` (H, W, 3), the
    enhancement head's image warped back onto the frame (0 outside the crop window); ``maps``
    {"quality" (raw Q), "angle" (rad), "opening" (px)}, each (S, S) float32.
    """

    grasps: list[Grasp]
    image_size: tuple[int, int]  # (height, width) of the original frame
    input_size: int
    crop_center: tuple[float, float]
    crop_mode: str
    matrix: Tensor
    enhanced: np.ndarray | None = None
    enhanced_frame: np.ndarray | None = None
    maps: dict[str, np.ndarray] | None = None
    input_grasps: Tensor = field(default_factory=lambda: torch.zeros(0, 5))  # [K, 5] input px

    def __len__(self) -> int:
        return len(self.grasps)

    def __iter__(self):
        return iter(self.grasps)

    def __getitem__(self, index: int) -> Grasp:
        return self.grasps[index]

    @property
    def best(self) -> Grasp | None:
        """The top-ranked grasp, or None when no peak passed the decoding threshold."""
        return self.grasps[0] if self.grasps else None

    def as_tensor(self) -> Tensor:
        """Grasp rows ``Tensor[K, 5]`` float32 (x, y, angle, opening, jaw), frame pixels."""
        return torch.tensor([g.as_row() for g in self.grasps], dtype=torch.float32).reshape(-1, 5)

    def scores(self) -> Tensor:
        """Quality of each grasp, ``Tensor[K]`` float32."""
        return torch.tensor([g.quality for g in self.grasps], dtype=torch.float32)

    def to_frame(self, image: np.ndarray) -> np.ndarray:
        """Warp an (S, S[, C]) network-input image or map onto the frame -> (H, W[, C]) float32."""
        return warp_to_frame(image, self.matrix, self.image_size)

    def to_dict(self) -> dict:
        """JSON-ready: image size, crop, the frame -> input matrix and the grasps."""
        return {
            "image_size": list(self.image_size),
            "input_size": self.input_size,
            "crop_mode": self.crop_mode,
            "crop_center": [float(c) for c in self.crop_center],
            "matrix": self.matrix.tolist(),
            "grasp_fields": list(GRASP_FIELDS),
            "grasps": [g.to_dict() for g in self.grasps],
        }


def warp_to_frame(image: np.ndarray, matrix: Tensor, shape: tuple[int, int]) -> np.ndarray:
    """Network-input pixels -> frame pixels: the inverse of ``preprocess.warp`` for ``matrix``.

    ``image`` (S, S[, C]); returns (H, W[, C]) float32 with 0 outside the crop window.
    """
    h, w = shape
    return cv2.warpAffine(
        np.ascontiguousarray(image, dtype=np.float32),
        matrix.numpy().astype(np.float64),
        (w, h),
        flags=cv2.INTER_LINEAR
        | cv2.WARP_INVERSE_MAP,  # matrix maps the output (frame) to the input
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )


# --------------------------------------------------------------------------------------------
# Checking what the camera gave us
# --------------------------------------------------------------------------------------------


def _numpy(value, name: str) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().to("cpu").numpy()
    array = np.asarray(value)
    if array.dtype == object:
        raise ValueError(f"{name} must be a numeric array, got ragged or object data")
    return array


def check_rgb(rgb, where: str = "rgb") -> np.ndarray:
    """(H, W, 3) uint8 or float in [0, 1] -> float32 in [0, 1]; clear ValueError otherwise."""
    rgb = _numpy(rgb, where)
    if rgb.size == 0:
        raise ValueError(f"{where} is empty (shape {rgb.shape})")
    if rgb.ndim == 2:
        raise ValueError(
            f"{where} must be a colour image (H, W, 3), got a 2-D array {rgb.shape} "
            "(grey image? use np.repeat(image[..., None], 3, axis=2))"
        )
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        hint = ""
        if rgb.ndim == 3 and rgb.shape[2] == 4:
            hint = " (RGBA? drop the alpha channel: rgb[..., :3])"
        elif rgb.ndim == 3 and rgb.shape[0] == 3:
            hint = " (channel-first? use rgb.transpose(1, 2, 0))"
        raise ValueError(f"{where} must be (H, W, 3) in R, G, B order, got shape {rgb.shape}{hint}")
    if rgb.dtype == np.uint8:
        return rgb.astype(np.float32) / 255.0
    if not np.issubdtype(rgb.dtype, np.floating):
        raise ValueError(
            f"{where} must be uint8 (0-255) or float in [0, 1], got dtype {rgb.dtype} "
            "(16-bit? divide by 65535.0)"
        )
    finite = np.isfinite(rgb)
    if not finite.all():
        raise ValueError(f"{where} has {int((~finite).sum())} NaN / inf pixel values")
    low, high = float(rgb.min()), float(rgb.max())
    if low < -1e-3 or high > 1.0 + 1e-3:
        raise ValueError(
            f"float {where} must be in [0, 1], got values in [{low:.3g}, {high:.3g}] "
            "(0-255 values? pass uint8 or divide by 255)"
        )
    return np.clip(rgb.astype(np.float32), 0.0, 1.0)


def check_depth(depth, depth_unit: str = "m", where: str = "depth") -> np.ndarray:
    """(H, W) [or (H, W, 1)] depth in ``depth_unit`` -> float32 metres, holes inpainted.

    Holes are pixels <= 0; NaN / inf pixels, an all-hole frame, a non-numeric dtype, or values whose
    scale contradicts ``depth_unit`` raise ValueError.
    """
    if depth_unit not in DEPTH_UNITS:
        raise ValueError(f"depth_unit must be one of {DEPTH_UNITS}, got {depth_unit!r}")
    depth = _numpy(depth, where)
    if depth.size == 0:
        raise ValueError(f"{where} is empty (shape {depth.shape})")
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise ValueError(f"{where} must be a single-channel (H, W) image, got shape {depth.shape}")
    if depth.dtype == np.bool_ or not (
        np.issubdtype(depth.dtype, np.floating) or np.issubdtype(depth.dtype, np.integer)
    ):
        raise ValueError(f"{where} must be a float or integer array, got dtype {depth.dtype}")
    depth = depth.astype(np.float32)
    bad = ~np.isfinite(depth)
    if bad.any():
        raise ValueError(
            f"{where} has {int(bad.sum())} NaN / inf pixels of {depth.size}: mark holes as 0 "
            "(np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0)) to have them inpainted"
        )
    holes = invalid_depth(depth)
    if holes.all():
        raise ValueError(f"{where} has no valid pixel: all {depth.size} are zero or negative")
    median = float(np.median(depth[~holes]))
    unit = depth_unit
    if unit == "auto":
        unit = "mm" if median > MM_MEDIAN else "m"
    if unit == "mm":
        if median < MM_MEDIAN:
            raise ValueError(
                f"{where}: median depth {median:.3g} is too small for millimetres: "
                "metres? pass depth_unit='m'"
            )
        depth = depth / 1000.0
    elif median > MM_MEDIAN:
        raise ValueError(
            f"{where}: median depth {median:.3g} m is no tabletop: millimetres? "
            "pass depth_unit='mm'"
        )
    return inpaint_depth(depth) if holes.any() else depth


def _check_mask(mask, shape: tuple[int, int], where: str) -> np.ndarray | None:
    if mask is None:
        return None
    mask = _numpy(mask, where)
    if mask.shape != shape:
        raise ValueError(f"{where} has shape {mask.shape}, the frame is {shape}")
    return mask.astype(bool)


def _split(value, name: str, frame_ndim: int) -> tuple[list | None, bool]:
    """A frame or a batch (list, or array with a leading batch dim) -> (list of frames, batched)."""
    if value is None:
        return None, False
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError(f"{name}: empty batch")
        return list(value), True
    array = _numpy(value, name)
    # A trailing singleton channel (depth (H, W, 1)) does not make a batch.
    ndim = array.ndim - (1 if frame_ndim == 2 and array.ndim >= 3 and array.shape[-1] == 1 else 0)
    if ndim == frame_ndim + 1:
        if array.shape[0] == 0:
            raise ValueError(f"{name}: empty batch (shape {array.shape})")
        return list(array), True
    return [array], False


# --------------------------------------------------------------------------------------------
# The detector
# --------------------------------------------------------------------------------------------


def _decode_config(base: DecodeConfig, decode) -> DecodeConfig:
    """``decode``: None (keep ``base``), a DecodeConfig, or a mapping of fields overriding ``base``
    (None values are ignored)."""
    if decode is None:
        return replace(base)
    if isinstance(decode, DecodeConfig):
        return replace(decode)
    values = {k: v for k, v in dict(decode).items() if v is not None}
    known = {f.name for f in fields(DecodeConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"decode: unknown key(s) {unknown}; DecodeConfig has {sorted(known)}")
    return DecodeConfig(**{**base.to_dict(), **values})


class GraspDetector:
    """Grasps for camera frames, preprocessed exactly as evaluation preprocesses the test set.

    Args:
        module: a ``GraspModule`` or a bare grasp network (``forward(x, rgb_dark=None) -> dict``).
        modality: "rgbd" | "depth" | "rgb" (the network's input channels).
        input_size: network input side, px. crop_size: crop window side in frame px (None: the
            frame's shorter side).
        crop: default crop centre: "image_center", "mask_center" or (x, y) frame px.
        decode: decoding parameters: a DecodeConfig or a dict overriding the module's.
        device: where the network runs ("auto", "cpu", "cuda", ...); None keeps the module's.
        opening_scale: the training data's opening scale; must equal the decoder's.
        info: extra settings recorded by ``settings()`` (e.g. the checkpoint path).

    ``last_timing``: milliseconds of the last ``detect`` call: "preprocess" (checks, crop,
    normalisation, copy to the device), "network" (grasp path, plus the enhancement head when
    asked), "decode" (peaks, map-back to the frame) and "total", and the number of "frames".
    """

    def __init__(
        self,
        module: nn.Module,
        modality: str,
        input_size: int,
        crop_size: float | None = None,
        crop="image_center",
        decode: dict | DecodeConfig | None = None,
        device: str | torch.device | None = None,
        opening_scale: float | None = None,
        info: dict | None = None,
    ):
        if modality not in MODALITY_CHANNELS:
            raise ValueError(
                f"modality must be one of {sorted(MODALITY_CHANNELS)}, got {modality!r}"
            )
        if int(input_size) < 16 or int(input_size) % 4:
            raise ValueError(f"input_size must be a multiple of 4 and >= 16, got {input_size}")
        if crop_size is not None and not crop_size > 0:
            raise ValueError(f"crop_size must be > 0 or None, got {crop_size}")
        self.module = module
        self.net = getattr(module, "net", module)
        self.modality = modality
        self.input_size = int(input_size)
        self.crop_size = crop_size
        self.head = head_of(self.net)
        self.has_enhancement = has_enhancement(self.net)
        base = getattr(module, "decode_cfg", None) or DecodeConfig()
        self.decode_cfg = _decode_config(base, decode)
        if opening_scale is not None and float(opening_scale) != self.decode_cfg.opening_scale:
            raise ValueError(
                f"decode.opening_scale={self.decode_cfg.opening_scale} differs from the training "
                f"data's opening_scale={opening_scale}: openings would come out scaled wrongly"
            )
        if device is not None:
            self.module.to(resolve_device(str(device)))
        self.module.eval()
        param = next(self.net.parameters(), None)
        self.device = param.device if param is not None else torch.device("cpu")
        self.crop = "image_center" if crop is None else crop
        self._resolve_crop(self.crop)  # validate now, not at the first frame
        self.info = dict(info or {})
        self.last_timing: dict[str, float] = {}

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device: str | torch.device = "auto",
        decode: dict | DecodeConfig | None = None,
        crop=None,
    ) -> GraspDetector:
        """Load a GraspModule checkpoint; modality, input and crop size come from the checkpoint's
        DataModule hyper-parameters, the crop mode from its ``eval_crop`` when that is label-free
        (else ``image_center``), unless ``crop`` is given."""
        dev = resolve_device(str(device))
        ckpt = load_checkpoint(path, dev)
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
            device=None,
            opening_scale=data.get("opening_scale"),
            info={
                "checkpoint": str(path),
                "model": ckpt.model_name,
                "eval_crop": eval_crop,
            },
        )

    # --- settings -------------------------------------------------------------------------------

    def settings(self) -> dict:
        """Everything that defines the outputs, JSON-ready (recorded with every prediction)."""
        crop = self.crop if isinstance(self.crop, str) else [float(c) for c in self.crop]
        return {
            **self.info,
            "modality": self.modality,
            "input_size": self.input_size,
            "crop_size": self.crop_size,
            "crop": crop,
            "head": self.head.name,
            "decode": self.decode_cfg.to_dict(),
            "device": str(self.device),
        }

    def _resolve_crop(self, crop) -> str | tuple[float, float]:
        crop = self.crop if crop is None else crop
        if isinstance(crop, str):
            if crop == "gt_center":
                raise ValueError(
                    "crop='gt_center' needs ground-truth grasps, which inference does not have: "
                    "use 'image_center', 'mask_center' or an (x, y) centre"
                )
            if crop not in LABEL_FREE_CROPS:
                raise ValueError(f"crop must be one of {LABEL_FREE_CROPS} or (x, y), got {crop!r}")
            return crop
        try:
            x, y = (float(c) for c in crop)
        except (TypeError, ValueError):
            raise ValueError(
                f"crop must be one of {LABEL_FREE_CROPS} or (x, y), got {crop!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"crop centre must be finite, got {crop!r}")
        return x, y

    # --- preprocessing --------------------------------------------------------------------------

    def prepare(
        self, rgb, depth, depth_unit: str = "m", crop=None, mask=None, where: str = ""
    ) -> dict:
        """One frame -> {"x": Tensor[C, S, S], "rgb": Tensor[3, S, S], "matrix": Tensor[2, 3]
        float64 (frame -> input px), "center": (x, y), "crop_mode", "shape": (H, W)}.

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
        if rgb_f is None:
            rgb_f = np.zeros((*shape, 3), np.float32)
        if depth_m is None:
            depth_m = np.zeros(shape, np.float32)
        mask = _check_mask(mask, shape, f"{where} mask".strip())
        mode = self._resolve_crop(crop)
        if isinstance(mode, str):
            use_depth = depth_m if depth is not None else None
            center = choose_center(mode, shape, None, mask, use_depth)
        else:
            center, mode = mode, "center"
        crop_px = self.crop_size or min(shape)
        matrix = crop_matrix(center, crop_px, self.input_size)
        frame = prepare_frame(rgb_f, depth_m, matrix, self.input_size, self.modality)
        return {**frame, "matrix": matrix, "center": center, "crop_mode": mode, "shape": shape}

    # --- detection ------------------------------------------------------------------------------

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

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
        or an array (B, H, W, 3). depth: (H, W) in ``depth_unit`` ("m", "mm" or "auto"), or a
        batch likewise. crop: this call's crop centre ("image_center" | "mask_center" | (x, y));
        mask: an (H, W) object mask (or a list) for "mask_center". ``return_enhanced`` also runs
        the enhancement head (VERGNet only); ``return_maps`` keeps Q / angle / opening maps.
        Grasps are in the original frame's pixels, best first, at most ``top_k`` per frame.
        """
        if isinstance(top_k, bool) or not isinstance(top_k, (int, np.integer)) or top_k < 1:
            raise ValueError(f"top_k must be an integer >= 1, got {top_k!r}")
        if return_enhanced and not self.has_enhancement:
            raise ValueError(
                f"return_enhanced=True, but {type(self.net).__name__} has no enhancement head"
            )
        if return_enhanced and rgb is None:
            raise ValueError("return_enhanced=True needs the rgb image")
        start = time.perf_counter()
        rgbs, rgb_batched = _split(rgb, "rgb", 3)
        depths, depth_batched = _split(depth, "depth", 2)
        if rgbs is None and depths is None:
            raise ValueError("detect needs rgb and/or depth")
        if rgbs is not None and depths is not None:
            if rgb_batched != depth_batched:
                kinds = {True: "a batch", False: "one frame"}
                raise ValueError(f"rgb is {kinds[rgb_batched]} but depth is {kinds[depth_batched]}")
            if len(rgbs) != len(depths):
                raise ValueError(f"got {len(rgbs)} rgb frames but {len(depths)} depth frames")
        batched = rgb_batched if rgbs is not None else depth_batched
        n = len(rgbs) if rgbs is not None else len(depths)
        masks, _ = _split(mask, "mask", 2)
        if masks is not None and len(masks) != n:
            raise ValueError(f"got {len(masks)} masks for {n} frames")

        frames = []
        for i in range(n):
            frames.append(
                self.prepare(
                    rgbs[i] if rgbs is not None else None,
                    depths[i] if depths is not None else None,
                    depth_unit,
                    crop,
                    masks[i] if masks is not None else None,
                    where=f"frame {i}" if batched else "",
                )
            )
        x = torch.stack([f["x"] for f in frames]).to(self.device)
        rgb_in = (
            torch.stack([f["rgb"] for f in frames]).to(self.device) if return_enhanced else None
        )
        self._sync()
        t_pre = time.perf_counter()

        with torch.inference_mode():
            # Without rgb_dark the enhancement head does not run (models/vergnet.py).
            outputs = self.net(x, rgb_dark=rgb_in)
            self._sync()
            t_net = time.perf_counter()
            size = (self.input_size, self.input_size)
            cfg = replace(self.decode_cfg, top_k=int(top_k))
            preds, scores = self.head.decode(outputs, size, cfg)

        results = []
        for i, f in enumerate(frames):
            g_in = preds[i].detach().to("cpu", torch.float64)
            g_frame = transform_grasps(g_in, invert_affine(f["matrix"]))
            q = scores[i].detach().to("cpu").tolist()
            grasps = [
                Grasp(*map(float, row), quality=float(s)) for row, s in zip(g_frame.tolist(), q)
            ]
            det = Detections(
                grasps=grasps,
                image_size=tuple(int(v) for v in f["shape"]),
                input_size=self.input_size,
                crop_center=(float(f["center"][0]), float(f["center"][1])),
                crop_mode=f["crop_mode"],
                matrix=f["matrix"],
                input_grasps=g_in.float(),
            )
            if return_enhanced:
                det.enhanced = outputs["enhanced"][i].permute(1, 2, 0).float().cpu().numpy()
                det.enhanced_frame = det.to_frame(det.enhanced)
            if return_maps and self.head.has_maps:
                maps = self.head.maps(outputs, i, self.decode_cfg.opening_scale)
                det.maps = {k: v.numpy() for k, v in maps.items()}
            results.append(det)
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
