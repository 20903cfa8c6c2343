"""Robot experiment in simulation: success tables beside the paper's Sec. IV-E, paired tests,
failure reasons, and success rate vs low light.

- ``table_robot``: model (rows) x low-light condition (columns), single-object and clutter scenes
  in separate tables (and per object set and simulation settings); success % with its Wilson
  interval and n trials (mean ± std (n seeds) over several runs); clutter adds the clearance
  rate (scenes cleared); the single-object table carries the paper's real-robot numbers beside
  its VERGNet and GR-ConvNet rows.
- ``table_robot_paired``: each pair of models on the same trial keys (the same scene for the same
  key), per seed and pooled: exact McNemar + Newcombe interval (``paired``).
- ``table_robot_failures``: per simulated run, the failure reasons as counts and % of trials.
- ``paper_robot_table``: the paper's Sec. IV-E numbers alone, with what they rest on.
"""

from __future__ import annotations

import json

from vergnet.report.cells import Cell, Table, slug, unique_names
from vergnet.report.keys import MODEL_LABELS, variant_labels, variant_sort
from vergnet.report.paired import PAIR_CSV_HEADER, PAIR_HEADER, pair_by_seed, seed_pair_rows
from vergnet.report.paper import PAPER_ROBOT, PAPER_ROBOT_SETUP
from vergnet.report.paper import PAPER_ROBOT_GRASPS_PER_OBJECT as GRASPS
from vergnet.report.paper import PAPER_ROBOT_OBJECTS as OBJECTS
from vergnet.report.robot_collect import FAILURES, SimRun, condition_text
from vergnet.stats import wilson_interval

SCENE_LABELS = {"single": "single object", "clutter": "clutter"}
PAPER_COLUMN = "published (paper, real robot)"


def _groups(sims: list[SimRun]) -> list[tuple[tuple, list[SimRun]]]:
    """Runs by (scene, objects, settings text); the text names only the settings (flattened
    ``a.b`` keys) that differ between groups, or is "" when every run agrees."""
    groups: dict[tuple, list[SimRun]] = {}
    for s in sims:
        groups.setdefault(s.group(), []).append(s)
    flat = {g[2]: _flatten(json.loads(g[2])) for g in groups}
    keys = sorted({k for f in flat.values() for k in f})
    varying = [k for k in keys if len({json.dumps(f.get(k)) for f in flat.values()}) > 1]
    named = {}
    for g, rs in groups.items():
        f = flat[g[2]]
        named[(g[0], g[1], ", ".join(f"{k}={json.dumps(f.get(k))}" for k in varying))] = rs
    order = {"single": 0, "clutter": 1}
    return sorted(named.items(), key=lambda kv: (order.get(kv[0][0], 2), kv[0][1], kv[0][2]))


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _row_labels(v: tuple) -> list[str]:
    return [*variant_labels(v[:3]), v[3]]


def _row_name(v: tuple) -> str:
    """ "VERGNet RGB-D +B_FE (trained on ...)": the training data tells apart checkpoints of one
    architecture (e.g. the simulated set against the 2-D synthetic set)."""
    return " ".join(variant_labels(v[:3])[:2]) + (" +B_FE" if v[2] else "") + f" ({v[3]})"


def _is_paper_row(v: tuple) -> bool:
    return v[0] in PAPER_ROBOT and v[1] == "rgbd"


def _settings_text(varying: str) -> str:
    if not varying:
        return "the same simulation settings for every run (summary.json: settings)"
    return f"simulation settings {varying}"


def _caption(group: tuple, rs: list[SimRun], note: str | None) -> str:
    scene, objects, settings = group
    if scene == "clutter":
        scenes = sorted({(s.summary.get("clutter") or {}).get("scenes") for s in rs} - {None})
        sizes = "; ".join(f"{n} scenes" for n in scenes)
    else:
        counts = sorted(
            {(s.summary.get("num_objects"), s.summary.get("trials_per_object")) for s in rs}
        )
        sizes = "; ".join(f"{o} objects × {t} trials" for o, t in counts if o is not None)
    parts = [
        f"Source: simulation (pybullet), {SCENE_LABELS.get(scene, scene)} scenes, {objects} objects",
        sizes or "object / trial counts not recorded",
    ]
    if note:
        parts.append(note)
    parts.append(_settings_text(settings))
    text = ", ".join(parts) + "."
    text += (
        " Success: num_successes of num_trials (summary.json); cells: success % [Wilson 95 %"
        " interval] (n trials), or mean ± sample std (n seeds) over several simulated runs."
    )
    if scene == "clutter":
        text += " cleared: scenes emptied of every object, of all scenes (clearance rate)."
    return text


def _time_note(rs: list[SimRun]) -> str | None:
    parts = {}
    for key in ("render", "network", "physics", "total"):
        values = [
            float(s.summary["time_per_trial_s"][key])
            for s in rs
            if isinstance(s.summary.get("time_per_trial_s"), dict)
            and isinstance(s.summary["time_per_trial_s"].get(key), (int, float))
        ]
        if values:
            parts[key] = sum(values) / len(values)
    if not parts:
        return None
    return "Time per trial (s, mean over runs, indicative): " + ", ".join(
        f"{k} {v:.2f}" for k, v in parts.items()
    )


def table_robot(sims: list[SimRun], note: str | None = None) -> list[Table]:
    """Success (and clearance) per model variant x low-light condition, one table per group."""
    tables = []
    for group, rs in _groups(sims):
        scene = group[0]
        conditions = sorted({s.condition() for s in rs})
        variants = sorted({s.variant() for s in rs}, key=lambda v: (variant_sort(v[:3]), v[3]))
        success = {(v, c): Cell.accuracy() for v in variants for c in conditions}
        cleared = {(v, c): Cell.accuracy() for v in variants for c in conditions}
        for s in rs:
            k = (s.variant(), s.condition())
            success[k].add(s.summary["num_successes"], s.summary["num_trials"], s.seed)
            if scene == "clutter":
                cl = s.summary["clutter"]
                cleared[k].add(cl["cleared"], cl["scenes"], s.seed)
        header = ["model", "modality", "B_FE", "trained on"]
        for c in conditions:
            header += (
                [condition_text(c)]
                if scene != "clutter"
                else [
                    f"{condition_text(c)} success",
                    f"{condition_text(c)} cleared",
                ]
            )
        if scene == "single":
            header.append(PAPER_COLUMN)
        rows = []
        for v in variants:
            row = _row_labels(v)
            for c in conditions:
                row += [success[v, c]] + ([cleared[v, c]] if scene == "clutter" else [])
            if scene == "single":
                row.append(Cell([PAPER_ROBOT[v[0]]]) if _is_paper_row(v) else None)
            rows.append(row)
        notes = []
        if scene == "single":
            notes.append(
                f"{PAPER_COLUMN}: {PAPER_ROBOT_SETUP}. A different experiment (real objects, real "
                "low light): set beside the simulation for orientation, not as a replication."
            )
        time_note = _time_note(rs)
        if time_note:
            notes.append(time_note)
        data = {
            "columns": [condition_text(c) for c in conditions],
            "series": {_row_name(v): [success[v, c] for c in conditions] for v in variants},
            "setting_text": _settings_text(group[2]),
        }
        title = (
            f"Robot grasping in simulation — {SCENE_LABELS.get(scene, scene)}, {group[1]} objects"
        )
        name = slug("robot", scene, group[1])
        tables.append(Table(name, title, _caption(group, rs, note), header, rows, data, notes))
    return unique_names(tables)


def table_robot_paired(sims: list[SimRun], note: str | None = None) -> list[Table]:
    """Every pair of models in a table, per condition: paired on the trial keys, seed by seed."""
    tables = []
    for group, rs in _groups(sims):
        conditions = sorted({s.condition() for s in rs})
        variants = sorted({s.variant() for s in rs}, key=lambda v: (variant_sort(v[:3]), v[3]))
        rows, raw = [], []
        for c in conditions:
            for i, va in enumerate(variants):
                for vb in variants[i + 1 :]:
                    ra = [s for s in rs if s.variant() == va and s.condition() == c]
                    rb = [s for s in rs if s.variant() == vb and s.condition() == c]
                    if not ra or not rb:
                        continue
                    pairs = pair_by_seed(
                        rb,
                        ra,
                        lambda s: s.trials(),
                        lambda s: s.seed,
                        lambda s: str(s.results_path),
                    )
                    head = [condition_text(c), _row_name(va), _row_name(vb)]
                    shown, csv_rows = seed_pair_rows(head, pairs, "no simulation seed in both")
                    rows += shown
                    raw += csv_rows
        if not rows:
            continue
        header = ["condition", "A", "B", *PAIR_HEADER]
        caption = _caption(group, rs, note) + (
            " Paired tests on the same trial keys (the same scene for the same key): exact McNemar"
            " on the discordant trials, B − A with Newcombe's 95 % interval; pooled: discordant"
            " counts summed over the simulation seeds (stratified exact McNemar)."
        )
        if group[0] == "clutter":
            caption += (
                " Clutter: n counts the first attempt of each scene (pairable); later attempts"
                " depend on what the model grasped before and are not paired."
            )
        title = (
            f"Robot grasping in simulation, paired tests — {SCENE_LABELS.get(group[0], group[0])}, "
            f"{group[1]} objects"
        )
        csv = (["condition", "A", "B", *PAIR_CSV_HEADER], raw)
        data = {"setting_text": _settings_text(group[2])}
        name = slug("robot_paired", group[0], group[1])
        tables.append(Table(name, title, caption, header, rows, data, csv=csv))
    return unique_names(tables)


def table_robot_failures(sims: list[SimRun]) -> Table:
    """Per simulated run: trials, successes and each failure reason (count, % of trials)."""
    rows, raw = [], []
    order = sorted(
        sims, key=lambda s: (s.group(), variant_sort(s.variant()[:3]), s.condition(), str(s.seed))
    )
    for s in order:
        n = s.summary["num_trials"]
        failures = s.summary.get("failures") or {}
        counts = [int(failures.get(k, 0) or 0) for k in FAILURES]
        other = n - s.summary["num_successes"] - sum(counts)
        head = [
            SCENE_LABELS.get(s.scene, s.scene),
            s.summary["objects"],
            _row_name(s.variant()),
            condition_text(s.condition()),
            "–" if s.seed is None else str(s.seed),
        ]
        pct = [f"{k} ({100 * k / n:.1f} %)" if n else str(k) for k in [*counts, other]]
        rows.append([*head, str(n), str(s.summary["num_successes"]), *pct, str(s.run_dir)])
        raw.append([*head, n, s.summary["num_successes"], *counts, other, str(s.run_dir)])
    header = ["scene", "objects", "model", "condition", "seed", "trials", "successes"]
    header += [*FAILURES, "unexplained", "folder"]
    caption = (
        "Why simulated grasps failed (summary.json failures): count (% of trials). unexplained:"
        " trials neither successful nor given a reason (should be 0)."
    )
    return Table(
        "robot_failures",
        "Robot grasping in simulation — failure reasons",
        caption,
        header,
        rows,
        csv=(header, raw),
    )


def paper_robot_table() -> Table:
    """Sec. IV-E: the success rates and what stands behind them."""
    n = OBJECTS * GRASPS
    rows = []
    for model, rate in PAPER_ROBOT.items():
        k = round(rate / 100 * n)
        lo, hi = wilson_interval(k, n)
        rows.append(
            [MODEL_LABELS[model], Cell([rate]), str(n), f"[{100 * lo:.1f}, {100 * hi:.1f}]"]
        )
    return Table(
        "paper_robot",
        "Published (paper): real-robot grasping (Sec. IV-E)",
        f"Source: published (paper), Sec. IV-E; {PAPER_ROBOT_SETUP}. The interval is ours, "
        f"approximate: Wilson 95 % for the nearest whole count of n = {n} grasps (the paper "
        "gives no interval).",
        ["model", "success %", "grasps", "≈ 95 % interval"],
        rows,
    )
