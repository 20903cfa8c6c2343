"""The torch Dataset: sample -> geometric transform -> darken -> network input and target maps.

The data flow goes one way (GUIDE §6): files -> reader -> ``Sample`` (rgb, depth, grasps) -> crop /
rotate / zoom (the grasps follow the image through one affine matrix) -> darken (RGB only) ->
network input + encoded maps. Darkening acts on frame pixels, before the resize, as it does for the
paper's offline low-light datasets (sensor noise lives at the camera's resolution), and the result
is rounded to the image file's bit depth, as an offline copy stores it:

- fixed views (validation, test, ``all``): the whole frame is darkened with the image's own seed
  (``lowlight.seed_for(image id)``) and rounded (``lowlight.darken_to_levels``, the function that
  writes ``make_lowlight_copy``'s images), then cropped. The network input is therefore
  bit-identical to reading the offline copy with ``lowlight=none``, for any crop mode or size,
  and identical across runs, processes and models.
- training: only the window of the frame that the crop reads is darkened (a sixth of a Cornell
  frame for a 224 px crop), with noise from the item's own seed, and rounded the same way, so
  training sees the same kind of images as testing.

Training items are augmented (random 90° turns, zoom, optional arbitrary rotation). All their
randomness comes from one item seed: the ``TrainSampler`` passes ``(index, seed)`` pairs, a pure
function of (data seed, epoch, index); a bare index means epoch 0. Nothing depends on torch's
global RNG or on the number of DataLoader workers.

A training image that fails to load (possible with ``verify=quick``; with ``skip_bad`` only) is
replaced by the next one that loads, deterministically; the item carries ``load_failures`` so the
DataModule (main process) can count and log it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import Dataset

from vergnet.data.checks import load_checked
from vergnet.data.lowlight import LowLightConfig, apply_lowlight, darken_to_levels, from_levels
from vergnet.data.preprocess import choose_center, crop_matrix, prepare_frame, source_window, warp
from vergnet.data.sample import DataError, Sample, SampleRecord
from vergnet.data.samplers import item_seed
from vergnet.decode_config import OPENING_SCALE
from vergnet.grasp import compose, transform_grasps, translation_matrix
from vergnet.grasp_maps import encode_grasp_maps


@dataclass
class AugmentConfig:
    """Training-time geometric augmentation (validation and test never use it)."""

    rotate90: bool = True  # random multiples of 90 degrees
    zoom: tuple[float, float] = (0.5, 1.0)  # crop window scale; < 1 zooms in
    rotate_any: bool = False  # uniform arbitrary rotation instead of multiples of 90 degrees
    center_jitter: float = 0.0  # random shift of the crop centre, in frame pixels


@dataclass
class ViewConfig:
    """How a frame becomes a network input."""

    modality: str = "rgbd"
    input_size: int = 224  # network input, px
    crop_size: int | None = 224  # frame px of the crop window; None = the whole (shorter) side
    crop_mode: str = "gt_center"
    opening_scale: float = OPENING_SCALE  # must equal the decoder's (one constant, GUIDE §2)
    augment: AugmentConfig | None = None
    lowlight: LowLightConfig = field(default_factory=LowLightConfig)  # its seed: per-image seeds


def _from_codes(codes: np.ndarray, levels: int) -> np.ndarray:
    return codes if codes.dtype.kind == "f" else from_levels(codes, levels)


def _unit(rgb: np.ndarray) -> np.ndarray:
    """RGB as float32 in [0, 1] (the cache keeps 8-bit sources as uint8), like ``read_rgb``."""
    return rgb.astype(np.float32) / 255.0 if rgb.dtype == np.uint8 else rgb


class GraspDataset(Dataset):
    """Samples of one split, with one view (train: augmented; val/test: fixed).

    ``load`` reads a record into a ``Sample``; ``seed`` is the data seed of training items that
    come as a bare index; ``skip_bad`` replaces training images that fail to load;
    ``keep_darkened`` keeps fixed views' darkened windows in memory. Items are dicts, see
    ``collate_grasp_batch``.
    """

    def __init__(
        self,
        records: list[SampleRecord],
        load: Callable[[SampleRecord], Sample],
        view: ViewConfig,
        train: bool = False,
        seed: int = 0,
        skip_bad: bool = False,
        keep_darkened: bool = False,
    ):
        self.records = records
        self.load = load
        self.view = view
        self.train = train
        self.seed = seed
        self.skip_bad = skip_bad
        # Un-augmented views have one fixed crop per image: find it once (mask_center fits a
        # table plane to the whole frame, which is not worth redoing every epoch), and, with
        # ``keep_darkened`` (when the images are cached in memory anyway), keep its darkened
        # window: whole-frame noise costs ~10 ms per Cornell frame, the window a sixth of its size.
        self._fixed: dict[int, Tensor] = {}
        self._dark: dict[int, np.ndarray] = {}
        self.keep_darkened = keep_darkened

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, item: int | tuple[int, int]) -> dict:
        if isinstance(item, tuple):
            index, seed = (int(v) for v in item)
        else:
            index, seed = int(item), item_seed(self.seed, 0, int(item))
        if not 0 <= index < len(self.records):
            raise IndexError(f"index {index} out of range for {len(self.records)} images")
        return self._train_item(index, seed) if self.train else self._fixed_item(index)

    # --- geometry ------------------------------------------------------------------------------

    def _geometry(self, sample: Sample, rng: np.random.Generator | None):
        v = self.view
        h, w = sample.depth.shape
        center = choose_center(v.crop_mode, (h, w), sample.grasps, sample.mask, sample.depth)
        crop = v.crop_size or min(h, w)
        rotation, zoom = 0.0, 1.0
        if rng is not None and v.augment is not None:
            a = v.augment
            if a.rotate_any:
                rotation = float(rng.uniform(-math.pi, math.pi))
            elif a.rotate90:
                rotation = float(rng.integers(0, 4)) * math.pi / 2
            zoom = float(rng.uniform(*a.zoom))
            if a.center_jitter > 0:
                center = (
                    center[0] + float(rng.uniform(-a.center_jitter, a.center_jitter)),
                    center[1] + float(rng.uniform(-a.center_jitter, a.center_jitter)),
                )
        return crop_matrix(center, crop, v.input_size, rotation, zoom)

    # --- darkening -----------------------------------------------------------------------------

    def _darken_codes(self, rgb: np.ndarray, seed: int, levels: int) -> np.ndarray:
        """Darken float RGB with ``seed``, rounded to the file's ``levels``: integer codes (float
        for a float image file, which has nothing to round to). See the module docstring."""
        cfg = self.view.lowlight
        if levels < 2:
            return apply_lowlight(cfg, rgb, seed=seed)
        return darken_to_levels(rgb, cfg, seed, levels)

    def _darken(self, rgb: np.ndarray, seed: int, levels: int) -> np.ndarray:
        """Darkened float RGB in [0, 1] (``rgb`` itself for lowlight mode "none")."""
        if self.view.lowlight.mode == "none":
            return rgb
        return _from_codes(self._darken_codes(rgb, seed, levels), levels)

    # --- items ---------------------------------------------------------------------------------

    def _fixed_item(self, index: int) -> dict:
        record = self.records[index]
        sample = self.load(record)
        matrix = self._fixed.get(index)
        if matrix is None:
            matrix = self._fixed[index] = self._geometry(sample, None)
        window = source_window(matrix, self.view.input_size, sample.depth.shape)
        x0, y0, x1, y1 = window
        rgb = _unit(sample.rgb[y0:y1, x0:x1])
        if self.view.lowlight.mode == "none":
            dark = rgb
        else:
            codes = self._dark.get(index)
            if codes is None:
                seed = self.view.lowlight.seed_for(record.id)
                codes = self._darken_codes(_unit(sample.rgb), seed, sample.rgb_levels)
                codes = np.ascontiguousarray(codes[y0:y1, x0:x1])
                if self.keep_darkened:
                    self._dark[index] = codes
            dark = _from_codes(codes, sample.rgb_levels)
        return self._finish(record, sample, matrix, window, rgb, dark)

    def _train_item(self, index: int, seed: int) -> dict:
        failures: list[str] = []
        for attempt in range(len(self.records)):
            record = self.records[(index + attempt) % len(self.records)]
            try:
                sample = load_checked(self.load, record)
                break
            except DataError as error:
                if not self.skip_bad:
                    raise DataError(
                        error.path, f"{error.problem} (set data.skip_bad=true to skip such images)"
                    ) from error
                failures.append(f"{record.id}: {error}")
        else:
            raise DataError(self.records[index].rgb_path, "every training image failed to load")
        rng = np.random.default_rng(seed)
        light_seed = int(rng.integers(0, 2**62))
        matrix = self._geometry(sample, rng)
        # Darken only the frame pixels the crop reads (per-pixel noise at the camera's resolution,
        # as in an offline low-light copy, at a fraction of the cost).
        window = source_window(matrix, self.view.input_size, sample.depth.shape)
        x0, y0, x1, y1 = window
        rgb = _unit(sample.rgb[y0:y1, x0:x1])
        dark = self._darken(rgb, light_seed, sample.rgb_levels)
        item = self._finish(record, sample, matrix, window, rgb, dark)
        if failures:
            item["load_failures"] = failures
        return item

    def _finish(self, record, sample, matrix, window, rgb, dark) -> dict:
        """The network input, pictures and targets from the (clean, darkened) frame window."""
        v = self.view
        size = v.input_size
        x0, y0, x1, y1 = window
        to_input = compose(translation_matrix(x0, y0), matrix)  # window px -> input px
        frame = prepare_frame(dark, sample.depth[y0:y1, x0:x1], to_input, size, v.modality)
        clean = np.clip(warp(rgb, to_input, size), 0.0, 1.0).transpose(2, 0, 1)  # pictures only
        grasps = transform_grasps(sample.grasps, matrix)
        inside = (grasps[:, 0] >= 0) & (grasps[:, 0] <= size - 1)
        inside &= (grasps[:, 1] >= 0) & (grasps[:, 1] <= size - 1)
        grasps = grasps[inside]
        maps = encode_grasp_maps(grasps, (size, size), v.opening_scale)
        return {
            "x": frame["x"],
            "rgb_dark": frame["rgb"],
            "rgb": torch.from_numpy(np.ascontiguousarray(clean)),
            "maps": maps,
            "grasps": grasps,
            "id": record.id,
            "matrix": matrix.float(),
        }


class SampleCache:
    """Loaded samples kept in memory, RGB as uint8 where that is exact (8-bit sources).

    Filled in the main process (e.g. by the set-up check that loads every image anyway) before
    DataLoader workers fork, so they share it copy-on-write. Records not in it load from disk.
    Keyed by the RGB file's path: two folders may hold images of the same id.
    """

    def __init__(self, load: Callable[[SampleRecord], Sample]):
        self.load = load
        self.store: dict[str, Sample] = {}

    def put(self, record: SampleRecord, sample: Sample) -> None:
        rgb8 = np.round(sample.rgb * 255.0).astype(np.uint8)
        if np.abs(rgb8.astype(np.float32) / 255.0 - sample.rgb).max() < 1e-6:
            sample = replace(sample, rgb=rgb8)
        self.store[str(record.rgb_path)] = sample

    def __call__(self, record: SampleRecord) -> Sample:
        hit = self.store.get(str(record.rgb_path))
        return hit if hit is not None else self.load(record)


def collate_grasp_batch(items: list[dict]) -> dict:
    """Stack fixed-size tensors; keep the variable-length ground truth as lists.

    A batch holds "x" Tensor[B, C, S, S] (network input), "rgb_dark" and "rgb" Tensor[B, 3, S, S]
    (darkened and clean RGB in [0, 1], for the enhancement losses and pictures), "maps" (dict of
    Tensor[B, 1, S, S] targets: quality, cos, sin, opening), "grasps" (list of Tensor[M_i, 5]
    ground truth in input pixels), "id" (list of sample ids) and "matrix" Tensor[B, 2, 3] (frame ->
    input pixels, to map predictions back to the original image). Only when a training image
    failed to load (and was replaced): "load_failures" (list of "id: problem"), which
    ``GraspDataModule.on_before_batch_transfer`` removes and records.
    """
    batch: dict = {
        key: torch.stack([it[key] for it in items]) for key in ("x", "rgb_dark", "rgb", "matrix")
    }
    batch["maps"] = {k: torch.stack([it["maps"][k] for it in items]) for k in items[0]["maps"]}
    batch["grasps"] = [it["grasps"] for it in items]
    batch["id"] = [it["id"] for it in items]
    failures = [f for it in items for f in it.get("load_failures", ())]
    if failures:
        batch["load_failures"] = failures
    return batch
