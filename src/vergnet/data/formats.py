"""Dataset formats: one module per on-disk format, its reader and its writer side by side.

``FORMAT_MODULES`` is the one registry: format name -> the module that defines ``FORMAT``, a
``DatasetFormat`` (imported on first use). Everything that depends on a format (the DataModule,
low-light copies, the synthetic generator, previews, prediction on a folder) asks ``get_format``:
a third dataset is one new module plus one line here.

A format carries:
- ``discover(root, options) -> (records, problems)``: every image under ``root``;
- ``load(record, options) -> Sample``; ``options`` are the data config's reader keys
  (``id_map``, ``depth_source``), each format reads the ones it knows;
- ``write_sample(out, frame) -> image id``: one generated image (``FrameToWrite``) in the format;
  ``write_index(out, [(image id, object id)])`` the dataset-level files, if the format has any;
- ``rgb_pattern`` / ``rgb_suffix``: which files are RGB images, and the image id rule (the RGB file
  name without the suffix: Cornell ``pcd0100``, Jacquard ``0_<object>``), the id that per-image
  low-light seeds and split lists use;
- ``default_image_size`` (height, width) of the real dataset's frames.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from vergnet.data.sample import Problem, Sample, SampleRecord

FORMAT_MODULES = {
    "cornell": "vergnet.data.cornell",
    "jacquard": "vergnet.data.jacquard",
}


@dataclass
class FrameToWrite:
    """One generated image and its labels, as every format's ``write_sample`` takes it.

    index: position in the dataset (0-based); object_id: the object shown; view: position of this
    image among its object's images (0-based). rgb (H, W, 3) uint8; depth (H, W) float32 true
    depth in metres; sensor_depth the same as a sensor measured it (0 = no reading); mask (H, W)
    bool; grasps / negatives ``[N, 5]`` rows (GUIDE §2, float64).
    """

    index: int
    object_id: int
    view: int
    rgb: np.ndarray
    depth: np.ndarray
    sensor_depth: np.ndarray
    mask: np.ndarray
    grasps: np.ndarray
    negatives: np.ndarray


@dataclass(frozen=True)
class DatasetFormat:
    """What the project knows about one on-disk dataset format (see the module docstring)."""

    name: str
    rgb_pattern: re.Pattern
    rgb_suffix: str
    rgb_globs: tuple[str, ...]  # where RGB files lie below the root
    default_image_size: tuple[int, int]
    discover: Callable[[Path, dict], tuple[list[SampleRecord], list[Problem]]]
    load: Callable[[SampleRecord, dict], Sample]
    write_sample: Callable[[Path, FrameToWrite], str]
    write_index: Callable[[Path, list[tuple[str, str]]], None] | None = None
    has_negatives: bool = False

    def is_rgb(self, name: str) -> bool:
        """Whether a file name is one of this format's RGB images."""
        return self.rgb_pattern.match(name) is not None

    def image_id(self, path: str | Path) -> str:
        """The image id of an RGB file: its name without ``rgb_suffix``."""
        name = Path(path).name
        if not self.is_rgb(name):
            raise ValueError(
                f"{path}: not a {self.name} RGB file (expected a name like "
                f"{self.rgb_pattern.pattern!r})"
            )
        return name[: -len(self.rgb_suffix)]

    def find_rgb(self, root: str | Path) -> list[Path]:
        """This format's RGB files where its reader looks for them under ``root``."""
        root = Path(root)
        return sorted(p for g in self.rgb_globs for p in root.glob(g) if self.is_rgb(p.name))

    def reader(self, options: dict | None = None) -> tuple[Callable, Callable]:
        """(discover(root) -> (records, problems), load(record) -> Sample) bound to ``options``."""
        options = dict(options or {})
        return partial(self.discover, options=options), partial(self.load, options=options)


def format_names() -> tuple[str, ...]:
    return tuple(FORMAT_MODULES)


def get_format(name: str, key: str = "data.format") -> DatasetFormat:
    """The registered format ``name``; ValueError naming ``key`` and the known formats."""
    if name not in FORMAT_MODULES:
        raise ValueError(f"{key} must be one of {format_names()}, got {name!r}")
    return importlib.import_module(FORMAT_MODULES[name]).FORMAT


def reader_for(fmt: str, **options) -> tuple[Callable, Callable[[SampleRecord], Sample]]:
    """(discover(root) -> records, load(record) -> Sample) for a format (problems dropped)."""
    discover, load = get_format(fmt).reader(options)
    return (lambda root: discover(root)[0]), load
