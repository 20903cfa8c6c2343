"""What every dataset reader produces: cheap records (paths) and loaded samples (arrays).

Readers (``cornell.py``, ``jacquard.py``, registered in ``formats.py``) turn a directory layout into
``SampleRecord``s with ``discover_*`` (and ``Problem``s: what they skipped or noted) and a record
into a ``Sample`` with ``load_*``; the synthetic generator writes the real on-disk formats, so the
same readers serve synthetic and real data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch


class DataError(ValueError):
    """A problem with a file on disk: the message names the file and what is wrong with it."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


def read_text_lines(
    path: str | Path, encoding: str = "utf-8", what: str = "a text file"
) -> list[str]:
    """The lines of a text file (any line ending), trailing blank lines dropped.

    Raises ``DataError`` naming the file when it is missing or not ``what``.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file not found")
    try:
        lines = path.read_text(encoding=encoding).splitlines()
    except UnicodeDecodeError as error:
        raise DataError(path, f"not {what}: {error}") from None
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


@dataclass(frozen=True)
class Problem:
    """Something wrong with one image: ``kind`` groups them in the data summary.

    ``skipped``: the image is left out of the dataset; otherwise it is kept and this is a note.
    """

    image: str
    message: str
    kind: str = "note"
    skipped: bool = False

    def __str__(self) -> str:
        return f"{self.image}: {self.message}"


@dataclass
class SampleRecord:
    """Where one image's files are; nothing is read yet.

    ``extra`` holds format-specific paths (e.g. Cornell ``negatives`` / ``pcd``, Jacquard ``mask`` /
    ``stereo_depth``); ``format`` names the reader that loads it (``formats.get_format``).
    """

    id: str
    object_id: str
    rgb_path: Path
    depth_path: Path | None
    grasps_path: Path
    extra: dict[str, Path] = field(default_factory=dict)
    format: str = ""


@dataclass
class Sample:
    """One loaded image with its labels.

    rgb: (H, W, 3) float32 in [0, 1]; depth: (H, W) float32 metres, holes filled;
    grasps: Tensor[M, 5] positive grasp rows; negatives: Tensor[K, 5] (may be empty);
    mask: (H, W) bool object mask when the dataset has one; skipped: rectangles dropped while
    reading (e.g. Cornell ``NaN`` rectangles); rgb_levels: full scale of the RGB file (255 for an
    8-bit PNG, 65535 for 16 bits), what an offline low-light copy rounds to.
    """

    id: str
    object_id: str
    rgb: np.ndarray
    depth: np.ndarray
    grasps: torch.Tensor
    negatives: torch.Tensor
    mask: np.ndarray | None = None
    skipped: int = 0
    rgb_levels: int = 255
