"""How a number is shown: table cells with their statistics, tables, Markdown and CSV.

An accuracy cell holds one value per run (seed) with its counts (successes of ``n`` images):

- one run: ``61.3 [55.1, 67.2] (n=300)``: accuracy %, the Wilson 95 % interval from the counts,
  the number of images;
- several runs (seeds): ``61.3 ± 2.1 (n=3 seeds)``: mean and sample std (ddof = 1) of the
  per-run accuracies; "runs" instead of "seeds" when the seeds are not all known and distinct.
  The CSV adds a pooled interval: the Wilson interval at the mean accuracy with the per-run
  number of images ``n`` (only when every run has the same ``n``). The seeds see the same images,
  so this is an interval for the test-image sampling of the seed mean; it is conservative for
  that (an image's outcome averaged over seeds lies in [0, 1], so its variance is at most
  p (1 - p)), and it leaves out the seed-to-seed spread, which the ± std shows.
- ``†`` after the number: a checkpoint chosen on the test split (validation ran on the test
  images), so the number is optimistic.

A plain cell (published numbers, milliseconds) is the old ``mean ± std (n)``.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from vergnet.stats import wilson_interval

TEST_MARK = "†"
TEST_FOOTNOTE = (
    f"{TEST_MARK} checkpoint chosen on the test split (the validation set was the test set, "
    "checkpoint_selection = test): the number is optimistic."
)


@dataclass
class Cell:
    """The values that fall into one table cell, in the unit printed (% or ms).

    ``counts`` is None for a plain number, else one ``(successes, n)`` per value (an accuracy);
    ``seeds`` and ``flags`` (checkpoint chosen on test) run alongside ``values``.
    """

    values: list[float] = field(default_factory=list)
    counts: list[tuple[int, int]] | None = None
    seeds: list = field(default_factory=list)
    flags: list[bool] = field(default_factory=list)

    @classmethod
    def accuracy(cls) -> Cell:
        return cls(counts=[])

    def add(
        self, successes: int, n: int, seed=None, flagged: bool = False, value: float | None = None
    ) -> Cell:
        """One run's accuracy from its counts (``value``: the % the run wrote, if given)."""
        if self.counts is None:
            raise TypeError("add() is for accuracy cells (Cell.accuracy())")
        if value is None:
            value = 100.0 * successes / n if n else math.nan
        self.values.append(float(value))
        self.counts.append((int(successes), int(n)))
        self.seeds.append(seed)
        self.flags.append(bool(flagged))
        return self

    def add_fraction(self, accuracy: float, n: int, seed=None, flagged: bool = False) -> Cell:
        """A run known by its accuracy fraction (a threshold-grid entry): counts rounded from it."""
        return self.add(int(round(accuracy * n)), n, seed, flagged, value=100.0 * float(accuracy))

    def add_run(self, run) -> Cell:
        """A result's headline accuracy (``grasp_accuracy`` with ``num_successes`` of
        ``num_images``), its seed and whether its checkpoint was chosen on the test split."""
        return self.add(
            run.num_successes,
            run.num_images,
            run.seed,
            run.checkpoint_selection == "test",
            value=100.0 * float(run.grasp_accuracy),
        )

    @property
    def is_accuracy(self) -> bool:
        return self.counts is not None

    @property
    def n(self) -> int:
        """Number of runs (values) in the cell."""
        return len(self.values)

    @property
    def mean(self) -> float:
        return sum(self.values) / self.n if self.values else math.nan

    @property
    def std(self) -> float:
        """Sample standard deviation (ddof=1); NaN with fewer than two values."""
        if self.n < 2:
            return math.nan
        m = self.mean
        return math.sqrt(sum((v - m) ** 2 for v in self.values) / (self.n - 1))

    @property
    def flagged(self) -> bool:
        return any(self.flags)

    @property
    def images(self) -> list[int]:
        """The number of images behind each value (accuracy cells)."""
        return [n for _, n in self.counts or []]

    @property
    def replicates(self) -> str:
        """ "seeds" when every run has a known, distinct seed, else "runs"."""
        known = [s for s in self.seeds if s is not None]
        return "seeds" if len(known) == self.n and len(set(known)) == self.n else "runs"

    @property
    def interval(self) -> tuple[float, float] | None:
        """95 % interval in %: Wilson for one run, the pooled interval for several (see module)."""
        if not self.counts:
            return None
        sizes = set(self.images)
        if len(sizes) != 1 or 0 in sizes:
            return None
        (n,) = sizes
        if self.n == 1:
            lo, hi = wilson_interval(self.counts[0][0], n)
        else:  # Wilson at the seed-mean accuracy with the per-run n (not n x seeds)
            lo, hi = wilson_interval(int(round(self.mean / 100.0 * n)), n)
        return 100.0 * lo, 100.0 * hi

    def text(self, decimals: int = 1) -> str:
        if not self.values:
            return "–"
        mark = TEST_MARK if self.flagged else ""
        mean = f"{self.mean:.{decimals}f}{mark}"
        if self.n > 1:
            what = f" {self.replicates}" if self.is_accuracy else ""
            return f"{mean} ± {self.std:.{decimals}f} (n={self.n}{what})"
        if not self.is_accuracy:
            return mean
        ci = self.interval
        if ci is None:
            return f"{mean} (n unknown)"
        return f"{mean} [{ci[0]:.{decimals}f}, {ci[1]:.{decimals}f}] (n={self.images[0]})"


@dataclass
class Table:
    """A titled, captioned table. ``rows`` hold str (labels) or Cell / None (numbers).

    ``notes`` are printed under the table (footnotes, warnings, power statements);
    ``data`` is a structured copy for the figures; ``csv`` (header, rows), when given, is what
    the CSV holds instead of the printed rows (raw numbers for a table of formatted text).
    """

    name: str  # file stem under tables/
    title: str
    caption: str
    header: list[str]
    rows: list[list]
    data: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    csv: tuple[list[str], list[list]] | None = None

    def numeric_columns(self) -> list[bool]:
        """A column is numeric unless it holds a label (str); all-empty columns count as numeric."""
        return [
            not any(isinstance(row[i], str) for row in self.rows) for i in range(len(self.header))
        ]

    def accuracy_columns(self) -> list[bool]:
        return [
            any(isinstance(row[i], Cell) and row[i].is_accuracy for row in self.rows)
            for i in range(len(self.header))
        ]

    def has_flag(self) -> bool:
        return any(isinstance(v, Cell) and v.flagged for row in self.rows for v in row)


def to_markdown(table: Table) -> str:
    """``### title``, the caption, a GitHub table (numbers right-aligned), then the notes."""
    numeric = table.numeric_columns()

    def fmt(value) -> str:
        if isinstance(value, Cell):
            return value.text()
        return "–" if value is None else str(value).replace("|", "\\|")

    lines = [f"### {table.title}", "", table.caption, ""]
    lines.append("| " + " | ".join(table.header) + " |")
    lines.append("|" + "|".join("---:" if n else "---" for n in numeric) + "|")
    for row in table.rows:
        lines.append("| " + " | ".join(fmt(v) for v in row) + " |")
    notes = list(table.notes)
    if table.has_flag() and TEST_FOOTNOTE not in notes:
        notes.insert(0, TEST_FOOTNOTE)
    if notes:  # each note is a paragraph (a multi-line note may hold a list)
        lines += ["", "\n\n".join(notes)]
    return "\n".join(lines).rstrip("\n") + "\n"


def _number(x: float | None) -> str:
    return "" if x is None or math.isnan(x) else repr(round(x, 6))


def _raw(v) -> str:
    """Full precision for floats (p-values can be tiny), '' for NaN."""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


ACCURACY_FIELDS = ("std", "n", "images", "ci_low", "ci_high", "values", "seeds", "flag")


def to_csv(table: Table, path: str | Path) -> Path:
    """Write the table with unrounded numbers.

    A numeric column ``c`` becomes ``c`` (mean), ``c std``, ``c n`` (runs); an accuracy column
    also ``c images`` (per run, ';'-joined when they differ), ``c ci_low``, ``c ci_high`` (the
    cell's interval, %), ``c values`` and ``c seeds`` (per run, ';'-joined) and ``c flag``
    ("test" when a checkpoint was chosen on the test split).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if table.csv is not None:
        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(table.csv[0])
            for row in table.csv[1]:
                writer.writerow(["" if v is None else _raw(v) for v in row])
        return path
    numeric, accuracy = table.numeric_columns(), table.accuracy_columns()
    header = []
    for name, is_num, is_acc in zip(table.header, numeric, accuracy):
        if is_acc:
            header += [name, *(f"{name} {f}" for f in ACCURACY_FIELDS)]
        elif is_num:
            header += [name, f"{name} std", f"{name} n"]
        else:
            header.append(name)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in table.rows:
            out = []
            for value, is_num, is_acc in zip(row, numeric, accuracy):
                if not is_num:
                    out.append("" if value is None else str(value))
                    continue
                cell = value if isinstance(value, Cell) and value.n else None
                if cell is None:
                    out += ["", "", "0"] + ([""] * (len(ACCURACY_FIELDS) - 2) if is_acc else [])
                    continue
                out += [_number(cell.mean), _number(cell.std), str(cell.n)]
                if is_acc:
                    ci = cell.interval if cell.is_accuracy else None
                    sizes = sorted(set(cell.images))
                    out += [
                        ";".join(map(str, sizes)),
                        _number(ci[0]) if ci else "",
                        _number(ci[1]) if ci else "",
                        ";".join(_number(v) for v in cell.values),
                        ";".join("" if s is None else str(s) for s in cell.seeds),
                        "test" if cell.flagged else "",
                    ]
            writer.writerow(out)
    return path


# ---------------------------------------------------------------------------------------------
# Names


def slug(prefix: str, *parts) -> str:
    """``prefix_part-one_part-two``: each part lower-cased to [a-z0-9.] words joined by '-'."""
    words = ["-".join(re.findall(r"[a-z0-9.]+", str(p).lower())) for p in parts if p is not None]
    return "_".join([prefix, *(w for w in words if w)])


def unique_names(tables: list[Table]) -> list[Table]:
    """Deterministic ``_2``, ``_3`` suffixes for groups whose short names coincide; their titles
    get the setting that tells them apart (``data["setting_text"]``)."""
    titles: dict[str, int] = {}
    for t in tables:
        titles[t.title] = titles.get(t.title, 0) + 1
    for t in tables:
        if titles[t.title] > 1 and t.data.get("setting_text"):
            t.title = f"{t.title} ({t.data['setting_text']})"
    seen: dict[str, int] = {}
    for t in tables:
        seen[t.name] = seen.get(t.name, 0) + 1
        if seen[t.name] > 1:
            t.name = f"{t.name}_{seen[t.name]}"
    return tables
