"""The paper's published tables, and this run's numbers beside them.

Published numbers are plain cells (the paper gives no n or interval); this run's cells are the
accuracy cells of our Table I/II (interval, n, seeds, † as there).
"""

from __future__ import annotations

from vergnet.report.cells import Cell, Table, unique_names
from vergnet.report.collect import Run
from vergnet.report.keys import (
    MODALITY_LABELS,
    MODEL_LABELS,
    dataset_key,
    dataset_label,
    g,
    setting_key,
    variant_key,
    variant_labels,
    variant_sort,
)
from vergnet.report.paper import (
    PAPER_ABLATION,
    PAPER_ABLATION_GAMMA,
    PAPER_BY_GAMMA,
    PAPER_DEVICE,
    PAPER_FIG10_TEXT,
    PAPER_FORMAT_INDEX,
    PAPER_GAMMAS,
)
from vergnet.report.tables import table_models_by_gamma


def paper_tables() -> list[Table]:
    """The paper's Tables I+II, III and the Fig. 10 values its text quotes, verbatim (%)."""
    header = [
        "model",
        *(f"Cornell g={g(x)}" for x in PAPER_GAMMAS),
        *(f"Jacquard g={g(x)}" for x in PAPER_GAMMAS),
        "ms",
    ]
    rows = []
    for model, p in PAPER_BY_GAMMA.items():
        corn = [Cell([v]) for v in p["cornell"]] if p["cornell"] else [None] * 3
        jacq = [Cell([v]) for v in p["jacquard"]] if p["jacquard"] else [None] * 3
        rows.append([MODEL_LABELS[model], *corn, *jacq, Cell([p["ms"]])])
    t1 = Table(
        "paper_tables_I_II",
        "Published (paper): Tables I and II",
        "Source: published (paper), Tables I-II; low-light Cornell / Jacquard, "
        f"IoU>0.25 & angle<30°, {PAPER_DEVICE}; the paper gives neither its noise parameters nor "
        "its crop or decoding settings, nor the number of test images (a 10 % split).",
        header,
        rows,
    )
    rows = [
        [MODALITY_LABELS[m], "✓" if b else "–", Cell([c]), Cell([j])]
        for (m, b), (c, j) in PAPER_ABLATION.items()
    ]
    t3 = Table(
        "paper_table_III",
        "Published (paper): Table III (ablation)",
        "Source: published (paper), Table III; VERGNet's grasp network, g not stated "
        f"(the RGB-D + B_FE row equals Tables I/II at g={g(PAPER_ABLATION_GAMMA)}).",
        ["modality", "B_FE", "Cornell", "Jacquard"],
        rows,
    )
    rows = [[k, *(Cell([v]) for v in vals)] for k, vals in PAPER_FIG10_TEXT.items()]
    t10 = Table(
        "paper_fig10_text",
        "Published (paper): Fig. 10 values quoted in Sec. IV-C (VERGNet, Jacquard)",
        "Source: published (paper), Sec. IV-C text; "
        "the other threshold of each series is not stated "
        "(presumably the default: angle<30° resp. IoU>0.25).",
        ["threshold", *(f"g={g(x)}" for x in PAPER_GAMMAS)],
        rows,
    )
    return [t1, t3, t10]


def is_paper_config(v: tuple) -> bool:
    """The paper's models are RGB-D; only VERGNet has (and trains) B_FE."""
    model, modality, bfe = v
    return model in PAPER_BY_GAMMA and modality == "rgbd" and bfe == (model == "vergnet")


def table_paper_comparison(runs: list[Run], note: str | None = None) -> list[Table]:
    """Per our Table I/II group on Cornell- or Jacquard-format data: published vs this run.

    Columns per paper gamma: "published (paper)" and "this run"; this run's cell is the column
    ``g=<gamma>`` of our table (absent when the noise differs between runs of that gamma).
    Also Table III beside our VERGNet rows at g = 1.5 when the group has any.
    """
    tables = []
    for t in table_models_by_gamma(runs, note=note):
        fmt, source = t.data["dataset"][:2]
        if fmt not in PAPER_FORMAT_INDEX:
            continue
        ours = {tuple(row[:3]): row for row in t.rows}
        group = [
            r
            for r in runs
            if dataset_key(r) == t.data["dataset"] and setting_key(r) == t.data["setting"]
        ]
        col = {label: 3 + i for i, label in enumerate(t.data["columns"])}
        ms_col = 3 + len(t.data["columns"])
        warn = (
            f" This run is on {source} data:"
            " compare the shape (model order, drop with g), not the level."
            if source != "folder"
            else ""
        )
        # Rows: our variants (paper value where it ran that configuration), then paper-only models.
        variants = sorted({variant_key(r) for r in group}, key=variant_sort)
        variants += [
            (m, "rgbd", m == "vergnet")
            for m in PAPER_BY_GAMMA
            if (m, "rgbd", m == "vergnet") not in variants
        ]
        rows = []
        for v in sorted(set(variants), key=variant_sort):
            labels = variant_labels(v)
            mine = ours.get(tuple(labels))
            paper = PAPER_BY_GAMMA[v[0]] if is_paper_config(v) else None
            row = list(labels)
            for i, x in enumerate(PAPER_GAMMAS):
                pub = paper[fmt][i] if paper and paper[fmt] else None
                row.append(Cell([pub]) if pub is not None else None)
                c = col.get(f"g={g(x)}")
                row.append(mine[c] if mine is not None and c is not None else None)
            row.append(Cell([paper["ms"]]) if paper else None)
            row.append(mine[ms_col] if mine is not None else None)
            rows.append(row)
        header = ["model", "modality", "B_FE"]
        for x in PAPER_GAMMAS:
            header += [f"g={g(x)} published (paper)", f"g={g(x)} this run"]
        header += [f"ms published (paper, {PAPER_DEVICE})", "ms this run"]
        caption = (
            f"Published (paper): Table {'I' if fmt == 'cornell' else 'II'}. "
            f"This run: {t.caption[len('Source: ') :]}{warn}"
        )
        name = t.name.replace("accuracy_by_gamma", "paper_vs_this_run", 1)
        where = f"{dataset_label(t.data['dataset'])}, {t.data['setting'][0]} crop"
        title = f"Published (paper) vs this run — {where}"
        notes = [n for n in t.notes if n.startswith("ms/image")]
        if notes:
            notes[0] += f" The paper's ms were measured on an {PAPER_DEVICE}: not comparable."
        data = {"setting_text": t.data["setting_text"]}
        tables.append(Table(name, title, caption, header, rows, data, notes))

        # Table III beside our VERGNet variants at the paper's (implied) gamma.
        c = col.get(f"g={g(PAPER_ABLATION_GAMMA)}")
        j = PAPER_FORMAT_INDEX[fmt]
        ablation_rows = []
        keys = sorted(
            {(m, b) for (model, m, b) in map(variant_key, group) if model == "vergnet"}
            | set(PAPER_ABLATION),
            key=lambda k: variant_sort(("vergnet", *k)),
        )
        for m, b in keys:
            mine = ours.get(tuple(variant_labels(("vergnet", m, b))))
            pub = PAPER_ABLATION.get((m, b))
            ablation_rows.append(
                [
                    MODALITY_LABELS.get(m, m),
                    "✓" if b else "–",
                    Cell([pub[j]]) if pub else None,
                    mine[c] if mine is not None and c is not None else None,
                ]
            )
        if any(isinstance(row[3], Cell) and row[3].n for row in ablation_rows):
            tables.append(
                Table(
                    t.name.replace("accuracy_by_gamma", "ablation_paper_vs_this_run", 1),
                    f"Ablation, published (paper) vs this run (VERGNet) — {where}",
                    "Published (paper): Table III (g not stated). "
                    f"This run: g={g(PAPER_ABLATION_GAMMA)}, "
                    f"{t.caption[len('Source: ') :]}{warn}",
                    [
                        "modality",
                        "B_FE",
                        "published (paper)",
                        f"this run (g={g(PAPER_ABLATION_GAMMA)})",
                    ],
                    ablation_rows,
                    {"setting_text": t.data["setting_text"]},
                )
            )
    return unique_names(tables)
