"""Simulated robot runs: reading ``summary.json`` (kind ``vergnet-sim-summary``) and its trials.

The simulation helper writes, per simulated run folder, ``summary.json`` (model, checkpoint,
modality, B_FE, the training data, scene single | clutter, objects test | train, low-light
condition and how it was made, trial counts, success rate and interval, per-object counts, failure
reasons, clutter clearance, time per trial, settings, seed) and ``results.jsonl``: one JSON object
per trial with ``trial_key`` (the same scene for the same key, across models), ``success`` and
``failure``. A summary without ``"complete": true`` (a run still going or cut off) is counted and
left out; other files called summary.json (another ``kind``) are ignored and counted.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from vergnet.report.collect import find_files
from vergnet.report.keys import condition_key_of, condition_label, data_source, dataset_label
from vergnet.results import ResultError

log = logging.getLogger(__name__)

SUMMARY_FILE = "summary.json"
SUMMARY_KIND = "vergnet-sim-summary"
SUMMARY_VERSION = 1
SCENES = ("single", "clutter")
FAILURES = ("no_grasp", "collision", "missed", "slipped")
HOW_LABELS = {"image_model": "image model", "dim_scene": "dimmed scene"}
REQUIRED = {
    "model": str,
    "modality": str,
    "enhancement_trained": bool,
    "scene": str,
    "objects": str,
    "lowlight": dict,
    "num_trials": int,
    "num_successes": int,
}


@dataclass(eq=False)
class SimRun:
    """One simulated run: its summary.json content and where it was read."""

    summary: dict
    path: Path
    _trials: dict | None = field(default=None, repr=False)

    @property
    def run_dir(self) -> Path:
        return self.path.parent

    @property
    def results_path(self) -> Path:
        return self.run_dir / str(self.summary.get("results_file") or "results.jsonl")

    @property
    def model(self) -> str:
        return self.summary["model"]

    @property
    def seed(self):
        return self.summary.get("seed")

    @property
    def scene(self) -> str:
        return self.summary["scene"]

    def trials(self) -> dict[str, bool]:
        """``{trial_key: success}`` from results.jsonl (read once); ResultError naming the line."""
        if self._trials is None:
            self._trials = read_trials(self.results_path, self.summary["num_trials"])
        return self._trials

    def variant(self) -> tuple:
        """(model, modality, B_FE, trained-on label): a table row."""
        s = self.summary
        return (s["model"], s["modality"], bool(s["enhancement_trained"]), trained_on_label(s))

    def condition(self) -> tuple:
        """(low-light condition key, how it was made): a table column."""
        ll = self.summary["lowlight"]
        return (condition_key_of(ll), str(ll.get("how") or "unrecorded"))

    def group(self) -> tuple:
        """(scene, objects, settings): the trials that may share a table. The settings are the
        simulation's (camera, gripper, physics, world, motion, ...) without what a table shows
        anyway: the protocol's counts and how the low light was made (a column)."""
        s = self.summary
        return (s["scene"], s["objects"], json.dumps(comparable_settings(s), sort_keys=True))


def comparable_settings(summary: dict) -> dict:
    """``summary["settings"]`` less ``protocol`` (object and trial counts, workers) and
    ``lighting.how`` (the condition column): runs that agree on the rest may share a table."""
    settings = {k: v for k, v in (summary.get("settings") or {}).items() if k != "protocol"}
    if isinstance(settings.get("lighting"), dict):
        settings["lighting"] = {k: v for k, v in settings["lighting"].items() if k != "how"}
    return settings


def trained_on_label(summary: dict) -> str:
    """ "simulated (Jacquard format)", "synthetic (Cornell format)", "Cornell"; "no training"
    for a network-free detector (detector=depth_blob records ``trained_on: null``)."""
    if summary.get("trained_on") is None and summary.get("checkpoint") is None:
        return "no training"
    t = summary.get("trained_on") or {}
    if not isinstance(t, dict) or "format" not in t:
        return str(t.get("name", "unrecorded")) if isinstance(t, dict) else str(t)
    return dataset_label((t["format"], data_source(t)))


def condition_text(key: tuple) -> str:
    """ "g=1.5 (image model)"."""
    cond, how = key
    return f"{condition_label(cond)} ({HOW_LABELS.get(how, how)})"


def _problem(s) -> str | None:
    if not isinstance(s, dict):
        return f"expected a JSON object, got {type(s).__name__}"
    if int(s.get("schema_version", 1)) > SUMMARY_VERSION:
        return f"schema_version {s['schema_version']} is newer than this code ({SUMMARY_VERSION})"
    for key, kind in REQUIRED.items():
        if key not in s:
            return f"missing key {key!r}"
        value = s[key]
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            return f"{key!r} has type {type(value).__name__}, expected {kind.__name__}"
    if s["scene"] not in SCENES:
        return f"scene={s['scene']!r} is not single | clutter"
    if not 0 <= s["num_successes"] <= s["num_trials"]:
        return f"num_successes={s['num_successes']} is not in [0, num_trials={s['num_trials']}]"
    mode = s["lowlight"].get("mode", "gamma")
    if mode not in ("none", "gamma", "physical"):
        return f"lowlight.mode={mode!r} is not none | gamma | physical"
    if mode == "gamma" and not isinstance(s["lowlight"].get("gamma"), (int, float)):
        return "lowlight.gamma is missing or not a number"
    clutter = s.get("clutter")
    if s["scene"] == "clutter" and not isinstance(clutter, dict):
        return "scene is clutter but 'clutter' is not an object"
    if isinstance(clutter, dict):
        for key in ("scenes", "cleared"):
            if not isinstance(clutter.get(key), int):
                return f"clutter.{key} is missing or not an int"
        if not 0 <= clutter["cleared"] <= clutter["scenes"]:
            return "clutter.cleared is not in [0, clutter.scenes]"
    return None


class SimCollection(list):
    """A ``list[SimRun]``; ``skipped`` (path, reason) of bad files, ``incomplete`` and
    ``ignored`` (paths of summaries not complete, and of summary.json files of another kind)."""

    def __init__(self, items=(), skipped=None, incomplete=None, ignored=None) -> None:
        super().__init__(items)
        self.skipped: list[tuple[Path, str]] = list(skipped or [])
        self.incomplete: list[Path] = list(incomplete or [])
        self.ignored: list[Path] = list(ignored or [])


def collect_sim(paths: Iterable[str | Path], skip_bad: bool = False) -> SimCollection:
    """Every complete vergnet-sim-summary under ``paths``; bad ones raise (or, with
    ``skip_bad``, are listed in ``.skipped``), incomplete ones are counted in ``.incomplete``."""
    out = SimCollection()
    for f in find_files(paths, SUMMARY_FILE):
        try:
            s = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            problem = f"not readable JSON ({err})"
        else:
            if not isinstance(s, dict) or s.get("kind") != SUMMARY_KIND:
                out.ignored.append(f)
                continue
            if s.get("complete") is not True:
                out.incomplete.append(f)
                continue
            problem = _problem(s)
            if problem is None:
                out.append(SimRun(s, f))
                continue
        if not skip_bad:
            raise ResultError(f, f"not a usable {SUMMARY_KIND}: {problem}")
        log.warning(f"skipped {f}: {problem}")
        out.skipped.append((f, problem))
    return out


def read_trials(path: Path, expected: int | None = None) -> dict[str, bool]:
    """``{trial_key: success}`` of the pairable trials of a results.jsonl (every single-object
    trial; of a clutter scene only the first attempt, ``pairable: true``: later attempts depend on
    what the model did before); ResultError naming the file and line. ``expected`` is checked
    against all trials."""
    if not path.is_file():
        raise ResultError(path, "no such file (per-trial outcomes are needed for paired tests)")
    out: dict[str, bool] = {}
    keys: set[str] = set()
    seen = 0
    with open(path, encoding="utf-8") as f:
        for line_no, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as err:
                raise ResultError(path, f"line {line_no}: not valid JSON ({err.msg})") from err
            if not isinstance(rec, dict) or "trial_key" not in rec:
                raise ResultError(path, f"line {line_no}: no trial_key")
            if not isinstance(rec.get("success"), bool):
                raise ResultError(path, f"line {line_no}: success must be true or false")
            key = str(rec["trial_key"])
            if key in keys:
                raise ResultError(path, f"line {line_no}: trial_key {key!r} appears twice")
            keys.add(key)
            seen += 1
            if rec.get("pairable", True):
                out[key] = rec["success"]
    if expected is not None and seen != expected:
        raise ResultError(path, f"holds {seen} trials, summary.json says num_trials={expected}")
    return out
