"""The Cornell Grasping Dataset format: rectangle files, discovery, loading one image, writing one.

Layout (``<root>/<NN>/`` folders, or the files directly under ``<root>``), per image ``pcdXXXX``:

- ``pcdXXXXr.png``  RGB, 640x480;
- ``pcdXXXXd.tiff`` float32 depth in metres (Euclidean range, see ``pcd.py``); optional when
  ``pcdXXXX.txt``, the ASCII point cloud, is there: depth is then computed from it on load (slow:
  run ``python -m vergnet.data.pcd ROOT`` once instead);
- ``pcdXXXXcpos.txt`` / ``pcdXXXXcneg.txt`` positive / negative rectangles: 4 lines ``x y`` per
  rectangle (x = column, y = row), p0->p1 the opening edge, p1->p2 the jaw edge. Real files have CRLF
  endings, trailing spaces, empty files and ``NaN NaN`` corners (such rectangles are skipped and
  counted).

Object ids (for object-wise splits): from an id map (a CSV ``image_id,object_id`` with a header,
e.g. ``pcd0100,17``, or a dict); ``<root>/object_ids.csv`` is used when present. Without a map the
official ids (``z.txt``) are unknown, and images fall back to blocks of ``BLOCK_SIZE`` = 10
consecutive image numbers: ``object_id = "block0100"`` for pcd0100 ... pcd0109. Cornell photographs
each object in a run of consecutive numbers (885 images of 240 objects: ~3.7 per object), so a
block holds a few whole objects and at most the two objects running over its ends are shared with
its neighbours; grouping by blocks (like GR-ConvNet's unshuffled contiguous split) keeps nearly
every object on one side of a split. Blocks of 10 rather than 5 halve those shared objects at the
cost of coarser groups (104 groups over pcd0000-pcd1034, plenty for a 90/10 split or 5 folds).
Fallback ids start with "block" so they never collide with a map's ids.

Writing (``write_cornell_sample``): the same files, as the synthetic generator produces them.
``FORMAT`` registers the format (``vergnet.data.formats``).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import tifffile
import torch
from torch import Tensor

from vergnet.data.depth import inpaint_depth, read_depth, read_rgb_levels
from vergnet.data.formats import DatasetFormat, FrameToWrite
from vergnet.data.pcd import pcd_to_depth
from vergnet.data.sample import DataError, Problem, Sample, SampleRecord, read_text_lines
from vergnet.grasp import corners_to_grasps, grasps_to_corners

BLOCK_SIZE = 10
ID_MAP_NAME = "object_ids.csv"
RGB_SUFFIX = "r.png"
RGB_NAME = re.compile(r"^pcd(\d+)r\.png$")
FIRST_GENERATED_NUMBER = 100  # generated datasets start at pcd0100 in 01/, like Cornell
_IMAGE_KEY = re.compile(r"^(?:pcd)?(\d+)$")

IdMap = Mapping[str | int, str | int]


# --------------------------------------------------------------------------------------------
# Rectangle files
# --------------------------------------------------------------------------------------------


def read_cornell_rectangles(path: str | Path) -> tuple[Tensor, int]:
    """Read a ``cpos.txt`` / ``cneg.txt`` file -> (corners ``Tensor[M, 4, 2]`` float32 of (x, y), skipped).

    ``skipped`` counts rectangles dropped because a corner is ``NaN`` (or infinite). CRLF endings,
    trailing spaces and blank trailing lines are accepted; an empty file gives ``M = 0``.
    Raises ``DataError`` naming the file and line for a non-numeric or malformed line, a blank line
    inside the data, or a line count not divisible by 4.
    """
    path = Path(path)
    lines = read_text_lines(path)
    values = np.empty((len(lines), 2), dtype=np.float64)
    for number, line in enumerate(lines, start=1):
        tokens = line.split()
        if len(tokens) != 2:
            raise DataError(path, f"line {number}: expected 'x y', got {line.strip()!r}")
        try:
            values[number - 1] = [float(t) for t in tokens]
        except ValueError:
            raise DataError(path, f"line {number}: non-numeric value in {line.strip()!r}") from None
    if len(lines) % 4:
        start = len(lines) - len(lines) % 4 + 1
        raise DataError(
            path,
            f"{len(lines)} lines is not a multiple of 4: the rectangle starting at line {start} "
            "is incomplete",
        )
    corners = values.reshape(-1, 4, 2)
    finite = np.isfinite(corners).all(axis=(1, 2))
    return torch.from_numpy(corners[finite]).float(), int((~finite).sum())


def load_cornell_grasps(path: str | Path) -> Tensor:
    """Read a rectangle file -> grasp rows ``Tensor[M, 5]`` float32 (NaN rectangles dropped)."""
    corners, _ = read_cornell_rectangles(path)
    return corners_to_grasps(corners.double()).float()


# --------------------------------------------------------------------------------------------
# Object ids
# --------------------------------------------------------------------------------------------


def _image_number(key: str | int, where: str) -> int:
    match = _IMAGE_KEY.match(str(key).strip())
    if match is None:
        raise ValueError(f"{where}: image id {key!r} is not like 'pcd0100' or '100'")
    return int(match.group(1))


def read_id_map(path: str | Path) -> dict[int, str]:
    """Read a CSV ``image_id,object_id`` (header line first) -> {image number: object id}.

    Image ids may be written ``pcd0100``, ``0100`` or ``100``. Raises ``DataError`` naming the line
    for a short row, a bad image id or an image given two different object ids.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "id map not found")
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise DataError(path, "empty id map (expected a header 'image_id,object_id')")
    out: dict[int, str] = {}
    for number, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) < 2 or not row[1].strip():
            raise DataError(path, f"line {number}: expected 'image_id,object_id', got {row}")
        try:
            image = _image_number(row[0], f"line {number}")
        except ValueError as error:
            raise DataError(path, str(error)) from None
        object_id = row[1].strip()
        if out.get(image, object_id) != object_id:
            raise DataError(
                path, f"line {number}: image {row[0]} already has object id {out[image]}"
            )
        out[image] = object_id
    return out


def _normalise_id_map(id_map: IdMap | str | Path | None, root: Path) -> dict[int, str] | None:
    if id_map is None:
        default = root / ID_MAP_NAME
        return read_id_map(default) if default.is_file() else None
    if isinstance(id_map, str | Path):
        return read_id_map(id_map)
    return {_image_number(k, "id_map"): str(v) for k, v in id_map.items()}


def block_object_id(image_number: int, block_size: int = BLOCK_SIZE) -> str:
    """Fallback object id: the block of ``block_size`` consecutive image numbers, e.g. 'block0100'."""
    return f"block{image_number // block_size * block_size:04d}"


# --------------------------------------------------------------------------------------------
# Discovery and loading
# --------------------------------------------------------------------------------------------


def discover_cornell_report(
    root: str | Path, id_map: IdMap | str | Path | None = None, block_size: int = BLOCK_SIZE
) -> tuple[list[SampleRecord], list[Problem]]:
    """Find every Cornell image under ``root`` -> (records sorted by image number, problems).

    Images are ``pcdXXXXr.png`` directly under ``root`` or one folder down. An image without
    ``cpos.txt``, or with neither ``d.tiff`` nor ``pcdXXXX.txt``, is skipped; a missing ``cneg.txt``
    keeps the image (no negatives); images missing from an id map get the block fallback id. Each of
    these is one ``Problem`` (``str()`` is a human-readable line; ``skipped`` for the first two).
    Raises ``FileNotFoundError`` when ``root`` is not a directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: Cornell root is not a directory")
    objects = _normalise_id_map(id_map, root)
    found = [
        p for p in (*root.glob("pcd*r.png"), *root.glob("*/pcd*r.png")) if RGB_NAME.match(p.name)
    ]
    found.sort(key=lambda p: (int(RGB_NAME.match(p.name).group(1)), str(p)))
    records: list[SampleRecord] = []
    problems: list[Problem] = []
    seen: dict[str, Path] = {}
    for rgb in found:
        number = int(RGB_NAME.match(rgb.name).group(1))
        stem = rgb.name[: -len("r.png")]  # 'pcd0100', keeping the file's own zero padding
        if stem in seen:
            problems.append(
                Problem(str(rgb), f"duplicate of {seen[stem]}, skipped", "duplicate", True)
            )
            continue
        seen[stem] = rgb
        folder = rgb.parent
        cpos, cneg = folder / f"{stem}cpos.txt", folder / f"{stem}cneg.txt"
        tiff, cloud = folder / f"{stem}d.tiff", folder / f"{stem}.txt"
        if not cpos.is_file():
            problems.append(Problem(stem, f"missing {cpos.name}, skipped", "missing labels", True))
            continue
        if not tiff.is_file() and not cloud.is_file():
            message = f"missing {tiff.name} and {cloud.name}, skipped"
            problems.append(Problem(stem, message, "missing depth", True))
            continue
        extra: dict[str, Path] = {}
        if cneg.is_file():
            extra["negatives"] = cneg
        else:
            problems.append(Problem(stem, f"missing {cneg.name}, no negatives", "no negatives"))
        if cloud.is_file():
            extra["pcd"] = cloud
        if objects is not None and number in objects:
            object_id = objects[number]
        else:
            object_id = block_object_id(number, block_size)
            if objects is not None:
                message = f"not in the id map, object id {object_id}"
                problems.append(Problem(stem, message, "not in the id map"))
        records.append(
            SampleRecord(
                id=stem,
                object_id=object_id,
                rgb_path=rgb,
                depth_path=tiff if tiff.is_file() else None,
                grasps_path=cpos,
                extra=extra,
                format="cornell",
            )
        )
    return records, problems


def discover_cornell(
    root: str | Path, id_map: IdMap | str | Path | None = None, block_size: int = BLOCK_SIZE
) -> list[SampleRecord]:
    """``discover_cornell_report`` without the problem list: records sorted by image number."""
    return discover_cornell_report(root, id_map, block_size)[0]


def load_cornell(record: SampleRecord) -> Sample:
    """Load one Cornell image -> ``Sample`` (rgb (480, 640, 3) [0, 1], depth metres, grasps, negatives).

    Depth comes from ``d.tiff``, or from the point cloud when there is no tiff; remaining holes are
    inpainted. ``Sample.skipped`` counts NaN rectangles dropped from cpos and cneg together.
    Raises ``DataError`` for unreadable files or RGB / depth of different sizes.
    """
    rgb, levels = read_rgb_levels(record.rgb_path)
    if record.depth_path is not None:
        depth_source = record.depth_path
        depth = read_depth(depth_source)
        try:
            depth = inpaint_depth(depth)
        except ValueError as error:
            raise DataError(depth_source, str(error)) from None
    elif "pcd" in record.extra:
        depth_source = record.extra["pcd"]
        depth = pcd_to_depth(depth_source, shape=rgb.shape[:2])
    else:
        raise DataError(record.rgb_path, "no depth: neither d.tiff nor a point cloud file")
    if depth.shape != rgb.shape[:2]:
        raise DataError(depth_source, f"depth shape {depth.shape} != RGB shape {rgb.shape[:2]}")
    corners, skipped = read_cornell_rectangles(record.grasps_path)
    grasps = corners_to_grasps(corners.double()).float()
    if "negatives" in record.extra:
        neg_corners, neg_skipped = read_cornell_rectangles(record.extra["negatives"])
        negatives = corners_to_grasps(neg_corners.double()).float()
        skipped += neg_skipped
    else:
        negatives = torch.zeros(0, 5)
    return Sample(
        id=record.id,
        object_id=record.object_id,
        rgb=rgb,
        depth=depth,
        grasps=grasps,
        negatives=negatives,
        mask=None,
        skipped=skipped,
        rgb_levels=levels,
    )


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _write_png(path: Path, image: np.ndarray) -> None:
    """An RGB (H, W, 3) or grey (H, W) uint8 image as a PNG (OpenCV's default compression)."""
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    if not cv2.imwrite(str(path), bgr):
        raise OSError(f"{path}: cv2.imwrite failed")


def write_cornell_rectangles(path: str | Path, grasps) -> None:
    """Grasp rows ``[M, 5]`` -> a ``cpos.txt`` / ``cneg.txt``: 4 lines ``x y`` ("%.2f") per
    rectangle, p0->p1 the opening edge, p1->p2 the jaw edge; ``M = 0`` writes an empty file."""
    rows = torch.as_tensor(np.asarray(grasps, dtype=np.float64).reshape(-1, 5))
    corners = grasps_to_corners(rows).numpy()
    lines = [f"{x:.2f} {y:.2f}" for rectangle in corners for x, y in rectangle]
    Path(path).write_text("".join(line + "\n" for line in lines))


def _check_frame(rgb: np.ndarray, arrays: dict[str, np.ndarray]) -> tuple[int, int]:
    if not (isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.ndim == 3):
        raise ValueError(f"rgb must be an (H, W, 3) uint8 array, got {getattr(rgb, 'shape', rgb)}")
    if rgb.shape[2] != 3:
        raise ValueError(f"rgb must be an (H, W, 3) uint8 array, got shape {rgb.shape}")
    for name, array in arrays.items():
        if np.shape(array) != rgb.shape[:2]:
            raise ValueError(f"{name} shape {np.shape(array)} != rgb shape {rgb.shape[:2]}")
    return rgb.shape[:2]


def _check_rows(name: str, rows) -> np.ndarray:
    rows = np.asarray(rows, dtype=np.float64)
    if rows.size and (rows.ndim != 2 or rows.shape[1] != 5):
        raise ValueError(f"{name} must be grasp rows [N, 5], got shape {rows.shape}")
    if not np.isfinite(rows).all():
        raise ValueError(f"{name} holds non-finite values")
    return rows.reshape(-1, 5)


def write_cornell_sample(
    out_dir: str | Path, number: int, rgb, depth_m, positives, negatives=None
) -> str:
    """Write one image in Cornell's layout -> its image id ``pcd<number>`` (4+ digits).

    Files go to ``out_dir/<number // 100:02d>/`` (created; ``out_dir`` must exist): ``r.png`` from
    ``rgb`` (H, W, 3) uint8 RGB, ``d.tiff`` from ``depth_m`` (H, W) float32 metres with holes as
    0 (uncompressed, as Cornell's), ``cpos.txt`` / ``cneg.txt`` from grasp rows ``[N, 5]``
    (GUIDE §2; ``negatives=None`` writes an empty ``cneg.txt``). Raises ``ValueError`` for arrays
    of the wrong type or shape.
    """
    _check_frame(rgb, {"depth_m": depth_m})
    positives = _check_rows("positives", positives)
    negatives = _check_rows("negatives", np.zeros((0, 5)) if negatives is None else negatives)
    if int(number) != number or number < 0:
        raise ValueError(f"number must be a non-negative integer, got {number!r}")
    where = Path(out_dir) / f"{number // 100:02d}"
    where.mkdir(exist_ok=True)  # not parents: a removed scratch folder is not re-created
    stem = f"pcd{number:04d}"
    _write_png(where / f"{stem}r.png", rgb)
    depth = np.asarray(depth_m, dtype=np.float32)
    tifffile.imwrite(where / f"{stem}d.tiff", depth, metadata=None)
    write_cornell_rectangles(where / f"{stem}cpos.txt", positives)
    write_cornell_rectangles(where / f"{stem}cneg.txt", negatives)
    return stem


def write_id_map(out_dir: str | Path, rows: list[tuple[str, str]]) -> None:
    """``object_ids.csv`` (``image_id,object_id`` with a header) for object-wise splits."""
    lines = ["image_id,object_id"] + [f"{image},{obj}" for image, obj in rows]
    (Path(out_dir) / ID_MAP_NAME).write_text("\n".join(lines) + "\n")


def _write_generated(out_dir: Path, frame: FrameToWrite) -> str:
    """A generated image: numbered from pcd0100 by its index; the sensor depth (holes 0)."""
    return write_cornell_sample(
        out_dir,
        FIRST_GENERATED_NUMBER + frame.index,
        frame.rgb,
        frame.sensor_depth,
        frame.grasps,
        frame.negatives,
    )


def _discover(root: Path, options: dict) -> tuple[list[SampleRecord], list[Problem]]:
    return discover_cornell_report(root, id_map=options.get("id_map"))


def _load(record: SampleRecord, options: dict) -> Sample:
    return load_cornell(record)


FORMAT = DatasetFormat(
    name="cornell",
    rgb_pattern=RGB_NAME,
    rgb_suffix=RGB_SUFFIX,
    rgb_globs=("pcd*r.png", "*/pcd*r.png"),
    default_image_size=(480, 640),
    discover=_discover,
    load=_load,
    write_sample=_write_generated,
    write_index=write_id_map,
    has_negatives=True,
)
