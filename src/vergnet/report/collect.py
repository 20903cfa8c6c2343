"""Finding and reading evaluation results: every ``metrics.json`` under run / multirun folders.

A single run (``logs/train/runs/<dir>/``), a multirun (``logs/train/multiruns/<dir>/<n>/``) and any
mixture of them read the same way: each ``metrics.json`` found (recursively) is one ``Run``, read
through ``vergnet.results.read_result`` (the one schema home; schema 1 files still read), with
its ``per_image.csv`` next to it for paired tests. What the tables do with a run depends only on
its content (see ``keys``), never on the folder it sits in.

Also here: the notes a table prints about its runs (warnings, latency provenance).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from vergnet.results import METRICS_FILE, EvaluationResult, ResultError, read_per_image, read_result

log = logging.getLogger(__name__)


@dataclass(eq=False)
class Run:
    """One evaluation result and where it was read from; reads like its ``EvaluationResult``."""

    result: EvaluationResult
    metrics_path: Path
    _outcomes: dict | None = field(default=None, repr=False)

    def __getattr__(self, name: str):
        if name.startswith("_") or name == "result":  # not set yet (copy, unpickling)
            raise AttributeError(name)
        return getattr(self.result, name)

    @property
    def run_dir(self) -> Path:
        return self.metrics_path.parent

    @property
    def per_image_path(self) -> Path:
        return self.run_dir / (self.result.per_image_file or "per_image.csv")

    def outcomes(self) -> dict[str, bool]:
        """``{image id: success}`` from per_image.csv (read once); ResultError when missing."""
        if self._outcomes is None:
            self._outcomes = read_per_image(self.per_image_path)
        return self._outcomes

    @property
    def latency_ms(self) -> float | None:
        """ms / image: the timing's median when recorded, else ``inference_ms_per_image``."""
        timing = self.result.inference_timing or {}
        value = timing.get("median", self.result.inference_ms_per_image)
        if value is None or not isinstance(value, (int, float)) or math.isnan(float(value)):
            return None
        return float(value)

    @property
    def latency_device(self) -> str:
        timing = self.result.inference_timing or {}
        return str(timing.get("device") or self.result.inference_device or "?")


class MetricsCollection(list):
    """A ``list[Run]``; ``skipped`` holds ``(path, reason)`` of the files that could not be read."""

    def __init__(self, items: Iterable[Run] = (), skipped: list | None = None) -> None:
        super().__init__(items)
        self.skipped: list[tuple[Path, str]] = list(skipped or [])


def _report_problem(r: EvaluationResult) -> str | None:
    """What the tables need beyond the schema: a data format and a readable low-light condition."""
    if not 0.0 <= float(r.grasp_accuracy) <= 1.0:
        return f"grasp_accuracy={r.grasp_accuracy} is not a fraction in [0, 1]"
    if not isinstance(r.data, dict) or "format" not in r.data:
        return "missing key 'data.format'"
    if not isinstance(r.lowlight, dict):
        return f"'lowlight' has type {type(r.lowlight).__name__}"
    mode = r.lowlight.get("mode", "gamma")
    if mode not in ("none", "gamma", "physical"):
        return f"lowlight.mode={mode!r} is not none | gamma | physical"
    if mode == "gamma" and not isinstance(r.lowlight.get("gamma"), (int, float)):
        return "lowlight.gamma is missing or not a number"
    if r.grid:
        try:
            shape = (len(r.grid["iou_thresholds"]), len(r.grid["angle_thresholds"]))
            rows = [list(map(float, row)) for row in r.grid["accuracy"]]
        except (KeyError, TypeError, ValueError) as err:
            return f"grid is malformed ({err!r})"
        if (len(rows), *{len(row) for row in rows}) != shape:
            return f"grid.accuracy does not match the {shape[0]} x {shape[1]} thresholds"
        if any(not 0.0 <= v <= 1.0 for row in rows for v in row):
            return "grid.accuracy holds a value outside [0, 1]"
    return None


def load_run(path: str | Path) -> Run:
    """One metrics.json (or the run folder holding it) -> Run; ResultError naming the file."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS_FILE
    result = read_result(path)
    problem = _report_problem(result)
    if problem:
        raise ResultError(path, f"not usable for the report: {problem}")
    return Run(result, path)


def find_files(paths: Iterable[str | Path], name: str) -> list[Path]:
    """Every file called ``name`` under ``paths`` (files are taken as given), each once."""
    files, seen = [], set()
    for p in paths:
        p = Path(p).expanduser()
        if p.is_file():
            found = [p]
        elif p.is_dir():
            found = sorted(p.rglob(name))
        else:
            raise FileNotFoundError(f"runs: {p} does not exist")
        for f in found:
            if f.resolve() not in seen:
                seen.add(f.resolve())
                files.append(f)
    return files


def collect_metrics(paths: Iterable[str | Path], skip_bad: bool = False) -> MetricsCollection:
    """Every metrics.json under ``paths`` (files or directories, searched recursively), loaded.

    A file reached through two of the paths is loaded once. A malformed file raises ValueError
    naming it; with ``skip_bad=True`` it is logged and listed in ``.skipped`` instead.
    A path that does not exist raises FileNotFoundError.
    """
    runs, skipped = [], []
    for f in find_files(paths, METRICS_FILE):
        try:
            runs.append(load_run(f))
        except ResultError as err:
            if not skip_bad:
                raise
            log.warning(f"skipped {err}")
            skipped.append((f, err.problem))
    legacy = sum(not (getattr(r, "training", None) or {}) for r in runs)
    if legacy:
        log.warning(
            f"{legacy} of {len(runs)} results predate the recorded training recipe (metrics.json "
            "'training'): read as loss.reduction=mean, exposure_level=0.6 unless their overrides "
            "say otherwise (vergnet.report.keys.LEGACY_RECIPE)"
        )
    return MetricsCollection(runs, skipped)


def unique_evaluations(runs: Iterable[Run]) -> tuple[list[Run], list[Run]]:
    """(kept, dropped): one result per (checkpoint, identical evaluation settings).

    A training run writes metrics.json for its best checkpoint and ``eval.py`` may score the
    same checkpoint under the same condition again; counted twice, that one model would pass
    for two seeds. Results without a checkpoint are all kept.
    """
    kept, dropped, seen = [], [], set()
    fields_ = ("data", "lowlight", "decode", "iou_threshold", "angle_threshold", "top_k")
    for r in runs:
        if not r.checkpoint:
            kept.append(r)
            continue
        same = {k: getattr(r, k) for k in (*fields_, "crop_mode", "split", "modality")}
        key = (
            str(Path(r.checkpoint).expanduser().resolve()),
            json.dumps(same, sort_keys=True, default=str),
        )
        (dropped if key in seen else kept).append(r)
        seen.add(key)
    return kept, dropped


# ---------------------------------------------------------------------------------------------
# Notes a table prints about its runs


def warnings_note(runs: Iterable[Run]) -> str | None:
    """The runs' own ``warnings`` (e.g. "validation set of 2 images"), one line each."""
    lines = [f"- `{r.metrics_path}`: {w}" for r in runs for w in (r.warnings or [])]
    return "Warnings recorded with these results:\n" + "\n".join(lines) if lines else None


def _load_text(load) -> str:
    if isinstance(load, bool):
        return "under load" if load else "on an idle machine"
    if isinstance(load, (int, float)):
        return f"load {load:g} while timing"
    if isinstance(load, dict):
        return "load " + ", ".join(f"{k}={v}" for k, v in sorted(load.items()))
    return f"load: {load}"


def latency_note(runs: Iterable[Run]) -> str | None:
    """Where the ms/image column comes from; says so when it mixes devices."""
    runs = [r for r in runs if r.latency_ms is not None]
    if not runs:
        return None
    devices = sorted({r.latency_device for r in runs})
    parts = []
    for device in devices:
        on = [r for r in runs if r.latency_device == device]
        timings = [r.inference_timing or {} for r in on]
        threads = sorted({str(t["threads"]) for t in timings if t.get("threads") is not None})
        repeats = sorted({int(t["repeats"]) for t in timings if t.get("repeats") is not None})
        loads = sorted({_load_text(t["load"]) for t in timings if "load" in t})
        text = f"`{device}`"
        if threads:
            text += f", {'/'.join(threads)} threads"
        if repeats:
            text += f", median of {'/'.join(map(str, repeats))} repeats"
        text += ", " + ("; ".join(loads) if loads else "load during timing not recorded")
        if any(not t for t in timings):
            text += " (some runs record only the mean ms, no timing details)"
        parts.append(text)
    note = (
        "ms/image is indicative: batch 1, grasp path + decoding, after warm-up, measured on "
        + "; ".join(parts)
        + "."
    )
    if len(devices) > 1:
        note += (
            f" The column mixes {len(devices)} devices ({', '.join(devices)}): compare timings "
            "only between rows on the same device (column device)."
        )
    return note
