"""Optuna sweeps in the report, from fake sweep folders laid out as hydra-optuna-sweeper does:
multirun.yaml, optimization_results.yaml, <n>/.hydra/overrides.yaml, <n>/metrics.json."""

from __future__ import annotations

import csv
import json
import random
from pathlib import Path

import pytest
import yaml

from test_report import fake_v2, table_rows, wilson_text, write_run
from vergnet.report import (
    collect_metrics,
    find_sweeps,
    make_report,
    param_importance,
    read_sweep,
    table_models_by_gamma,
    table_sweep,
    to_csv,
    to_markdown,
)

SPACE = {
    "optimizer.lr": "tag(log, interval(1e-4, 1e-2))",
    "loss.lam": "interval(0.5, 2.0)",
    "width": "choice(0.25, 0.5, 1.0)",
}


def make_sweep(
    root: Path, n: int = 12, finished: bool = True, multirun: bool = False, fixed: dict = None
) -> Path:
    """Trial k: random lr and width, lam; the objective is lam / 2.5 alone (val accuracy).

    As hydra-optuna-sweeper 1.3 leaves it: the sweeper's config in each trial's
    .hydra/hydra.yaml (``multirun=True``: in a multirun.yaml instead, as the basic sweeper does);
    ``fixed``: sweeper params given a plain value on the command line (not searched).
    """
    sweep = root / "multiruns" / "2024-01-01_optuna"
    sweep.mkdir(parents=True)
    space = {**SPACE, **{k: "choice(0.25, 0.5, 1.0)" for k in fixed or {}}}
    sweeper = {
        "_target_": "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper",
        "direction": "maximize",
        "params": space,
    }
    if multirun:
        cfg = {"hydra": {"sweeper": sweeper}, "optimized_metric": "val/grasp_acc"}
        (sweep / "multirun.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    rng = random.Random(0)
    best = None
    for k in range(n):
        params = {
            "optimizer.lr": 10 ** rng.uniform(-4, -2),
            "loss.lam": rng.uniform(0.5, 2.0),
            "width": rng.choice([0.25, 0.5, 1.0]),
        }
        objective = params["loss.lam"] / 2.5
        trial = sweep / str(k)
        (trial / ".hydra").mkdir(parents=True)
        overrides = [f"{key}={value}" for key, value in {**params, **(fixed or {})}.items()]
        overrides.append("hparams_search=optuna")
        (trial / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        if not multirun:
            hydra_cfg = {"hydra": {"sweeper": sweeper, "overrides": {"task": overrides}}}
            (trial / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump(hydra_cfg, sort_keys=False))
            config = {"optimized_metric": "val/grasp_acc", "seed": 42}
            (trial / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
        if k == n - 1:  # failed trial: nothing written
            continue
        if k == n - 2:  # no metrics.json (test: false), only the training summary
            summary = {"metrics": {"val/grasp_acc": objective}}
            (trial / "train_summary.json").write_text(json.dumps(summary))
        else:
            r = fake_v2(successes=10 + k % 20, n=30, seed=k)
            r.update(val_grasp_accuracy=objective, val_images=27)
            write_run(sweep, str(k), r)
        if best is None or objective > best[1]:
            best = (params, objective)
    if finished:
        results = {"name": "optuna", "best_params": best[0], "best_value": best[1]}
        (sweep / "optimization_results.yaml").write_text(yaml.safe_dump(results))
    return sweep


@pytest.mark.parametrize("multirun", [False, True])
def test_read_sweep(tmp_path, multirun):
    sweep_dir = make_sweep(tmp_path, multirun=multirun)
    assert find_sweeps([tmp_path]) == [sweep_dir.resolve()]
    sweep = read_sweep(sweep_dir)
    assert sweep.params == list(SPACE) and len(sweep.trials) == 12
    assert [t.number for t in sweep.trials] == list(range(12))
    assert sweep.trials[0].params["width"] in (0.25, 0.5, 1.0)
    assert sweep.trials[10].run is None and sweep.trials[10].objective is not None
    assert "failed or still running" in sweep.trials[11].problem
    best = sweep.best_trial()
    assert best.objective == max(t.objective for t in sweep.trials if t.objective is not None)
    assert {k: best.params[k] for k in SPACE} == pytest.approx(sweep.best_params)
    assert best.params["hparams_search"] == "optuna"  # fixed overrides are read, not searched


def test_sweep_table_marks_the_best_trial(tmp_path):
    sweep = read_sweep(make_sweep(tmp_path))
    trials, _ = table_sweep(sweep)
    rows = table_rows(to_markdown(trials))
    assert rows[0][:5] == ["best", "trial", "optimizer.lr", "loss.lam", "width"]
    assert rows[0][5:8] == [
        "objective: val/grasp_acc %",
        "evaluated split",
        "accuracy % [95 % CI] (n)",
    ]
    best = sweep.best_trial()
    marked = [r for r in rows[1:] if r[0] == "★"]
    assert len(marked) == 1 and marked[0][1] == str(best.number)
    row0 = rows[1]
    assert row0[5] == f"{100 * sweep.trials[0].objective:.1f} (n=27)"
    assert row0[6] == "test" and row0[7] == wilson_text(10, 30)
    assert rows[-1][8].startswith("no metrics.json")
    assert "interval(0.5, 2.0)" in trials.caption and "best_value" in trials.notes[0]
    with open(to_csv(trials, tmp_path / "t.csv"), newline="", encoding="utf-8") as f:
        first = next(csv.DictReader(f))
    assert float(first["loss.lam"]) == sweep.trials[0].params["loss.lam"]  # unrounded
    assert first["successes"] == "10" and first["images"] == "30"


def test_parameter_importance_finds_the_one_that_matters(tmp_path):
    pytest.importorskip("sklearn", reason="optuna's importance evaluators need scikit-learn")
    sweep = read_sweep(make_sweep(tmp_path, n=24))
    importance, how = param_importance(sweep)
    assert set(importance) == set(SPACE)
    assert sum(importance.values()) == pytest.approx(1.0)
    assert max(importance, key=importance.get) == "loss.lam" and importance["loss.lam"] > 0.6
    assert "ImportanceEvaluator" in how and "23 trials" in how
    _, table = table_sweep(sweep)
    assert table_rows(to_markdown(table))[1][0] == "loss.lam"


def test_fixed_sweeper_parameter_is_not_searched(tmp_path):
    for finished in (True, False):
        sweep = read_sweep(
            make_sweep(tmp_path / str(finished), finished=finished, fixed={"model.width": 0.5})
        )
        assert sweep.params == list(SPACE) and sweep.fixed == {"model.width": 0.5}
        trials, _ = table_sweep(sweep)
        assert "fixed on the command line: model.width=0.5" in trials.caption
        assert "model.width" not in trials.header


def test_importance_needs_trials(tmp_path):
    sweep = read_sweep(make_sweep(tmp_path, n=2))
    assert param_importance(sweep) == ({}, "not computed: needs 2 or more finished trials, has 1")
    sweep = read_sweep(make_sweep(tmp_path / "flat", n=5))
    for t in sweep.trials:
        t.objective = None if t.objective is None else 0.0
    assert param_importance(sweep)[1] == "not computed: all 4 trials have the same objective"


def test_running_study_and_trials_kept_out_of_the_main_tables(tmp_path):
    make_sweep(tmp_path / "logs", n=5, finished=False)
    write_run(tmp_path / "logs" / "runs", "plain", fake_v2(successes=21, n=30))
    sweep = read_sweep(find_sweeps([tmp_path])[0])
    assert sweep.best_params is None and sweep.best_trial() is not None
    written = make_report([tmp_path / "logs"], tmp_path / "out", paper_reference=False)
    report = written["report.md"].read_text(encoding="utf-8")
    assert "1 Optuna sweep(s) with 5 trials; their 3 result(s) appear only in the sweep tables" in (
        report
    )
    assert (
        "## Optuna sweeps" in report
        and "best objective (optimization_results.yaml absent" in report
    )
    # Table I holds the plain run only (n=1), not 1 + 3 trials with different hyper-parameters.
    table = next(
        p
        for k, p in written.items()
        if k.startswith("tables/accuracy_by_gamma") and k.endswith(".md")
    )
    assert table_rows(table.read_text(encoding="utf-8"))[1][3] == wilson_text(21, 30)
    assert len(collect_metrics([tmp_path / "logs"])) == 4
    assert len(table_models_by_gamma(collect_metrics([tmp_path / "logs"]))) == 1
