"""The Jacquard dataset format: grasp files, discovery, loading one image, writing one.

Layout: ``<root>/<object>/<i>_<object>_<kind>`` (also ``<root>/<part>/<object>/...``, as in the
released ``Jacquard_Dataset_<k>`` parts), 1024x1024 rendered scenes, per image:

- ``_RGB.png``; ``_mask.png`` the object mask (0 / 255);
- ``_perfect_depth.tiff`` and ``_stereo_depth.tiff``: LZW-compressed float32 depth in metres (the
  camera is ~1.5 m above the table: the samples' perfect depth spans 1.25-1.57 m); stereo marks
  pixels without a match with -1, filled here by ``inpaint_depth``;
- ``_grasps.txt``: one grasp per line ``x;y;theta;w;h`` - centre (x = column, y = row) in pixels,
  theta in degrees, w the opening, h the jaw size (the samples' h values come in multiples of one
  size per position: the tested jaw sizes).

Angle sign: Jacquard's theta turns the other way from ours, so rows are read with
``jacquard_to_grasps(rows, flip_angle=True)``. Evidence (tests/test_jacquard.py): over the 10 real
samples the centre lies on the object mask and both finger positions (the midpoints of the jaw
edges) off it for 72 % of the grasps with the flip, against 30 % without; drawn over the images the
flipped rectangles cross the objects, the unflipped ones run along them.

Writing (``write_jacquard_sample``): the same five files for one image, e.g. from a simulator or
the synthetic generator. ``FORMAT`` registers the format (``vergnet.data.formats``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import tifffile
import torch
from torch import Tensor

from vergnet.data.depth import inpaint_depth, read_depth, read_mask, read_rgb_levels
from vergnet.data.formats import DatasetFormat, FrameToWrite
from vergnet.data.sample import DataError, Problem, Sample, SampleRecord, read_text_lines
from vergnet.grasp import grasps_to_jacquard, jacquard_to_grasps

FLIP_ANGLE = True  # Jacquard theta -> our angle: negate (see the module docstring)
RGB_SUFFIX = "_RGB.png"
RGB_NAME = re.compile(r"^(\d+)_(.+)_RGB\.png$")


def load_jacquard_grasps(path: str | Path) -> Tensor:
    """Read a ``_grasps.txt`` file -> grasp rows ``Tensor[M, 5]`` float32 (angle in radians).

    Accepts CRLF endings, surrounding spaces and blank trailing lines; an empty file gives ``M = 0``.
    Raises ``DataError`` naming the file and line for a line that is not 5 finite numbers.
    """
    path = Path(path)
    lines = read_text_lines(path)
    rows = np.empty((len(lines), 5), dtype=np.float64)
    for number, line in enumerate(lines, start=1):
        fields = line.strip().split(";")
        if len(fields) != 5:
            raise DataError(path, f"line {number}: expected 'x;y;theta;w;h', got {line.strip()!r}")
        try:
            rows[number - 1] = [float(f) for f in fields]
        except ValueError:
            raise DataError(path, f"line {number}: non-numeric value in {line.strip()!r}") from None
        if not np.isfinite(rows[number - 1]).all():
            raise DataError(path, f"line {number}: non-finite value in {line.strip()!r}")
    return jacquard_to_grasps(torch.from_numpy(rows), flip_angle=FLIP_ANGLE).float()


def discover_jacquard_report(root: str | Path) -> tuple[list[SampleRecord], list[Problem]]:
    """Find every Jacquard image under ``root`` -> (records sorted by object then index, problems).

    Images are ``<object>/<i>_<object>_RGB.png`` one or two folders below ``root``; the object id is
    the folder name; ``depth_path`` is the perfect depth, ``extra`` holds "mask" and "stereo_depth".
    An image without ``_grasps.txt`` or ``_perfect_depth.tiff`` is skipped; a missing mask or stereo
    depth keeps the image (``extra`` lacks the key). Each of these is one ``Problem``.
    Raises ``FileNotFoundError`` for a missing root.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: Jacquard root is not a directory")
    found = [
        p
        for p in (*root.glob("*/*_RGB.png"), *root.glob("*/*/*_RGB.png"))
        if RGB_NAME.match(p.name)
    ]
    found.sort(key=lambda p: (p.parent.name, int(RGB_NAME.match(p.name).group(1)), str(p)))
    records: list[SampleRecord] = []
    problems: list[Problem] = []
    seen: dict[str, Path] = {}
    for rgb in found:
        stem = rgb.name[: -len("_RGB.png")]  # '<i>_<object>'
        if stem in seen:
            problems.append(
                Problem(str(rgb), f"duplicate of {seen[stem]}, skipped", "duplicate", True)
            )
            continue
        seen[stem] = rgb
        folder = rgb.parent
        grasps = folder / f"{stem}_grasps.txt"
        perfect = folder / f"{stem}_perfect_depth.tiff"
        stereo = folder / f"{stem}_stereo_depth.tiff"
        mask = folder / f"{stem}_mask.png"
        if not grasps.is_file():
            problems.append(
                Problem(stem, f"missing {grasps.name}, skipped", "missing labels", True)
            )
            continue
        if not perfect.is_file():
            problems.append(
                Problem(stem, f"missing {perfect.name}, skipped", "missing depth", True)
            )
            continue
        extra: dict[str, Path] = {}
        for key, path in (("mask", mask), ("stereo_depth", stereo)):
            if path.is_file():
                extra[key] = path
            else:
                problems.append(
                    Problem(stem, f"missing {path.name}", f"no {key.replace('_', ' ')}")
                )
        records.append(
            SampleRecord(
                id=stem,
                object_id=folder.name,
                rgb_path=rgb,
                depth_path=perfect,
                grasps_path=grasps,
                extra=extra,
                format="jacquard",
            )
        )
    return records, problems


def discover_jacquard(root: str | Path) -> list[SampleRecord]:
    """``discover_jacquard_report`` without the problem list."""
    return discover_jacquard_report(root)[0]


def load_jacquard(record: SampleRecord, depth: Literal["perfect", "stereo"] = "perfect") -> Sample:
    """Load one Jacquard image -> ``Sample`` (rgb (H, W, 3) [0, 1], depth metres, grasps, mask).

    ``depth="stereo"`` reads the simulated stereo depth; its invalid (-1) pixels, and any hole of
    the perfect depth, are inpainted. ``negatives`` is empty (Jacquard has none).
    Raises ``DataError`` for unreadable files or images of different sizes, ``ValueError`` for an
    unknown ``depth``.
    """
    if depth == "perfect":
        depth_path = record.depth_path
    elif depth == "stereo":
        depth_path = record.extra.get("stereo_depth")
    else:
        raise ValueError(f"depth must be 'perfect' or 'stereo', got {depth!r}")
    if depth_path is None:
        raise DataError(record.rgb_path, f"no {depth} depth file for {record.id}")
    rgb, levels = read_rgb_levels(record.rgb_path)
    depth_map = read_depth(depth_path)
    try:
        depth_map = inpaint_depth(depth_map)
    except ValueError as error:
        raise DataError(depth_path, str(error)) from None
    if depth_map.shape != rgb.shape[:2]:
        raise DataError(depth_path, f"depth shape {depth_map.shape} != RGB shape {rgb.shape[:2]}")
    mask = None
    if "mask" in record.extra:
        mask = read_mask(record.extra["mask"])
        if mask.shape != rgb.shape[:2]:
            raise DataError(
                record.extra["mask"], f"mask shape {mask.shape} != RGB shape {rgb.shape[:2]}"
            )
    return Sample(
        id=record.id,
        object_id=record.object_id,
        rgb=rgb,
        depth=depth_map,
        grasps=load_jacquard_grasps(record.grasps_path),
        negatives=torch.zeros(0, 5),
        mask=mask,
        skipped=0,
        rgb_levels=levels,
    )


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------

GENERATED_OBJECT_PREFIX = "synth"  # generated datasets name their objects synth0000, synth0001, ...


def generated_object_name(object_id: int) -> str:
    return f"{GENERATED_OBJECT_PREFIX}{object_id:04d}"


def _write_png(path: Path, image: np.ndarray) -> None:
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    if not cv2.imwrite(str(path), bgr):
        raise OSError(f"{path}: cv2.imwrite failed")


def write_jacquard_sample(
    out_dir: str | Path,
    number: int,
    object_name: str,
    rgb_uint8: np.ndarray,
    perfect_depth_m: np.ndarray,
    stereo_depth_m: np.ndarray,
    mask_bool: np.ndarray,
    grasps,
) -> str:
    """Write one image in Jacquard's layout -> its image id ``<number>_<object_name>``.

    Files go to ``out_dir/<object_name>/`` (created; ``out_dir`` must exist), named
    ``<number>_<object_name>_<kind>``:

    - ``_RGB.png`` from ``rgb_uint8`` (H, W, 3) uint8 in R, G, B order;
    - ``_perfect_depth.tiff`` from ``perfect_depth_m`` (H, W) metres, float32, LZW (as Jacquard);
    - ``_stereo_depth.tiff`` from ``stereo_depth_m`` (H, W) metres; pixels without a reading
      (<= 0, NaN or infinite) are written as -1, Jacquard's invalid value; float32, LZW;
    - ``_mask.png`` from ``mask_bool`` (H, W) bool, as 0 / 255;
    - ``_grasps.txt`` from ``grasps`` (Tensor or array ``[N, 5]`` rows ``(x, y, angle, opening,
      jaw)`` in pixels and radians, GUIDE §2), one ``x;y;theta;w;h`` line each ("%.3f", theta in
      degrees with Jacquard's sign, so ``load_jacquard_grasps`` reads the same rows back).

    Raises ``ValueError`` for arrays of the wrong type or shape, a negative ``number`` or an
    ``object_name`` that is empty or holds a path separator.
    """
    shape = rgb_uint8.shape[:2] if isinstance(rgb_uint8, np.ndarray) else None
    if not (isinstance(rgb_uint8, np.ndarray) and rgb_uint8.dtype == np.uint8):
        raise ValueError(f"rgb_uint8 must be an (H, W, 3) uint8 array, got {type(rgb_uint8)}")
    if rgb_uint8.ndim != 3 or rgb_uint8.shape[2] != 3:
        raise ValueError(f"rgb_uint8 must be (H, W, 3), got shape {rgb_uint8.shape}")
    for name, array in (
        ("perfect_depth_m", perfect_depth_m),
        ("stereo_depth_m", stereo_depth_m),
        ("mask_bool", mask_bool),
    ):
        if np.shape(array) != shape:
            raise ValueError(f"{name} shape {np.shape(array)} != rgb shape {shape}")
    if int(number) != number or number < 0:
        raise ValueError(f"number must be a non-negative integer, got {number!r}")
    if not object_name or "/" in object_name or "\\" in object_name:
        raise ValueError(f"object_name must be a non-empty folder name, got {object_name!r}")
    rows = grasps if isinstance(grasps, torch.Tensor) else torch.from_numpy(np.asarray(grasps))
    rows = rows.reshape(-1, 5)
    if not torch.isfinite(rows).all():
        raise ValueError("grasps hold non-finite values")
    where = Path(out_dir) / object_name
    where.mkdir(exist_ok=True)  # not parents: a removed scratch folder is not re-created
    stem = f"{int(number)}_{object_name}"
    _write_png(where / f"{stem}_RGB.png", rgb_uint8)
    _write_png(where / f"{stem}_mask.png", np.asarray(mask_bool).astype(np.uint8) * 255)
    perfect = np.asarray(perfect_depth_m, dtype=np.float32)
    tifffile.imwrite(
        where / f"{stem}_perfect_depth.tiff", perfect, compression="lzw", metadata=None
    )
    stereo = np.asarray(stereo_depth_m)
    stereo = np.where(np.isfinite(stereo) & (stereo > 0), stereo, -1.0).astype(np.float32)
    tifffile.imwrite(where / f"{stem}_stereo_depth.tiff", stereo, compression="lzw", metadata=None)
    lines = grasps_to_jacquard(rows).numpy()
    (where / f"{stem}_grasps.txt").write_text(
        "".join(";".join(f"{v:.3f}" for v in row) + "\n" for row in lines)
    )
    return stem


def _write_generated(out_dir: Path, frame: FrameToWrite) -> str:
    """A generated image: object folder synthNNNN, numbered within its object."""
    return write_jacquard_sample(
        out_dir,
        frame.view,
        generated_object_name(frame.object_id),
        frame.rgb,
        frame.depth,
        frame.sensor_depth,
        frame.mask,
        frame.grasps,
    )


def _discover(root: Path, options: dict) -> tuple[list[SampleRecord], list[Problem]]:
    return discover_jacquard_report(root)


def _load(record: SampleRecord, options: dict) -> Sample:
    return load_jacquard(record, depth=options.get("depth_source") or "perfect")


FORMAT = DatasetFormat(
    name="jacquard",
    rgb_pattern=RGB_NAME,
    rgb_suffix=RGB_SUFFIX,
    rgb_globs=("*/*_RGB.png", "*/*/*_RGB.png"),
    default_image_size=(1024, 1024),
    discover=_discover,
    load=_load,
    write_sample=_write_generated,
    write_index=None,
    has_negatives=False,
)
