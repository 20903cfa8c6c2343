"""summary.json: the counts, rates and Wilson intervals of a finished run (schema version 1).

Keys (the report reads them; more may be added, none renamed): ``kind`` "vergnet-sim-summary",
``schema_version``, ``complete`` (true: written atomically after the last trial), ``model``,
``checkpoint``, ``modality``, ``enhancement_trained``, ``trained_on``, ``scene``, ``objects``,
``num_objects``, ``trials_per_object``, ``lowlight`` (the node, ``how`` and the measured
``mean_intensity``), ``num_trials``, ``num_successes``, ``success_rate``, ``success_ci95``,
``per_object``, ``failures`` (no_grasp, collision, missed, slipped), ``clutter`` (null or scenes,
cleared, clearance_rate, clearance_ci95, grasp_attempts, grasp_successes), ``time_per_trial_s``
(render, network, physics, total: means over trials), ``settings``, ``seed``, ``results_file``,
``code_version``, and ``timings_file``. In clutter a "trial" is one grasp attempt, and ``success_rate`` is the grasp
success rate over attempts.
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

from vergnet.sim.grasping import REASONS
from vergnet.stats import wilson_interval

KIND = "vergnet-sim-summary"
SCHEMA_VERSION = 1
RESULTS_FILE = "results.jsonl"
TIMINGS_FILE = "timings.jsonl"
SUMMARY_FILE = "summary.json"


def _rate(successes: int, n: int) -> dict:
    low, high = wilson_interval(successes, n)
    return {
        "trials": n,
        "successes": successes,
        "success_rate": successes / n if n else 0.0,
        "success_ci95": [low, high],
    }


def code_version(root: Path) -> str:
    """``git describe --always --dirty`` of the checkout, or "" outside git."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=root, capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def summarize(records: list[dict], header: dict, timings: list[dict]) -> dict:
    """The summary of ``records`` (results.jsonl lines) and their ``timings`` (timings.jsonl
    lines: trial_key, attempt, time_s) with ``header``'s run description (model, checkpoint,
    modality, enhancement_trained, trained_on, scene, objects, num_objects, trials_per_object,
    lowlight, settings, seed, code_version)."""
    n = len(records)
    wins = sum(bool(r["success"]) for r in records)
    overall = _rate(wins, n)
    per_object: dict[str, list[int]] = {}
    for r in records:
        key = str(r.get("object_id")) if r.get("object_id") is not None else "none"
        entry = per_object.setdefault(key, [0, 0])
        entry[0] += bool(r["success"])
        entry[1] += 1
    reasons = Counter(r["failure"] for r in records if not r["success"])
    unknown = set(reasons) - set(REASONS)
    if unknown:
        raise ValueError(f"records hold unknown failure reasons {sorted(unknown)}")
    clutter = None
    if header["scene"] == "clutter":
        scenes = {}
        for r in records:
            scenes[r["scene_key"]] = bool(r["clutter"]["cleared"])
        cleared = sum(scenes.values())
        low, high = wilson_interval(cleared, len(scenes))
        clutter = {
            "scenes": len(scenes),
            "cleared": cleared,
            "clearance_rate": cleared / len(scenes) if scenes else 0.0,
            "clearance_ci95": [low, high],
            "grasp_attempts": n,
            "grasp_successes": wins,
            "objects": sum(r["clutter"]["objects"] for r in records if r["attempt"] == 0),
            "removed": sum(r["clutter"]["removed"] for r in records if r["attempt"] == 0),
        }
    times = {
        key: (sum(t["time_s"][key] for t in timings) / len(timings) if timings else 0.0)
        for key in ("render", "network", "physics", "total")
    }
    lowlight = dict(header["lowlight"])
    lowlight["mean_intensity"] = (
        sum(r["mean_intensity"] for r in records) / n if n else None
    )  # the effective darkness: mean camera RGB in [0, 1] over the frames the network saw
    return {
        "kind": KIND,
        "schema_version": SCHEMA_VERSION,
        "complete": True,
        "model": header["model"],
        "checkpoint": header["checkpoint"],
        "modality": header["modality"],
        "enhancement_trained": header["enhancement_trained"],
        "trained_on": header["trained_on"],
        "scene": header["scene"],
        "objects": header["objects"],
        "num_objects": header["num_objects"],
        "trials_per_object": header["trials_per_object"],
        "lowlight": lowlight,
        "num_trials": n,
        "num_successes": wins,
        "success_rate": overall["success_rate"],
        "success_ci95": overall["success_ci95"],
        "per_object": {k: _rate(s, t) for k, (s, t) in per_object.items()},
        "failures": {reason: reasons.get(reason, 0) for reason in REASONS},
        "clutter": clutter,
        "pairable_trials": sum(bool(r["pairable"]) for r in records),
        "time_per_trial_s": times,
        "settings": header["settings"],
        "seed": header["seed"],
        "results_file": RESULTS_FILE,
        "timings_file": TIMINGS_FILE,
        "code_version": header["code_version"],
    }


def read_results(path: Path) -> list[dict]:
    """The records of a results.jsonl (a partial last line, from an interrupted run, is dropped)."""
    records = []
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            if number == len(lines):
                break  # cut off mid-write
            raise ValueError(f"{path}: line {number} is not JSON") from None
    return records


def paired_outcomes(a: list[dict], b: list[dict]) -> tuple[list[bool], list[bool], list[str]]:
    """Outcomes of two runs on the same pairable trials, matched by ``trial_key`` (for
    ``vergnet.stats.paired_comparison``) -> (a's, b's, keys). Raises ValueError when the runs
    used different seeds for a key."""
    index_b = {r["trial_key"]: r for r in b if r.get("pairable")}
    out_a, out_b, keys = [], [], []
    for r in a:
        if not r.get("pairable") or r["trial_key"] not in index_b:
            continue
        other = index_b[r["trial_key"]]
        if other["seed"] != r["seed"]:
            raise ValueError(
                f"trial {r['trial_key']}: seeds differ ({r['seed']} vs {other['seed']}): "
                "the scenes are not the same"
            )
        out_a.append(bool(r["success"]))
        out_b.append(bool(other["success"]))
        keys.append(r["trial_key"])
    return out_a, out_b, keys
