"""Figures: accuracy (or robot success) vs low-light condition, and IoU x angle heatmaps.

matplotlib's Agg canvas is used directly: no pyplot, no global backend switch. Every accuracy
axis and colour bar spans the metric's whole range, 0-100 %, so an all-zero result draws as
zero on a 0-100 scale (not as a -1...1 bar) and two figures read on the same scale.
Error bars: the Wilson 95 % interval of a single run, or ± the sample std over seeds.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from vergnet.report.cells import Cell, Table

PERCENT = (0.0, 100.0)
ERROR_BARS = "Error bars: Wilson 95 % interval (one run) or ± sample std (several seeds)"


def new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _footnote(fig, text: str, width: int) -> None:
    fig.text(
        0.01,
        0.01,
        "\n".join(textwrap.wrap(text, width)),
        fontsize=7,
        va="bottom",
        ha="left",
        color="0.3",
    )


def error_bar(cell: Cell | None) -> tuple[float, float, float]:
    """(value, below, above) of one cell in %: Wilson for one run, ± std for several, 0 else."""
    if cell is None or not cell.n:
        return math.nan, 0.0, 0.0
    mean = cell.mean
    if cell.n > 1:
        std = 0.0 if math.isnan(cell.std) else cell.std
        return mean, std, std
    ci = cell.interval
    if ci is None:
        return mean, 0.0, 0.0
    return mean, max(0.0, mean - ci[0]), max(0.0, ci[1] - mean)


def figure_lines(
    columns: list[str],
    series: dict[str, list[Cell | None]],
    title: str,
    caption: str,
    xlabel: str,
    ylabel: str,
):
    """One line with markers and error bars per series over the columns; y fixed to 0-100 %."""
    fig = new_figure(7.0, 5.0)
    fig.subplots_adjust(left=0.11, right=0.97, top=0.92, bottom=0.26)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(columns))
    dodge = 0.06  # series side by side, so that their error bars do not hide each other
    for i, (label, cells) in enumerate(series.items()):
        bars = np.array([error_bar(c) for c in cells]).reshape(-1, 3)
        ax.errorbar(
            x + dodge * (i - (len(series) - 1) / 2),
            bars[:, 0],
            yerr=bars[:, 1:].T,
            marker="o",
            capsize=3,
            linewidth=1.5,
            label=label,
        )
    # "g=1.5 (image model)": the qualifier on a second line, so that neighbours do not overlap
    ax.set_xticks(x, [str(c).replace(" (", "\n(", 1) for c in columns])
    ax.set_xlim(-0.5, len(columns) - 0.5)
    ax.set_ylim(*PERCENT)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if series:
        ax.legend(fontsize=8, loc="lower left")
    _footnote(fig, f"{caption} {ERROR_BARS}.", 120)
    return fig


def figure_accuracy_vs_gamma(table: Table):
    """Accuracy (%) vs low-light condition, one line per model variant (Table I/II data)."""
    return figure_lines(
        table.data["columns"],
        table.data["series"],
        table.title,
        table.caption,
        "low-light condition (I_low = I^g: larger g is darker)",
        "grasp accuracy (%)",
    )


def plot_accuracy_vs_gamma(table: Table, path: str | Path) -> Path:
    return save(figure_accuracy_vs_gamma(table), path)


def figure_threshold_grid(table: Table):
    """Annotated heatmaps of accuracy (%), IoU (rows) x angle (columns) thresholds.

    One panel per (model variant, condition): a figure row per variant, a column per condition,
    one colour scale fixed to 0-100 %. Cells show the mean over runs.
    """
    ious, angles, panels = table.data["ious"], table.data["angles"], table.data["panels"]
    row_names = list(dict.fromkeys(p[0] for p in panels))
    col_names = list(dict.fromkeys(p[1] for p in panels))
    means = {
        (r, c): np.array([[cell.mean for cell in row] for row in cells], dtype=float)
        for r, c, cells in panels
    }
    lo, hi = PERCENT
    nrows, ncols = len(row_names), len(col_names)
    # Margins in inches (title, footnote, axis labels, colour bar), panels 3.4 x 2.8 in.
    width, height = max(6.5, 3.4 * ncols + 2.2), 2.8 * nrows + 1.6
    fig = new_figure(width, height)
    fig.subplots_adjust(
        left=0.9 / width,
        right=1 - 1.3 / width,
        top=1 - 0.7 / height,
        bottom=1.1 / height,
        hspace=0.6,
        wspace=0.4,
    )
    image = None
    for (r, c), mean in means.items():
        ax = fig.add_subplot(nrows, ncols, row_names.index(r) * ncols + col_names.index(c) + 1)
        image = ax.imshow(mean, cmap="viridis", vmin=lo, vmax=hi, aspect="auto")
        for i in range(len(ious)):
            for a in range(len(angles)):
                dark = (mean[i, a] - lo) / (hi - lo) < 0.6  # viridis is dark at its low end
                colour = "white" if dark else "black"
                ax.text(a, i, f"{mean[i, a]:.1f}", ha="center", va="center", color=colour)
        ax.set_xticks(range(len(angles)), [f"<{float(a):g}°" for a in angles])
        ax.set_yticks(range(len(ious)), [f">{float(i):g}" for i in ious])
        ax.set_xlabel("angle threshold")
        ax.set_ylabel("IoU threshold")
        ax.set_title(f"{r}, {c}", fontsize=9)
    if image is not None:
        cax = fig.add_axes([1 - 1.0 / width, 0.25, 0.15 / width, 0.5])
        fig.colorbar(image, cax=cax, label="grasp accuracy (%)")
    fig.suptitle(table.title, fontsize=10)
    _footnote(fig, table.caption, int(14 * width))
    return fig


def plot_threshold_grid(table: Table, path: str | Path) -> Path:
    return save(figure_threshold_grid(table), path)


def save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
