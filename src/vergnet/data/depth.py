"""Image files -> arrays, strictly: RGB, masks, depth TIFFs, and filling the holes of a depth map.

Every reader either returns a complete array or raises ``DataError`` naming the file: a truncated
download must not turn into a silently half-black training image. OpenCV's decoders are lenient
(depending on the build a truncated PNG comes back as ``None`` or as a partial image), so the
container's end marker is checked on the raw bytes before decoding.

Conventions: RGB ``(H, W, 3)`` float32 in [0, 1] in R, G, B order; masks ``(H, W)`` bool;
depth ``(H, W)`` float32 in metres.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import tifffile

from vergnet.data.sample import DataError
from vergnet.imaging import inpaint_depth, invalid_depth  # noqa: F401  (re-exported)

# The last chunk of every PNG (length 0, type IEND, fixed CRC) and the JPEG end-of-image marker.
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"IEND\xaeB`\x82"
_JPEG_EOI = b"\xff\xd9"


def _read_bytes(path: str | Path) -> bytes:
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    data = path.read_bytes()
    if not data:
        raise DataError(path, "file is empty")
    return data


def _check_complete(path: Path, data: bytes) -> None:
    """Raise unless an image file ends where its format says it ends (PNG: IEND chunk, JPEG: EOI)."""
    suffix = path.suffix.lower()
    tail = data[-64:]  # a few writers append padding after the end marker
    if data.startswith(_PNG_SIGNATURE) or suffix == ".png":
        if not data.startswith(_PNG_SIGNATURE):
            raise DataError(path, "not a PNG file (bad signature)")
        if _PNG_IEND not in tail:
            raise DataError(path, f"truncated PNG: no IEND chunk at the end ({len(data)} bytes)")
    elif suffix in (".jpg", ".jpeg") and _JPEG_EOI not in tail:
        raise DataError(path, f"truncated JPEG: no end-of-image marker ({len(data)} bytes)")


def _decode_image(path: str | Path) -> np.ndarray:
    """Decode an image file as stored (any depth, any channel count); strict about truncation."""
    path = Path(path)
    data = _read_bytes(path)
    _check_complete(path, data)
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise DataError(path, "cannot decode image (corrupt or unsupported format)")
    return image


def _to_unit_float(image: np.ndarray, path: Path) -> np.ndarray:
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float32) / 65535.0
    if image.dtype == np.float32:
        return image
    raise DataError(path, f"unsupported image dtype {image.dtype}")


def read_rgb(path: str | Path) -> np.ndarray:
    """Read a colour image -> ``(H, W, 3)`` float32 RGB in [0, 1].

    8- and 16-bit files are scaled by their maximum; grey images are repeated on 3 channels, an
    alpha channel is dropped. Raises ``DataError`` for missing, empty, truncated or corrupt files.
    """
    return read_rgb_levels(path)[0]


def read_rgb_levels(path: str | Path) -> tuple[np.ndarray, int]:
    """``read_rgb`` and the file's full scale (255 for 8 bits, 65535 for 16, 1 for float)."""
    path = Path(path)
    image = _decode_image(path)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    elif image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    elif image.ndim == 3 and image.shape[2] == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    else:
        raise DataError(path, f"expected a grey, RGB or RGBA image, got shape {image.shape}")
    levels = int(np.iinfo(image.dtype).max) if np.issubdtype(image.dtype, np.integer) else 1
    return np.ascontiguousarray(_to_unit_float(image, path)), levels


def read_mask(path: str | Path) -> np.ndarray:
    """Read a mask image -> ``(H, W)`` bool, True where any channel is non-zero."""
    path = Path(path)
    image = _decode_image(path)
    if image.ndim == 3:
        image = image.max(axis=2)
    return image > 0


def read_tiff(path: str | Path) -> np.ndarray:
    """Read the first page of a TIFF as stored (dtype and shape unchanged).

    tifffile decodes LZW / deflate through imagecodecs, so Jacquard's compressed depth reads on a
    fresh install. Raises ``DataError`` for missing, truncated or corrupt files (tifffile reports a
    truncated file either as an exception or as a file without pages: both are caught).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    try:
        with tifffile.TiffFile(path) as tif:
            if len(tif.pages) == 0:
                raise DataError(path, "TIFF has no readable image (truncated or corrupt)")
            array = tif.pages[0].asarray()
    except DataError:
        raise
    except Exception as error:  # tifffile raises many types (TiffFileError, ValueError, ...)
        raise DataError(path, f"cannot read TIFF (truncated or corrupt?): {error}") from error
    if array.size == 0:
        raise DataError(path, "TIFF holds an empty image")
    return array


def read_depth(path: str | Path) -> np.ndarray:
    """Read a depth TIFF -> ``(H, W)`` float32 in metres, holes left as stored (0, NaN, -1, ...).

    Raises ``DataError`` unless the image is single-channel, or when its values look like
    millimetres (median valid depth above 100 m is not a tabletop scene).
    """
    path = Path(path)
    depth = read_tiff(path)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise DataError(path, f"expected a single-channel depth image, got shape {depth.shape}")
    depth = depth.astype(np.float32, copy=False)
    valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size and float(np.median(valid)) > 100.0:
        raise DataError(
            path, f"median depth {np.median(valid):.1f} > 100: millimetres? expected metres"
        )
    return depth
