"""What set-up found: per-image label checks, loading every image once, and the data summary.

Labels that cannot be right are caught here, not by the metric (an image without a positive
rectangle, or with rectangles whose centre lies outside the frame, is a certain failure):
``check_sample`` names the problem, the DataModule stops on it unless ``data.skip_bad=true``, and
every image left out is counted and named, by reason, in ``DatasetSummary`` (the set-up log, the
loggers' hyper-parameters and ``describe()``, hence metrics.json).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from tqdm.auto import tqdm

from vergnet.data.sample import DataError, Problem, Sample, SampleRecord

NAMES_KEPT = 50  # image names per reason in as_dict (the count is always complete)


def check_sample(sample: Sample) -> list[Problem]:
    """Label problems of a loaded sample that make it unusable (each ``skipped``)."""
    problems = []
    h, w = sample.depth.shape
    n = int(sample.grasps.shape[0])
    if n == 0:
        message = "no positive rectangle: it cannot be trained on or scored"
        if sample.skipped:
            message += f" ({sample.skipped} dropped as NaN)"
        problems.append(Problem(sample.id, message, "no positive rectangle", True))
        return problems
    x, y = sample.grasps[:, 0], sample.grasps[:, 1]
    outside = int(((x < -0.5) | (x > w - 0.5) | (y < -0.5) | (y > h - 0.5)).sum())
    if outside:
        problems.append(
            Problem(
                sample.id,
                f"{outside} of {n} positive rectangles have their centre outside the {w}x{h} "
                "frame (labels made for another image size?)",
                "rectangle outside the frame",
                True,
            )
        )
    return problems


def load_checked(load: Callable[[SampleRecord], Sample], record: SampleRecord) -> Sample:
    """``load(record)``, raising ``DataError`` naming the label file for a label problem too."""
    sample = load(record)
    problems = check_sample(sample)
    if problems:
        raise DataError(record.grasps_path, problems[0].message)
    return sample


@dataclass
class DatasetSummary:
    """What set-up found: printed at set-up and logged with the run's hyper-parameters.

    ``skipped``: reason -> images left out; ``notes``: reason -> images kept with a note (e.g. no
    negatives); ``other_formats``: format -> RGB files of another format in the folder, ignored;
    ``load_failures``: training images that failed when loaded during training (``verify=quick``,
    ``skip_bad``) and were replaced by the next image.
    """

    root: str = ""
    test_root: str | None = None
    images: int = 0
    rectangles: int = 0
    skipped_rectangles: int = 0
    verified: str = "full"
    skipped: dict[str, list[str]] = field(default_factory=dict)
    notes: dict[str, list[str]] = field(default_factory=dict)
    other_formats: dict[str, int] = field(default_factory=dict)
    load_failures: list[str] = field(default_factory=list)
    frame_sizes: dict[str, int] = field(default_factory=dict)  # "HxW" -> images checked
    problems: list[str] = field(default_factory=list)
    split: dict[str, int] = field(default_factory=dict)

    @property
    def skipped_images(self) -> int:
        return sum(len(v) for v in self.skipped.values()) + len(self.load_failures)

    def add(self, problem: Problem) -> None:
        target = self.skipped if problem.skipped else self.notes
        target.setdefault(problem.kind, []).append(problem.image)
        self.problems.append(str(problem))

    def as_dict(self) -> dict:
        def named(groups: dict[str, list[str]]) -> dict:
            return {
                kind: {"count": len(names), "images": names[:NAMES_KEPT]}
                for kind, names in sorted(groups.items())
            }

        return {
            "root": self.root,
            "test_root": self.test_root,
            "images": self.images,
            "rectangles": self.rectangles,
            "skipped_rectangles": self.skipped_rectangles,
            "skipped_images": self.skipped_images,
            "verified": self.verified,
            "skipped": named(self.skipped),
            "notes": named(self.notes),
            "other_formats": dict(self.other_formats),
            "frame_sizes": dict(self.frame_sizes),
            "load_failures": {
                "count": len(self.load_failures),
                "images": self.load_failures[:NAMES_KEPT],
            },
            "problems": len(self.problems),
            **{f"split_{k}": v for k, v in self.split.items()},
        }

    def __str__(self) -> str:
        where = self.root + (f" (test: {self.test_root})" if self.test_root else "")
        lines = [
            f"dataset {where}: {self.images} images, {self.rectangles} positive rectangles "
            f"({self.verified} check), {self.skipped_rectangles} rectangles skipped (NaN), "
            f"{self.skipped_images} images skipped; split {self.split}"
        ]
        for kind, names in sorted(self.skipped.items()):
            shown = ", ".join(names[:10]) + (" ..." if len(names) > 10 else "")
            lines.append(f"  skipped {len(names)} ({kind}): {shown}")
        for kind, names in sorted(self.notes.items()):
            shown = ", ".join(names[:10]) + (" ..." if len(names) > 10 else "")
            lines.append(f"  note {len(names)} ({kind}): {shown}")
        for fmt, count in sorted(self.other_formats.items()):
            lines.append(f"  ignored {count} {fmt} images in the folder (another format)")
        lines += [f"  problem: {p}" for p in self.problems[:20]]
        if len(self.problems) > 20:
            lines.append(f"  ... and {len(self.problems) - 20} more")
        return "\n".join(lines)


def _threads() -> int:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(8, cores or 1))


def verify_records(
    records: list[SampleRecord],
    load: Callable[[SampleRecord], Sample],
    summary: DatasetSummary,
    skip_bad: bool,
    keep: Callable[[SampleRecord, Sample], None] | None = None,
    desc: str = "checking dataset",
) -> list[SampleRecord]:
    """Load every record once (threads: decoding releases the GIL) and check its labels.

    Returns the records that passed, in order; counts rectangles into ``summary``; ``keep`` sees
    every good sample (the in-memory cache). A bad image raises ``DataError`` naming the file and
    the problem unless ``skip_bad``, which records it in ``summary`` and leaves it out.
    """

    def attempt(record: SampleRecord):
        try:
            return record, load_checked(load, record), None
        except DataError as error:
            return record, None, error

    kept = []
    bar = tqdm(total=len(records), desc=desc, disable=len(records) < 50)
    chunk = 4 * _threads()  # bounded: loaded samples wait in memory only for their chunk
    with ThreadPoolExecutor(_threads()) as pool:
        for start in range(0, len(records), chunk):
            for record, sample, error in pool.map(attempt, records[start : start + chunk]):
                bar.update()
                if error is not None:
                    if not skip_bad:
                        bar.close()
                        raise DataError(
                            error.path,
                            f"{error.problem} (set data.skip_bad=true to skip such images)",
                        ) from error
                    summary.add(Problem(record.id, str(error), _failure_kind(error), True))
                    continue
                summary.rectangles += int(sample.grasps.shape[0])
                summary.skipped_rectangles += int(sample.skipped)
                size = "x".join(str(v) for v in sample.depth.shape)
                summary.frame_sizes[size] = summary.frame_sizes.get(size, 0) + 1
                if keep is not None:
                    keep(record, sample)
                kept.append(record)
    bar.close()
    return kept


def _failure_kind(error: DataError) -> str:
    if error.problem.startswith("no positive rectangle"):
        return "no positive rectangle"
    if "centre outside the" in error.problem:
        return "rectangle outside the frame"
    if "shape" in error.problem and "!=" in error.problem:
        return "image sizes differ"
    return "unreadable file"
