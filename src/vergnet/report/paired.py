"""Paired comparisons: two runs scored on the same test images (or robot trials).

``compare_runs(a, b)`` (``python src/report.py compare=[<runA>,<runB>]``) reads both runs'
per_image.csv, refuses when the image sets differ, and gives the difference of their accuracies
with Newcombe's 95 % interval, the exact McNemar p-value and the discordant counts
(``vergnet.stats.paired_comparison``).

Pooling over seeds (``pair_by_seed``): each seed is a stratum with its own 2 x 2 table; the
discordant counts are summed over the strata and the exact McNemar test is run on the sums, which
is the exact conditional (stratified) McNemar test: under "no difference" every discordant pair,
in any stratum, is equally likely to go either way. The same test images appear in every seed, so
the strata are not independent samples of images: the pooled test is about these images under
retraining, and its p-value is optimistic about new images.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from vergnet.io import atomic_write_text
from vergnet.report.collect import Run, load_run
from vergnet.report.keys import (
    condition_key,
    condition_label,
    dataset_key,
    dataset_label,
    setting_key,
    variant_key,
    variant_name,
)
from vergnet.results import ResultError, paired_outcomes
from vergnet.stats import PairedComparison, paired_comparison


def pair_runs_by_seed(rows_a: Sequence[Run], rows_b: Sequence[Run]) -> SeedPairs:
    """``pair_by_seed`` for evaluation runs (per_image.csv outcomes, metrics.json seeds)."""
    return pair_by_seed(
        rows_a, rows_b, lambda r: r.outcomes(), lambda r: r.seed, lambda r: str(r.per_image_path)
    )


def paired(a: Run, b: Run) -> PairedComparison:
    """A against B on their common test images; ValueError naming both files if they differ."""
    where = f"{a.per_image_path} vs {b.per_image_path}: "
    _, xa, xb = paired_outcomes(a.outcomes(), b.outcomes(), where)
    return paired_comparison(xa, xb)


@dataclass
class SeedPairs:
    """Row A against row B, seed by seed: ``per_seed`` holds (seed, comparison or None, problem);
    ``pooled`` joins the seeds' outcomes (summed discordant counts) when two or more paired."""

    per_seed: list[tuple[object, PairedComparison | None, str | None]]
    pooled: PairedComparison | None

    @property
    def good(self) -> list[PairedComparison]:
        return [c for _, c, _ in self.per_seed if c is not None]


def pair_by_seed(
    rows_a: Sequence,
    rows_b: Sequence,
    outcomes: Callable[[object], dict[str, bool]],
    seed: Callable[[object], object],
    where: Callable[[object], str],
) -> SeedPairs:
    """Pair the runs of two rows by seed and compare each pair on its common items.

    A seed counts when each row has exactly one run with it (``seed`` of a run; None is a seed
    like any other). ``outcomes(run)`` gives ``{item id: success}``; ``where(run)`` names its
    file in error messages. A pair whose outcomes are missing or whose item sets differ is kept
    with its problem and left out of the pooled comparison.
    """

    def one_per_seed(rows) -> dict:
        by: dict = {}
        for r in rows:
            by.setdefault(seed(r), []).append(r)
        return {k: v[0] for k, v in by.items() if len(v) == 1}

    sa, sb = one_per_seed(rows_a), one_per_seed(rows_b)
    per_seed, xa, xb = [], [], []
    for s in sorted(set(sa) & set(sb), key=lambda s: (s is None, str(s))):
        a, b = sa[s], sb[s]
        try:
            _, oa, ob = paired_outcomes(outcomes(a), outcomes(b), f"{where(a)} vs {where(b)}: ")
        except (ResultError, ValueError) as err:
            per_seed.append((s, None, str(err)))
            continue
        per_seed.append((s, paired_comparison(oa, ob), None))
        xa += oa
        xb += ob
    good = sum(c is not None for _, c, _ in per_seed)
    return SeedPairs(per_seed, paired_comparison(xa, xb) if good > 1 else None)


PAIR_HEADER = [
    "seed",
    "n",
    "only A right",
    "only B right",
    "B − A points [95 % CI]",
    "exact McNemar p",
]
PAIR_CSV_HEADER = [
    "seed",
    "n",
    "only A right",
    "only B right",
    "B - A points",
    "ci_low points",
    "ci_high points",
    "exact McNemar p",
    "accuracy A %",
    "accuracy B %",
    "problem",
]


def seed_pair_rows(head: list, pairs: SeedPairs, none_text: str) -> tuple[list, list]:
    """Printed rows and raw CSV rows (``head`` + ``PAIR_HEADER`` / ``PAIR_CSV_HEADER``) of one
    row-vs-row comparison; ``pairs`` was computed as (B, A), so its differences are B - A."""
    rows, raw = [], []
    for seed, c, problem in pairs.per_seed:
        s = "unknown" if seed is None else str(seed)
        if c is None:
            rows.append([*head, s, "–", "–", "–", "–", f"not paired: {problem}"])
            raw.append([*head, s, *[None] * 9, problem])
        else:
            rows.append([*head, s, *_cells(c)])
            raw.append([*head, s, *_raw(c)])
    if pairs.pooled is not None:
        label = f"pooled ({len(pairs.good)} seeds)"
        rows.append([*head, label, *_cells(pairs.pooled)])
        raw.append([*head, label, *_raw(pairs.pooled)])
    if not pairs.per_seed:
        rows.append([*head, "–", "–", "–", "–", "–", none_text])
        raw.append([*head, None, *[None] * 9, none_text])
    return rows, raw


def _cells(c: PairedComparison) -> list[str]:
    lo, hi = c.interval
    diff = f"{points(c.difference)} [{points(lo)}, {points(hi)}]"
    return [str(c.n), str(c.only_b), str(c.only_a), diff, p_text(c.p_value)]


def _raw(c: PairedComparison) -> list:
    lo, hi = c.interval
    return [
        c.n,
        c.only_b,
        c.only_a,
        100 * c.difference,
        100 * lo,
        100 * hi,
        c.p_value,
        100 * c.accuracy_b,
        100 * c.accuracy_a,
        "",
    ]


def points(x: float) -> str:
    return f"{100 * x:+.1f}"


def p_text(p: float) -> str:
    return f"{p:.3g}"


def run_label(r: Run) -> str:
    """ "VERGNet RGB-D +B_FE, g=1.5, seed 0"."""
    label = f"{variant_name(variant_key(r))}, {condition_label(condition_key(r))}"
    return label + ("" if r.seed is None else f", seed {r.seed}")


@dataclass
class RunComparison:
    """Two runs compared on the same images; ``differences`` lists how their settings differ."""

    label_a: str
    label_b: str
    path_a: str
    path_b: str
    comparison: PairedComparison
    differences: list[str] = field(default_factory=list)

    def describe(self) -> str:
        c = self.comparison
        lines = [
            f"A: {self.label_a} ({self.path_a})",
            f"B: {self.label_b} ({self.path_b})",
            f"accuracy A = {100 * c.accuracy_a:.1f} %, B = {100 * c.accuracy_b:.1f} % "
            f"on the same {c.n} test images",
            c.describe("A", "B"),
            f"discordant pairs: only A right {c.only_a}, only B right {c.only_b} "
            f"(both right {c.both}, neither {c.neither})",
        ]
        lines += [f"note: the runs differ in {d}" for d in self.differences]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "a": {"label": self.label_a, "metrics": self.path_a},
            "b": {"label": self.label_b, "metrics": self.path_b},
            **self.comparison.to_dict(),
            "differences": self.differences,
            "text": self.comparison.describe("A", "B"),
        }


def _differences(a: Run, b: Run) -> list[str]:
    """What besides the model separates two runs (named so that a reader knows)."""
    out = []
    if dataset_key(a) != dataset_key(b):
        out.append(f"data ({dataset_label(dataset_key(a))} vs {dataset_label(dataset_key(b))})")
    if setting_key(a) != setting_key(b):
        out.append("evaluation setting (crop, thresholds, top-k, decoding or split)")
    if condition_key(a) != condition_key(b):
        out.append(
            f"low light ({condition_label(condition_key(a))} vs "
            f"{condition_label(condition_key(b))})"
        )
    return out


def compare_runs(
    a: str | Path | Run, b: str | Path | Run, out_dir: str | Path | None = None
) -> RunComparison:
    """Compare run A with run B (run dirs, metrics.json paths or Runs) on the same test images.

    Raises ResultError when a metrics.json or per_image.csv is missing or malformed, ValueError
    when the two runs were not scored on the same image ids. With ``out_dir``, writes
    ``comparison.md`` and ``comparison.json`` there.
    """
    ra = a if isinstance(a, Run) else load_run(a)
    rb = b if isinstance(b, Run) else load_run(b)
    for r in (ra, rb):
        if not r.per_image_path.is_file():
            raise ResultError(
                r.per_image_path, "no such file: a paired comparison needs per-image outcomes"
            )
    label_a, label_b = run_label(ra), run_label(rb)
    if label_a == label_b:
        label_a, label_b = f"{label_a} ({ra.run_dir.name})", f"{label_b} ({rb.run_dir.name})"
    result = RunComparison(
        label_a,
        label_b,
        str(ra.metrics_path),
        str(rb.metrics_path),
        paired(ra, rb),
        _differences(ra, rb),
    )
    if out_dir is not None:
        out = Path(out_dir)
        text = "# Paired comparison\n\n```\n" + result.describe() + "\n```\n"
        atomic_write_text(out / "comparison.md", text)
        atomic_write_text(out / "comparison.json", json.dumps(result.to_dict(), indent=2))
    return result
