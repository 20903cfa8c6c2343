"""What an evaluation run leaves behind, as types: ``metrics.json`` and ``per_image.csv``.

One home for the schema: evaluation writes an ``EvaluationResult``, the report and the tests read
one back with ``read_result`` (which names the file and the key when something is wrong). A result
states its data source, the number of images and a Wilson 95 % interval for its accuracy, how its
checkpoint was selected, and where the per-image outcomes are, so two runs can be compared on the
same images with a paired test (``vergnet.stats.paired_comparison``).

``schema_version`` 1 is the first wave's ``metrics.json`` (no interval, no selection, no source):
it still reads, with those fields derived or marked unknown.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from vergnet.io import atomic_write_text
from vergnet.stats import wilson_interval

SCHEMA_VERSION = 2
METRICS_FILE = "metrics.json"
PER_IMAGE_FILE = "per_image.csv"
PER_IMAGE_FIELDS = (
    "id",
    "success",
    "best_iou",
    "angle_error_deg",
    "score",
    "x",
    "y",
    "angle",
    "opening",
    "jaw",
    "num_targets",
)
# How the checkpoint that produced a number was chosen.
SELECTIONS = ("val", "test", "last", "init", "unknown")


class ResultError(ValueError):
    """A metrics.json / per_image.csv that cannot be read as a result; names the file."""

    def __init__(self, path: str | Path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")


@dataclass
class EvaluationResult:
    """The content of ``metrics.json``. Accuracies are fractions in [0, 1].

    ``data`` is the DataModule's ``describe()`` (format, source, root, synthetic parameters,
    crop / resize rules, split, summary with counted problems); ``lowlight`` the *effective*
    low-light condition of the evaluated images (an offline copy's manifest included).
    ``checkpoint_selection`` says how the checkpoint was chosen ("val": best on a validation set
    carved from the training side; "test": the validation set WAS the test set, so the number is
    optimistic; "last", "init", "unknown"); ``warnings`` lists what a reader must know.
    """

    model: str
    split: str
    num_images: int
    num_successes: int
    grasp_accuracy: float
    iou_threshold: float
    angle_threshold: float
    top_k: int
    accuracy_ci95: tuple[float, float] = (0.0, 1.0)
    grid: dict = field(default_factory=dict)  # iou_thresholds, angle_thresholds, accuracy, flat
    decode: dict = field(default_factory=dict)
    crop_mode: str = ""
    modality: str = ""
    lowlight: dict = field(default_factory=dict)
    enhancement_trained: bool = False
    training: dict = field(default_factory=dict)  # loss (kind, reduction, λ, μ), exposure_level
    data: dict = field(default_factory=dict)
    num_parameters: int = 0
    inference_ms_per_image: float = float("nan")
    inference_timing: dict = field(default_factory=dict)  # median, iqr, repeats, threads, device
    inference_device: str = "cpu"
    checkpoint: str = ""
    checkpoint_selection: str = "unknown"
    val_images: int | None = None
    val_grasp_accuracy: float | None = None
    seed: int | None = None
    experiment: str | None = None
    tags: list = field(default_factory=list)
    train_time_s: float | None = None
    overrides: list = field(default_factory=list)  # the command line's Hydra overrides
    per_image_file: str = PER_IMAGE_FILE
    warnings: list = field(default_factory=list)
    schema_version: int = SCHEMA_VERSION
    extra: dict = field(default_factory=dict)  # anything else a caller records

    def __post_init__(self) -> None:
        if self.checkpoint_selection not in SELECTIONS:
            raise ValueError(
                f"checkpoint_selection must be one of {SELECTIONS}, got {self.checkpoint_selection!r}"
            )
        if not 0 <= self.num_successes <= self.num_images:
            raise ValueError(
                f"num_successes={self.num_successes} must be in [0, num_images={self.num_images}]"
            )
        self.accuracy_ci95 = tuple(float(v) for v in self.accuracy_ci95)

    @classmethod
    def from_counts(cls, successes: int, n: int, **kwargs) -> EvaluationResult:
        """Accuracy and its Wilson 95 % interval from the counts."""
        return cls(
            num_images=n,
            num_successes=successes,
            grasp_accuracy=successes / n if n else 0.0,
            accuracy_ci95=wilson_interval(successes, n),
            **kwargs,
        )

    @property
    def selected_on_test(self) -> bool:
        return self.checkpoint_selection == "test"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["accuracy_ci95"] = list(self.accuracy_ci95)
        return d

    def write(self, out_dir: str | Path) -> Path:
        """Write ``<out_dir>/metrics.json`` atomically; returns its path."""
        path = Path(out_dir) / METRICS_FILE
        atomic_write_text(path, json.dumps(_finite(self.to_dict()), indent=2))
        return path


def _finite(value):
    """JSON has no NaN: non-finite floats become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


_KNOWN = {f.name for f in fields(EvaluationResult)}
_REQUIRED = ("model", "grasp_accuracy", "iou_threshold", "angle_threshold")


def result_from_dict(raw: dict, where: str | Path = "<dict>") -> EvaluationResult:
    """An ``EvaluationResult`` from parsed JSON, reading schema 1 files too."""
    if not isinstance(raw, dict):
        raise ResultError(where, f"expected a JSON object, got {type(raw).__name__}")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise ResultError(where, f"not a vergnet metrics.json: missing {missing}")
    raw = dict(raw)
    version = int(raw.get("schema_version", 1))
    if version > SCHEMA_VERSION:
        raise ResultError(
            where, f"schema_version {version} is newer than this code ({SCHEMA_VERSION})"
        )
    if version == 1:  # first wave: no counts, no interval, no selection
        n = int(raw.get("num_images", 0))
        raw["num_successes"] = int(round(float(raw["grasp_accuracy"]) * n))
        raw["accuracy_ci95"] = wilson_interval(raw["num_successes"], n)
        raw.setdefault("split", "test")
        raw.setdefault("top_k", 1)
        raw["schema_version"] = SCHEMA_VERSION
    extra = {k: raw.pop(k) for k in list(raw) if k not in _KNOWN}
    raw.setdefault("extra", {}).update(extra)
    for key in ("inference_ms_per_image",):
        if raw.get(key) is None:
            raw[key] = float("nan")
    try:
        return EvaluationResult(**raw)
    except (TypeError, ValueError) as err:
        raise ResultError(where, str(err)) from err


def read_result(path: str | Path) -> EvaluationResult:
    """Read a ``metrics.json`` (a file or a run directory holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS_FILE
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError as err:
        raise ResultError(path, "no such file") from err
    except json.JSONDecodeError as err:
        raise ResultError(path, f"not valid JSON ({err.msg}, line {err.lineno})") from err
    return result_from_dict(raw, path)


# --------------------------------------------------------------------------------------------
# Per-image outcomes


def write_per_image(out_dir: str | Path, rows: list[dict]) -> Path:
    """``<out_dir>/per_image.csv``, one row per image (``PER_IMAGE_FIELDS``), atomically."""
    import io

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(PER_IMAGE_FIELDS), extrasaction="raise")
    writer.writeheader()
    writer.writerows(rows)
    path = Path(out_dir) / PER_IMAGE_FILE
    atomic_write_text(path, buffer.getvalue())
    return path


def read_per_image(path: str | Path) -> dict[str, bool]:
    """``{image id: success}`` from a ``per_image.csv`` (or the run directory holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / PER_IMAGE_FILE
    if not path.is_file():
        raise ResultError(path, "no such file (per-image outcomes are needed for paired tests)")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if not reader.fieldnames or not {"id", "success"} <= set(reader.fieldnames):
            raise ResultError(path, f"needs columns id and success, has {reader.fieldnames}")
        out: dict[str, bool] = {}
        for line, row in enumerate(reader, start=2):
            if row["id"] in out:
                raise ResultError(path, f"line {line}: image id {row['id']!r} appears twice")
            if row["success"] not in ("0", "1"):
                raise ResultError(
                    path, f"line {line}: success must be 0 or 1, got {row['success']!r}"
                )
            out[row["id"]] = row["success"] == "1"
    return out


def paired_outcomes(
    a: dict[str, bool], b: dict[str, bool], where: str = ""
) -> tuple[list[str], list[bool], list[bool]]:
    """The two runs' outcomes on the same images (sorted ids); an error if the image sets differ."""
    if set(a) != set(b):
        only_a, only_b = sorted(set(a) - set(b)), sorted(set(b) - set(a))
        raise ValueError(
            f"{where}paired comparison needs the same test images: {len(only_a)} only in the first "
            f"run (e.g. {only_a[:3]}), {len(only_b)} only in the second (e.g. {only_b[:3]})"
        )
    ids = sorted(a)
    return ids, [a[i] for i in ids], [b[i] for i in ids]
