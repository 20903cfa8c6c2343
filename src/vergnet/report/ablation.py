"""Table III (ablation: modality x B_FE) with its seed spread, paired tests and power.

``experiment=ablation`` runs each row (Depth / RGB-D / RGB-D + B_FE, model VERGNet) over several
seeds, every row and seed on the same test images, so per-image outcomes pair across rows for
the same seed. ``table_ablation`` shows each row's accuracy per (dataset, condition) column as
``mean ± std (n seeds)`` (or the single run with its Wilson interval); ``table_ablation_tests``
puts beside it the paired tests Depth vs RGB-D and RGB-D vs RGB-D + B_FE: per seed (exact
McNemar + Newcombe interval) and pooled over seeds (discordant counts summed: the stratified exact
McNemar test, see ``paired``), with a power statement under it: the smallest difference the test
detects at 80 % power and alpha = 0.05 for this many test images, beside the paper's own effect.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable

from vergnet.report.cells import Cell, Table, slug, unique_names
from vergnet.report.collect import Run
from vergnet.report.keys import (
    MODALITY_LABELS,
    MODEL_LABELS,
    condition_key,
    condition_labels,
    dataset_caption,
    dataset_key,
    dataset_label,
    images_caption,
    noise_caption,
    setting_caption,
    setting_key,
    split_model,
    variant_key,
    variant_labels,
    variant_sort,
    varying_decode_keys,
)
from vergnet.report.paired import PAIR_CSV_HEADER, PAIR_HEADER, pair_runs_by_seed, seed_pair_rows
from vergnet.report.paper import (
    PAPER_ABLATION,
    PAPER_DATASET_IMAGES,
    PAPER_FORMAT_INDEX,
    paper_test_images,
)
from vergnet.report.tables import ACCURACY_CELLS, group, run_notes
from vergnet.stats import (
    mcnemar_detectable_difference,
    mcnemar_sample_size,
    unpaired_detectable_difference,
)

# The paper's two steps: (row A, row B) as (modality, B_FE); the tests give B - A.
ABLATION_PAIRS = ((("depth", False), ("rgbd", False)), (("rgbd", False), ("rgbd", True)))
POWER, ALPHA = 0.8, 0.05


def _row_name(modality: str, bfe: bool) -> str:
    return MODALITY_LABELS.get(modality, modality) + (" + B_FE" if bfe else "")


def _pair_name(key: tuple, base: str) -> str:
    """ "RGB-D + B_FE", with the training recipe when it is not the default: "... (loss sum)"."""
    recipe = split_model(key[0])[1]
    return _row_name(key[1], key[2]) + (f" ({recipe})" if recipe else "")


def _pairs_of(keys: set[tuple]) -> list[tuple[str, tuple, tuple]]:
    """(base model, A, B) variant keys to compare, both present: the ablation's own pairs within
    each training recipe, and each non-default recipe's rows against the default recipe's same
    row and, for B_FE rows, against the default recipe's baseline (RGB-D -> RGB-D + B_FE)."""
    out = []
    models = sorted({k[0] for k in keys}, key=lambda m: variant_sort((m, "", 0)))
    for model in models:
        base, recipe = split_model(model)
        for ka, kb in ABLATION_PAIRS:
            out.append((base, (model, *ka), (model, *kb)))
        if recipe:
            for _, modality, bfe in sorted(k for k in keys if k[0] == model):
                out.append((base, (base, modality, bfe), (model, modality, bfe)))
                if bfe:
                    out.append((base, (base, modality, False), (model, modality, bfe)))
    return [(m, a, b) for m, a, b in out if a in keys and b in keys]


def _columns(rs: list[Run]) -> tuple[list[tuple], dict[tuple, str]]:
    """The (dataset, condition) columns of one setting and their labels."""
    columns = sorted(
        {(dataset_key(r), condition_key(r)) for r in rs},
        key=lambda k: (json.dumps(k[0]), k[1]),
    )
    cond_labels = condition_labels(sorted({c for _, c in columns}))
    names = [dataset_label(d) for d, _ in columns]
    names = [  # the same label for two input sizes: add the size
        f"{n} {d[2]} px" if sum(dataset_label(o) == n and o != d for o, _ in columns) else n
        for n, (d, _) in zip(names, columns)
    ]
    return columns, {col: f"{n}, {cond_labels[col[1]]}" for n, col in zip(names, columns)}


def _by_setting(runs: Iterable[Run], models) -> list[tuple[tuple, list[Run]]]:
    keep = set(models) if models is not None else None
    rs_all = [r for r in runs if keep is None or r.model in keep]
    groups = group(rs_all, setting_key)
    return sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str))


def _caption(setting: tuple, rs: list[Run], varying: set[str], note: str | None) -> str:
    datasets = sorted({dataset_key(r) for r in rs}, key=json.dumps)
    caption = "Source: " + "; ".join(
        dataset_caption(d, [r for r in rs if dataset_key(r) == d]) for d in datasets
    )
    if note:
        caption += f", {note}"
    caption += f", {setting_caption(setting, varying)}"
    noise = noise_caption({condition_key(r) for r in rs})
    caption += f", {noise}" if noise else ""
    return caption + f", {images_caption(rs)}."


def table_ablation(
    runs: list[Run], models: Iterable[str] | None = None, note: str | None = None
) -> list[Table]:
    """Accuracy (%) per (model, modality, B_FE) row, one column per (dataset, condition).

    One Table per evaluation setting (datasets share a table, as in the paper's Table III);
    ``models`` restricts the rows (default: every model present).
    """
    varying = varying_decode_keys(runs)
    tables = []
    for setting, rs in _by_setting(runs, models):
        columns, labels = _columns(rs)
        variants = sorted({variant_key(r) for r in rs}, key=variant_sort)
        cells = {(v, c): Cell.accuracy() for v in variants for c in columns}
        for r in rs:
            cells[variant_key(r), (dataset_key(r), condition_key(r))].add_run(r)
        rows = [[*variant_labels(v), *(cells[v, c] for c in columns)] for v in variants]
        header = ["model", "modality", "B_FE", *(labels[c] for c in columns)]
        caption = _caption(setting, rs, varying, note) + ACCURACY_CELLS
        caption += (
            " B_FE ✓: trained with the enhancement branch (metrics.json enhancement_trained)."
        )
        title = f"Ablation: modality and B_FE — {setting[0]} crop"
        data = {"setting_text": setting_caption(setting, varying, with_crop=False)}
        name = slug("ablation", setting[0])
        tables.append(Table(name, title, caption, header, rows, data, run_notes(rs)))
    return unique_names(tables)


# ---------------------------------------------------------------------------------------------
# Paired tests between rows, per seed and pooled, and the power statement


def _power_note(where: str, a: str, b: str, n: int, comparisons: list, rs: list[Run], fmt: str):
    """The smallest difference detectable at 80 % power, beside the paper's own effect."""
    lines = []
    if comparisons:
        k = len(comparisons)
        discordant = sum(c.only_a + c.only_b for c in comparisons)
        total = sum(c.n for c in comparisons)
        psi = discordant / total if total else 0.0
        head = f"Power ({b} vs {a}, {where}): with n = {n} test images"
        if psi == 0.0:
            lines.append(
                f"{head}, the two rows agree on every image ({k} seed(s)): no discordant pair, "
                "so the McNemar test has nothing to detect a difference with."
            )
        else:
            d_seed = mcnemar_detectable_difference(n, psi, ALPHA, POWER)
            text = (
                f"{head} and the observed discordant fraction ψ = {psi:.3f}"
                f"{f' (pooled over {k} seeds)' if k > 1 else ''}, the exact McNemar test at "
                f"α = {ALPHA} detects {_pts(d_seed)} with {100 * POWER:.0f} % power per seed"
            )
            if k > 1:
                d_pool = mcnemar_detectable_difference(total, psi, ALPHA, POWER)
                text += (
                    f" ({_pts(d_pool)[len('a difference of ') :]} pooled over the {k} seeds, were the {total} image-seed "
                    "pairs independent: they are not, the images repeat)"
                )
            lines.append(text + ".")
    else:
        accs = [r.grasp_accuracy for r in rs]
        p = sum(accs) / len(accs) if accs else 0.5
        d = unpaired_detectable_difference(n, p, ALPHA, POWER) if 0 < p < 1 else math.nan
        lines.append(
            f"Power ({b} vs {a}, {where}): no per-image outcomes pair these rows; two independent "
            f"test sets of n = {n} images at accuracy {100 * p:.1f} % detect "
            f"{_pts(d)} at α = {ALPHA} with {100 * POWER:.0f} % power (normal approximation)."
        )
    paper = _paper_effect(a, b, fmt)
    if paper:
        effect, text = paper
        lines.append(text)
        if comparisons and psi > 0:
            needed = mcnemar_sample_size(effect / 100.0, psi, ALPHA, POWER)
            lines.append(
                f"At this ψ, detecting the paper's {effect:+.1f} points needs "
                + (
                    "more disagreement than observed (ψ is below the effect)"
                    if math.isinf(needed)
                    else f"about {math.ceil(needed):,} paired test images"
                )
                + "."
            )
        test_n = paper_test_images(fmt)
        if test_n:
            lines.append(
                f"On the paper's own test set (10 % of {PAPER_DATASET_IMAGES[fmt]:,} images "
                f"≈ {test_n:,}), "
                f"{abs(effect):.1f} points is {abs(effect) / 100 * test_n:.1f} images."
            )
    return " ".join(lines)


def _pts(d: float) -> str:
    """ "a difference of 5.3 points", or why there is none."""
    if math.isnan(d):
        return "no difference that can be computed (accuracy 0 % or 100 %)"
    if math.isinf(d):
        return "no difference at all (too few images for any difference up to ψ)"
    return f"a difference of {100 * d:.1f} points"


def _paper_effect(a: str, b: str, fmt: str) -> tuple[float, str] | None:
    j = PAPER_FORMAT_INDEX.get(fmt)
    keys = {_row_name(*k): k for k in PAPER_ABLATION}
    if j is None or a not in keys or b not in keys:
        return None
    pa, pb = PAPER_ABLATION[keys[a]][j], PAPER_ABLATION[keys[b]][j]
    name = "Cornell" if fmt == "cornell" else "Jacquard"
    return pb - pa, (
        f"The paper's own effect is {pb - pa:+.1f} points ({a} {pa} → {b} {pb}, {name}, Table III)."
    )


CSV_HEADER = ["data, condition", "model", "A", "B", *PAIR_CSV_HEADER]


def table_ablation_tests(
    runs: list[Run], models: Iterable[str] | None = None, note: str | None = None
) -> list[Table]:
    """Paired tests between the ablation rows (Depth vs RGB-D, RGB-D vs RGB-D + B_FE).

    Per (setting, dataset x condition column, model): one line per seed present in both rows
    (exact McNemar p, Newcombe 95 % interval of B - A, discordant counts), a pooled line over
    the seeds when there are several, and a power statement under the table.
    """
    tables = []
    for setting, rs in _by_setting(runs, models):
        columns, labels = _columns(rs)
        rows, csv_rows, notes = [], [], []
        for col in columns:
            in_col = [r for r in rs if (dataset_key(r), condition_key(r)) == col]
            keys = {variant_key(r) for r in in_col}
            for model, ka, kb in _pairs_of(keys):
                ra = [r for r in in_col if variant_key(r) == ka]
                rb = [r for r in in_col if variant_key(r) == kb]
                a, b = _pair_name(ka, model), _pair_name(kb, model)
                head = [labels[col], MODEL_LABELS.get(model, model), a, b]
                pairs = pair_runs_by_seed(rb, ra)  # B - A
                shown, raw = seed_pair_rows(head, pairs, "no seed in both rows")
                rows += shown
                csv_rows += raw
                good = pairs.good
                n = good[0].n if good else min(r.num_images for r in ra + rb)
                if ka[0] == kb[0] == model:  # the paper's pairs, in the default recipe
                    where = f"{MODEL_LABELS.get(model, model)}, {labels[col]}"
                    notes.append(_power_note(where, a, b, n, good, ra + rb, col[0][0]))
        if not rows:
            continue
        header = ["data, condition", "model", "A", "B", *PAIR_HEADER]
        caption = _caption(setting, rs, varying_decode_keys(rs), note) + (
            " Paired tests between the ablation rows on the same test images: per seed, the exact"
            " McNemar test on the discordant images and B − A with Newcombe's 95 % interval;"
            " pooled: discordant counts summed over the seeds (stratified exact McNemar). Every"
            " row and seed is scored on the same test images, so images repeat across seeds: the"
            " pooled test is about these images and optimistic about new ones."
        )
        title = f"Ablation: paired tests between rows — {setting[0]} crop"
        data = {"setting_text": setting_caption(setting, varying_decode_keys(rs), False)}
        csv = (CSV_HEADER, csv_rows)
        name = slug("ablation_paired", setting[0])
        tables.append(Table(name, title, caption, header, rows, data, notes, csv))
    return unique_names(tables)
