"""Cornell point clouds (ASCII PCD v0.7, ``pcdXXXX.txt``) -> depth images, and a CLI writing ``d.tiff``.

A Cornell point cloud file is a header, then one point per line ``x y z rgb index``::

    # .PCD v.7 - Point Cloud Data file format
    FIELDS x y z rgb index
    ...
    POINTS 253674
    DATA ascii
    1924.064 -647.111 -119.4176 0 25547

with x, y, z in millimetres and ``index = row * 640 + col`` the pixel the point was seen at.

Which depth: the Euclidean range ``sqrt(x^2 + y^2 + z^2) / 1000`` metres, not ``z``. Cornell's
camera frame has x pointing forward (the example line above: x ~ 1.9 m, z ~ -0.1 m), and the
shipped ``pcdXXXXd.tiff`` files hold the range: along an image row over the flat table their values
rise towards both ends (by 5-11 cm over rows 250-450 of the sample images), which a per-pixel
z of a plane (``1/z`` affine in the pixel coordinates, hence monotone along a row) cannot do.
This is also what the GG-CNN / GR-ConvNet tooling computes, so depth made here matches their
d.tiff. Pixels without a point are holes, filled by ``inpaint_depth`` unless ``inpaint=False``.

CLI::

    python -m vergnet.data.pcd ROOT [--overwrite] [--shape H W]

writes ``pcdXXXXd.tiff`` (float32 metres) next to every ``pcdXXXX.txt`` under ROOT and ROOT/*/.
Files are written to a temporary name and renamed, so an interrupted run leaves no half file.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import tifffile
from tqdm import tqdm

from vergnet.data.depth import inpaint_depth
from vergnet.data.sample import DataError, read_text_lines
from vergnet.io import atomic_write

CORNELL_SHAPE = (480, 640)  # (rows, cols) of every Cornell image
PCD_NAME = re.compile(r"^pcd(\d+)\.txt$")
_HEADER_KEYS = {
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
}


def _parse_header(path: Path, lines: list[str]) -> tuple[list[str], int | None, int]:
    """-> (field names, declared point count or None, index of the first data line)."""
    fields: list[str] | None = None
    points: int | None = None
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, _, value = line.partition(" ")
        key = key.upper()
        if key == "DATA":
            if value.strip().lower() != "ascii":
                raise DataError(
                    path, f"line {number}: only 'DATA ascii' is supported, got {line!r}"
                )
            if fields is None:
                raise DataError(path, f"line {number}: DATA before any FIELDS line")
            return fields, points, number
        if key == "FIELDS":
            fields = value.split()
        elif key == "POINTS":
            try:
                points = int(value)
            except ValueError:
                raise DataError(path, f"line {number}: bad POINTS value {value!r}") from None
        elif key not in _HEADER_KEYS:
            raise DataError(path, f"line {number}: unexpected header line {line!r}")
    raise DataError(path, "no 'DATA ascii' line: not a PCD file or truncated header")


def _first_bad_line(path: Path, lines: list[str], start: int, n_fields: int) -> DataError:
    """Slow path, only on error: find the first data line that is not ``n_fields`` numbers."""
    for number, raw in enumerate(lines[start:], start=start + 1):
        tokens = raw.split()
        if not tokens:
            continue
        try:
            [float(t) for t in tokens]
        except ValueError:
            return DataError(path, f"line {number}: non-numeric value in {raw.strip()!r}")
        if len(tokens) != n_fields:
            return DataError(path, f"line {number}: expected {n_fields} values, got {len(tokens)}")
    return DataError(path, "cannot parse point lines")


def read_pcd_points(path: str | Path) -> tuple[np.ndarray, dict[str, int]]:
    """Parse an ASCII PCD file -> (points ``(N, F)`` float64, {field name: column}).

    Raises ``DataError`` naming the file and line for a bad header, a non-numeric or short line,
    or a point count different from the header's ``POINTS`` (a truncated file).
    """
    path = Path(path)
    lines = read_text_lines(path, encoding="ascii", what="an ASCII PCD file")
    fields, declared, start = _parse_header(path, lines)
    for name in ("x", "y", "z", "index"):
        if name not in fields:
            raise DataError(path, f"FIELDS {' '.join(fields)!r} lack {name!r}")
    body = " ".join(lines[start:]).split()
    if len(body) % len(fields):
        raise _first_bad_line(path, lines, start, len(fields))
    try:
        points = np.array(body, dtype=np.float64).reshape(-1, len(fields))
    except ValueError:
        raise _first_bad_line(path, lines, start, len(fields)) from None
    # A line with the wrong count can still leave a multiple of F tokens in total: check per line.
    n_lines = sum(1 for line in lines[start:] if line.strip())
    if n_lines != len(points):
        raise _first_bad_line(path, lines, start, len(fields))
    if declared is not None and declared != len(points):
        raise DataError(
            path, f"header says POINTS {declared} but {len(points)} points follow (truncated?)"
        )
    return points, {name: i for i, name in enumerate(fields)}


def pcd_to_depth(
    path: str | Path, shape: tuple[int, int] = CORNELL_SHAPE, inpaint: bool = True
) -> np.ndarray:
    """Cornell point cloud file -> depth ``(H, W)`` float32, metres (Euclidean range, see module doc).

    Pixels with no point are 0, or filled by ``inpaint_depth`` when ``inpaint``.
    Raises ``DataError`` for a bad file, a pixel index outside ``shape`` or a cloud with no point.
    """
    path = Path(path)
    points, column = read_pcd_points(path)
    height, width = shape
    index = points[:, column["index"]]
    bad = (index != np.round(index)) | (index < 0) | (index >= height * width)
    if bad.any():
        first = int(np.argmax(bad))
        raise DataError(
            path, f"point {first}: pixel index {index[first]:g} outside a {height}x{width} image"
        )
    xyz = points[:, [column["x"], column["y"], column["z"]]]
    keep = np.isfinite(xyz).all(axis=1)
    depth = np.zeros(height * width, dtype=np.float32)
    depth[index[keep].astype(np.int64)] = np.linalg.norm(xyz[keep], axis=1) / 1000.0
    depth = depth.reshape(height, width)
    if not inpaint:
        return depth
    try:
        return inpaint_depth(depth)
    except ValueError as error:
        raise DataError(path, str(error)) from None


def write_tiff_atomic(path: str | Path, array: np.ndarray) -> None:
    """Write ``array`` as a TIFF at ``path`` atomically (``vergnet.io.atomic_write``: no half files)."""
    atomic_write(path, lambda temp: tifffile.imwrite(temp, array))


def find_point_clouds(root: str | Path) -> list[Path]:
    """``pcdXXXX.txt`` files directly under ``root`` or one folder down, sorted by image number."""
    root = Path(root)
    found = [
        p for p in (*root.glob("pcd*.txt"), *root.glob("*/pcd*.txt")) if PCD_NAME.match(p.name)
    ]
    return sorted(found, key=lambda p: (int(PCD_NAME.match(p.name).group(1)), str(p)))


def convert_dataset(
    root: str | Path, overwrite: bool = False, shape: tuple[int, int] = CORNELL_SHAPE
) -> tuple[int, int, list[str]]:
    """Write ``pcdXXXXd.tiff`` next to every point cloud under ``root``.

    Returns (written, skipped because the tiff exists, failures as "file: problem" strings).
    """
    clouds = find_point_clouds(root)
    written, skipped, failed = 0, 0, []
    for cloud in tqdm(clouds, desc="pcd -> d.tiff", unit="file"):
        target = cloud.with_name(cloud.stem + "d.tiff")
        if target.exists() and not overwrite:
            skipped += 1
            continue
        try:
            write_tiff_atomic(target, pcd_to_depth(cloud, shape))
            written += 1
        except (DataError, OSError) as error:
            failed.append(str(error))
            tqdm.write(f"failed: {error}")
    return written, skipped, failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vergnet.data.pcd",
        description="Write Cornell pcdXXXXd.tiff depth images (float32 metres) from pcdXXXX.txt.",
    )
    parser.add_argument("root", type=Path, help="Cornell root (pcd files in ROOT or ROOT/*/)")
    parser.add_argument("--overwrite", action="store_true", help="rewrite existing d.tiff files")
    parser.add_argument(
        "--shape",
        type=int,
        nargs=2,
        default=CORNELL_SHAPE,
        metavar=("H", "W"),
        help="image rows and columns the point indices refer to (default: 480 640)",
    )
    args = parser.parse_args(argv)
    if not args.root.is_dir():
        parser.error(f"{args.root}: not a directory")
    written, skipped, failed = convert_dataset(args.root, args.overwrite, tuple(args.shape))
    print(f"{args.root}: written {written}, skipped existing {skipped}, failed {len(failed)}")
    if written + skipped + len(failed) == 0:
        print(f"{args.root}: no pcdXXXX.txt files found", file=sys.stderr)
        return 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
