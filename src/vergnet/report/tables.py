"""Tables I/II (model x low-light condition), the IoU x angle threshold grid, and every run.

Rules the tables keep:

- One table per dataset (format, source, input / crop size) and per evaluation setting (crop
  mode, IoU / angle thresholds, top-k, decoding parameters, split). Numbers from different
  settings never share a cell or a table; the caption says which setting and data it is.
- A row is a model variant (model, modality, B_FE trained), a column a low-light condition.
- Each accuracy carries its statistics (``cells``): Wilson interval and n for one run,
  mean ± std (n seeds) for several, † when the checkpoint was chosen on the test split.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable

from vergnet.report.cells import Cell, Table, slug, unique_names
from vergnet.report.collect import Run, latency_note, warnings_note
from vergnet.report.keys import (
    condition_key,
    condition_label,
    condition_labels,
    dataset_key,
    dataset_label,
    g,
    setting_key,
    setting_text,
    table_caption,
    variant_key,
    variant_labels,
    variant_name,
    variant_sort,
    varying_decode_keys,
)

ACCURACY_CELLS = (
    " Cells: grasp accuracy in %; one run: [Wilson 95 % interval] (n test images); several runs"
    " (seeds) of one configuration: mean ± sample std (n seeds), per-seed values in the CSV."
)


def group(runs: Iterable[Run], key: Callable[[Run], tuple]) -> dict[tuple, list[Run]]:
    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault(key(r), []).append(r)
    return groups


def groups_by_setting(runs: list[Run], with_thresholds: bool = True) -> list[tuple]:
    """[(dataset key, setting key, runs)] sorted, one per table."""
    groups = group(runs, lambda r: (dataset_key(r), setting_key(r, with_thresholds)))
    return [
        (d, s, rs)
        for (d, s), rs in sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str))
    ]


def run_notes(runs: list[Run], latency: bool = False) -> list[str]:
    """Notes under a table: where the timings come from, and the runs' own warnings."""
    notes = [latency_note(runs) if latency else None, warnings_note(runs)]
    return [n for n in notes if n]


# ---------------------------------------------------------------------------------------------
# Table I / II: model x low-light condition


def table_models_by_gamma(runs: list[Run], note: str | None = None) -> list[Table]:
    """Grasp accuracy (%) per model variant (rows) and low-light condition (columns) + ms/image.

    One Table per (dataset, evaluation setting). ms/image is the mean of the row's runs (all
    conditions: timing does not depend on the data) on the device(s) named in the next column;
    a note under the table says how and where it was measured.
    """
    varying = varying_decode_keys(runs)
    tables = []
    for dataset, setting, rs in groups_by_setting(runs):
        conditions = sorted({condition_key(r) for r in rs})
        labels = condition_labels(conditions)
        variants = sorted({variant_key(r) for r in rs}, key=variant_sort)
        cells = {(v, c): Cell.accuracy() for v in variants for c in conditions}
        ms = {v: Cell() for v in variants}
        devices: dict[tuple, set] = {v: set() for v in variants}
        for r in rs:
            v = variant_key(r)
            cells[v, condition_key(r)].add_run(r)
            if r.latency_ms is not None:
                ms[v].values.append(r.latency_ms)
                devices[v].add(r.latency_device)
        rows = [
            [
                *variant_labels(v),
                *(cells[v, c] for c in conditions),
                ms[v],
                ", ".join(sorted(devices[v])) or "–",
            ]
            for v in variants
        ]
        header = ["model", "modality", "B_FE", *(labels[c] for c in conditions)]
        header += ["ms/image", "device"]
        caption = table_caption(dataset, setting, rs, varying, note) + ACCURACY_CELLS
        data = {
            "dataset": dataset,
            "setting": setting,
            "setting_text": setting_text(dataset, setting, varying),
            "columns": [labels[c] for c in conditions],
            "series": {variant_name(v): [cells[v, c] for c in conditions] for v in variants},
        }
        title = (
            f"Grasp accuracy by low-light condition — {dataset_label(dataset)}, {setting[0]} crop"
        )
        name = slug("accuracy_by_gamma", dataset_label(dataset), setting[0])
        tables.append(Table(name, title, caption, header, rows, data, run_notes(rs, True)))
    return unique_names(tables)


# ---------------------------------------------------------------------------------------------
# Fig. 10 / 11 as a table: IoU x angle accuracy per model and condition


def _grid_key(r: Run) -> tuple:
    return (
        tuple(float(x) for x in r.grid["iou_thresholds"]),
        tuple(float(x) for x in r.grid["angle_thresholds"]),
    )


def table_threshold_grid(runs: list[Run], note: str | None = None) -> list[Table]:
    """Rows (model, modality, B_FE, condition, IoU threshold), columns the angle thresholds.

    One Table per (dataset, setting without the headline thresholds, grid axes). Results without a
    ``grid`` entry are left out. A grid entry's count is its accuracy x the run's images (the
    metric counts each image once per threshold pair), so it gets a Wilson interval too.
    ``data["panels"]`` holds the cells for the heatmaps.
    """
    rs_all = [r for r in runs if r.grid]
    varying = varying_decode_keys(rs_all)
    groups = group(rs_all, lambda r: (dataset_key(r), setting_key(r, False), _grid_key(r)))
    tables = []
    for (dataset, setting, (ious, angles)), rs in sorted(
        groups.items(), key=lambda kv: json.dumps(kv[0], default=str)
    ):
        conditions = sorted({condition_key(r) for r in rs})
        labels = condition_labels(conditions)
        panels: dict[tuple, list[list[Cell]]] = {}
        for r in rs:
            k = (variant_key(r), condition_key(r))
            if k not in panels:
                panels[k] = [[Cell.accuracy() for _ in angles] for _ in ious]
            for i, row in enumerate(r.grid["accuracy"]):
                for a, acc in enumerate(row):
                    panels[k][i][a].add_fraction(
                        float(acc), r.num_images, r.seed, r.checkpoint_selection == "test"
                    )
        order = sorted(panels, key=lambda k: (variant_sort(k[0]), k[1]))
        rows = []
        for v, c in order:
            for i, iou in enumerate(ious):
                rows.append([*variant_labels(v), labels[c], f">{g(iou)}", *panels[v, c][i]])
        header = ["model", "modality", "B_FE", "condition", "IoU"]
        header += [f"angle<{g(a)}°" for a in angles]
        caption = table_caption(dataset, setting, rs, varying, note)
        caption += " Cells: grasp accuracy in % at each IoU / angle threshold pair;"
        caption += ACCURACY_CELLS[len(" Cells: grasp accuracy in %;") :]
        data = {
            "setting_text": setting_text(dataset, setting, varying),
            "ious": ious,
            "angles": angles,
            # (row label, column label, cells [n_iou][n_angle]) per heatmap panel
            "panels": [(variant_name(v), labels[c], panels[v, c]) for v, c in order],
        }
        title = (
            f"Accuracy over IoU × angle thresholds — {dataset_label(dataset)}, {setting[0]} crop"
        )
        name = slug("threshold_grid", dataset_label(dataset), setting[0])
        tables.append(Table(name, title, caption, header, rows, data, run_notes(rs)))
    return unique_names(tables)


# ---------------------------------------------------------------------------------------------
# Every run, one line each (what went into the tables)


def table_runs(runs: list[Run]) -> Table:
    rows = []
    for r in sorted(runs, key=lambda r: str(r.metrics_path)):
        val = (
            f"{100 * r.val_grasp_accuracy:.1f}" + (f" (n={r.val_images})" if r.val_images else "")
            if r.val_grasp_accuracy is not None
            else "–"
        )
        rows.append(
            [
                *variant_labels(variant_key(r)),
                dataset_label(dataset_key(r)),
                str(r.crop_mode or "–"),
                condition_label(condition_key(r)),
                "–" if r.seed is None else str(r.seed),
                Cell.accuracy().add_run(r),
                r.checkpoint_selection,
                val,
                Cell([r.latency_ms]) if r.latency_ms is not None else None,
                r.latency_device,
                str(r.experiment or ""),
                str(r.metrics_path),
            ]
        )
    header = ["model", "modality", "B_FE", "dataset", "crop", "condition", "seed"]
    header += ["accuracy %", "checkpoint chosen on", "val accuracy %", "ms/image", "device"]
    header += ["experiment", "metrics.json"]
    caption = (
        "Every metrics.json that went into the tables above; accuracy with its Wilson 95 % "
        "interval and n test images."
    )
    return Table("runs", "All runs", caption, header, rows, notes=run_notes(runs, True))
