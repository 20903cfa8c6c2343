"""The report: every table and figure from the runs under some folders, stitched into report.md.

``make_report(paths, out_dir)`` writes::

    out_dir/report.md            the tables with their captions and notes, figures linked
    out_dir/tables/<name>.md     one GitHub Markdown table per file
    out_dir/tables/<name>.csv    the same numbers, unrounded (see cells.to_csv)
    out_dir/figures/<name>.png   accuracy vs gamma, IoU x angle heatmaps, robot success vs gamma

``run_report(cfg)`` is ``python src/report.py`` (conf/report.yaml); with ``compare=[A,B]`` it
compares two runs on the same test images instead (``paired.compare_runs``).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

from vergnet.io import atomic_write_text
from vergnet.report.ablation import table_ablation, table_ablation_tests
from vergnet.report.cells import Table, to_csv, to_markdown
from vergnet.report.collect import collect_metrics, unique_evaluations
from vergnet.report.comparison import paper_tables, table_paper_comparison
from vergnet.report.figures import figure_lines, plot_accuracy_vs_gamma, plot_threshold_grid, save
from vergnet.report.paired import compare_runs
from vergnet.report.robot import (
    paper_robot_table,
    table_robot,
    table_robot_failures,
    table_robot_paired,
)
from vergnet.report.robot_collect import collect_sim
from vergnet.report.sweeps import find_sweeps, read_sweep, table_sweep
from vergnet.report.tables import table_models_by_gamma, table_runs, table_threshold_grid
from vergnet.results import ResultError

log = logging.getLogger(__name__)


def plot_robot(table: Table, path: str | Path) -> Path:
    """Success rate (%) vs low-light condition per model, Wilson / seed-spread error bars."""
    fig = figure_lines(
        table.data["columns"],
        table.data["series"],
        table.title,
        table.caption,
        "low-light condition (how it was made)",
        "grasp success (%)",
    )
    return save(fig, path)


def _sweeps(paths: list[Path], skip_bad: bool, skipped: list):
    sweeps = []
    for d in find_sweeps(paths):
        try:
            sweeps.append(read_sweep(d))
        except ResultError as err:
            if not skip_bad:
                raise
            skipped.append((Path(err.path), err.problem))
    return sweeps


def _header(paths, runs, skipped, duplicates, sims, sweeps, in_sweeps) -> list[str]:
    lines = [
        "# VERGNet result report",
        "",
        f"{len(runs)} evaluation results (metrics.json) from: "
        + ", ".join(f"`{p}`" for p in paths)
        + ".",
    ]
    if sweeps:
        lines.append(
            f"{len(sweeps)} Optuna sweep(s) with {sum(len(s.trials) for s in sweeps)} trials; "
            f"their {in_sweeps} result(s) appear only in the sweep tables (each trial has its own "
            "hyper-parameters, so they never share a cell)."
        )
    if sims or sims.incomplete or sims.ignored:
        lines.append(f"{len(sims)} simulated robot run(s) (summary.json).")
    if sims.incomplete:
        lines.append(
            f'Left out: {len(sims.incomplete)} simulation summary.json without "complete": true:'
        )
        lines += [f"- `{p}`" for p in sims.incomplete]
    if sims.ignored:
        lines.append(f"Ignored: {len(sims.ignored)} summary.json of another kind.")
    if skipped:
        lines.append(f"Skipped {len(skipped)} malformed file(s):")
        lines += [f"- `{p}`: {why}" for p, why in skipped]
    if duplicates:
        lines.append(
            f"Counted once: {len(duplicates)} repeated evaluation(s) of a checkpoint under "
            "identical settings (e.g. a training run's own metrics.json and eval.py of the same "
            "checkpoint):"
        )
        lines += [f"- `{r.metrics_path}` (checkpoint `{r.checkpoint}`)" for r in duplicates]
    lines += [
        "",
        "Every accuracy: % [Wilson 95 % interval] (n images or trials) for one run, mean ± sample std "
        "(n seeds) for several; † marks a checkpoint chosen on the test split; each caption "
        "names the data source, n and the evaluation setting.",
        "",
    ]
    return lines


def make_report(
    paths: Iterable[str | Path],
    out_dir: str | Path,
    paper_reference: bool = True,
    skip_bad: bool = False,
    note: str | None = None,
    dedupe: bool = True,
) -> dict[str, Path]:
    """Collect results under ``paths``; write tables, figures and report.md into ``out_dir``.

    Reads every metrics.json (evaluations), summary.json (simulated robot runs) and Optuna sweep
    folder. Returns ``{relative path: absolute path}`` of every file written (e.g.
    ``"report.md"``, ``"tables/accuracy_by_gamma_cornell_gt-center.md"``). ``note`` is added to
    every caption (e.g. "CPU-sized runs"). Stale .md / .csv / .png left in ``out_dir/tables`` and
    ``out_dir/figures`` by an earlier report are removed. With ``dedupe``, a checkpoint evaluated
    twice under identical settings counts once. Raises ValueError when nothing is found.
    """
    paths = [Path(p) for p in paths]
    collected = collect_metrics(paths, skip_bad=skip_bad)
    skipped = list(collected.skipped)
    sims = collect_sim(paths, skip_bad=skip_bad)
    skipped += sims.skipped
    sweeps = _sweeps(paths, skip_bad, skipped)
    if not collected and not sims and not sweeps:
        raise ValueError(
            f"runs: no metrics.json, sim summary.json or Optuna sweep under "
            f"{', '.join(map(str, paths))}"
        )
    trial_dirs = set().union(*(s.trial_dirs for s in sweeps)) if sweeps else set()
    runs = [r for r in collected if r.run_dir.resolve() not in trial_dirs]
    in_sweeps = len(collected) - len(runs)
    runs, duplicates = unique_evaluations(runs) if dedupe else (runs, [])
    out = Path(out_dir)
    written: dict[str, Path] = {}

    def figure(plot, t: Table) -> str:
        rel = f"figures/{t.name}.png"
        written[rel] = plot(t, out / rel)
        return rel

    sections: list[tuple[str, list[tuple[Table, str | None]]]] = []
    if runs:
        sections += [
            (
                "Grasp accuracy by model and low light (paper Tables I/II)",
                [(t, figure(plot_accuracy_vs_gamma, t)) for t in table_models_by_gamma(runs, note)],
            ),
            (
                "Ablation: modality and B_FE (paper Table III)",
                [(t, None) for t in table_ablation(runs, note=note)]
                + [(t, None) for t in table_ablation_tests(runs, note=note)],
            ),
            (
                "Threshold grid (paper Fig. 10/11)",
                [(t, figure(plot_threshold_grid, t)) for t in table_threshold_grid(runs, note)],
            ),
        ]
    if sweeps:
        sections.append(
            ("Optuna sweeps", [(t, None) for s in sweeps for t in table_sweep(s, note)])
        )
    if sims:
        robot = [(t, figure(plot_robot, t)) for t in table_robot(sims, note)]
        robot += [(t, None) for t in table_robot_paired(sims, note)]
        robot.append((table_robot_failures(sims), None))
        sections.append(("Robot grasping in simulation (paper Sec. IV-E)", robot))
    if paper_reference:
        if runs:
            sections.append(
                (
                    "Published (paper) vs this run",
                    [(t, None) for t in table_paper_comparison(runs, note=note)],
                )
            )
        published = paper_tables() + ([paper_robot_table()] if sims else [])
        sections.append(("Published (paper)", [(t, None) for t in published]))
    if runs:
        sections.append(("Runs", [(table_runs(runs), None)]))

    lines = _header(paths, runs, skipped, duplicates, sims, sweeps, in_sweeps)
    for heading, items in sections:
        lines += [f"## {heading}", ""]
        if not items:
            lines += ["(no results)", ""]
        for t, fig in items:
            md = to_markdown(t)
            written[f"tables/{t.name}.md"] = atomic_write_text(out / "tables" / f"{t.name}.md", md)
            written[f"tables/{t.name}.csv"] = to_csv(t, out / "tables" / f"{t.name}.csv")
            lines += [md, f"CSV: [tables/{t.name}.csv](tables/{t.name}.csv)"]
            if fig:
                lines += ["", f"![{t.title}]({fig})"]
            lines.append("")
    report = atomic_write_text(out / "report.md", "\n".join(lines))
    written["report.md"] = report
    # tables/ and figures/ belong to the report: drop what an earlier report left there, so the
    # folder never holds numbers that report.md does not show.
    current = {p.resolve() for p in written.values()}
    for sub, exts in (("tables", (".md", ".csv")), ("figures", (".png",))):
        for p in (out / sub).glob("*"):
            if p.is_file() and p.suffix in exts and p.resolve() not in current:
                p.unlink()
    log.info(f"report: {report} ({len(written)} files)")
    return written


def _as_list(value) -> list:
    if value is None:
        return []
    if isinstance(value, (str, Path)):
        return [value]
    return list(value)


def run_report(cfg) -> dict[str, Path]:
    """The body of ``src/report.py``: ``make_report`` + print report.md, or with ``compare`` set,
    ``compare_runs`` of its two runs (written to ``out``) + print the comparison."""
    compare = _as_list(cfg.get("compare"))
    if compare:
        if len(compare) != 2:
            raise ValueError(
                f"compare: needs exactly two runs (run dirs or metrics.json), got {len(compare)}: "
                f"{compare}"
            )
        result = compare_runs(compare[0], compare[1], out_dir=cfg.out)
        if cfg.get("print", True):
            print(result.describe())
        out = Path(cfg.out)
        return {"comparison.md": out / "comparison.md", "comparison.json": out / "comparison.json"}
    written = make_report(
        _as_list(cfg.runs),
        cfg.out,
        paper_reference=bool(cfg.get("paper_reference", True)),
        skip_bad=bool(cfg.get("skip_bad", False)),
        note=cfg.get("note"),
        dedupe=bool(cfg.get("dedupe", True)),
    )
    if cfg.get("print", True):
        print(written["report.md"].read_text(encoding="utf-8"))
    return written
