"""Result tables and figures: the paper's Tables I-III, Fig. 10/11 and Sec. IV-E, with statistics.

``python src/report.py runs=[...] out=<dir>`` -> ``make_report``; ``compare=[A,B]`` ->
``compare_runs``. Modules, in the order data flows:

- ``collect``: find and read metrics.json (through ``vergnet.results``) and per_image.csv;
- ``robot_collect``: simulated robot runs (summary.json + results.jsonl);
- ``keys``: what a result is (dataset, setting, variant, condition) and how it is labelled;
- ``cells``: how a number is shown (Wilson interval and n, seed spread, † flag), Markdown, CSV;
- ``paper``: the published numbers, one home;
- ``tables`` (Tables I/II, threshold grid, runs), ``ablation`` (Table III + paired tests + power),
  ``comparison`` (published vs this run), ``sweeps`` (Optuna), ``robot`` (simulation tables);
- ``paired``: paired comparisons (exact McNemar + Newcombe), per seed and pooled;
- ``figures``: matplotlib (Agg canvas, no pyplot state), accuracy axes fixed to 0-100 %;
- ``make``: ``make_report`` and ``run_report``.

Only numpy, matplotlib, PyYAML and (for the Optuna importance) optuna + scikit-learn: no torch.
"""

from vergnet.report.ablation import table_ablation, table_ablation_tests
from vergnet.report.cells import Cell, Table, to_csv, to_markdown
from vergnet.report.collect import (
    MetricsCollection,
    Run,
    collect_metrics,
    load_run,
    unique_evaluations,
)
from vergnet.report.comparison import paper_tables, table_paper_comparison
from vergnet.report.figures import (
    figure_accuracy_vs_gamma,
    figure_threshold_grid,
    plot_accuracy_vs_gamma,
    plot_threshold_grid,
)
from vergnet.report.make import make_report, run_report
from vergnet.report.paired import RunComparison, compare_runs
from vergnet.report.robot import table_robot, table_robot_failures, table_robot_paired
from vergnet.report.robot_collect import SimRun, collect_sim
from vergnet.report.sweeps import (
    OptunaSweep,
    find_sweeps,
    param_importance,
    read_sweep,
    table_sweep,
)
from vergnet.report.tables import table_models_by_gamma, table_runs, table_threshold_grid

__all__ = [
    "Cell",
    "MetricsCollection",
    "OptunaSweep",
    "Run",
    "RunComparison",
    "SimRun",
    "Table",
    "collect_metrics",
    "collect_sim",
    "compare_runs",
    "figure_accuracy_vs_gamma",
    "figure_threshold_grid",
    "find_sweeps",
    "load_run",
    "make_report",
    "paper_tables",
    "param_importance",
    "plot_accuracy_vs_gamma",
    "plot_threshold_grid",
    "read_sweep",
    "run_report",
    "table_ablation",
    "table_ablation_tests",
    "table_models_by_gamma",
    "table_paper_comparison",
    "table_robot",
    "table_robot_failures",
    "table_robot_paired",
    "table_runs",
    "table_sweep",
    "table_threshold_grid",
    "to_csv",
    "to_markdown",
    "unique_evaluations",
]
