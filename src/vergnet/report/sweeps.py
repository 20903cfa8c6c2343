"""Optuna sweeps (``python src/train.py -m hparams_search=optuna``): trials, best trial, importance.

A sweep folder (a multirun dir) holds one folder per trial with ``.hydra/overrides.yaml`` (the
trial's sampled parameters), ``.hydra/hydra.yaml`` (the sweeper's config: search space,
direction) and, like any run, ``metrics.json`` / ``per_image.csv`` (or at least
``train_summary.json``), and ``optimization_results.yaml`` (``best_params``, ``best_value``) once
the study has finished; hydra-optuna-sweeper 1.3 writes no ``multirun.yaml`` (read when present).
The report shows:

- a table of trials: the sampled parameters, the objective (validation accuracy: metrics.json
  ``val_grasp_accuracy``, else ``train_summary.json``'s optimised metric), the evaluated split's
  accuracy with its Wilson interval, the best trial marked ★;
- the parameter importance, from an in-memory optuna study rebuilt from the trials
  (``optuna.trial.create_trial`` + ``study.add_trial``). optuna 2.10's importance evaluators both
  fit scikit-learn random forests: fANOVA (optuna's default) is tried first; with the installed
  scikit-learn 1.9 it fails inside optuna (a tree's value array changed shape), and the report
  then uses ``MeanDecreaseImpurityImportanceEvaluator``, and says which one it used.

Trials have different hyper-parameters, so they never enter the Tables I-III cells.
"""

from __future__ import annotations

import json
import logging
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from vergnet.report.cells import Cell, Table, slug
from vergnet.report.collect import Run, load_run
from vergnet.report.keys import dataset_key, dataset_label, setting_caption, setting_key
from vergnet.results import METRICS_FILE, ResultError

log = logging.getLogger(__name__)

RESULTS_FILE = "optimization_results.yaml"
MULTIRUN_FILE = "multirun.yaml"
BEST_MARK = "★"


@dataclass
class Trial:
    """One trial folder: its sampled parameters, its result (if any) and its objective."""

    number: int
    run_dir: Path
    params: dict
    run: Run | None = None
    objective: float | None = None  # a fraction (validation grasp accuracy)
    problem: str | None = None


@dataclass
class OptunaSweep:
    sweep_dir: Path
    params: list[str]  # the search space's parameter names, in the sweeper's order
    search_space: dict[str, str]  # name -> the sweeper's expression, e.g. "interval(0.5, 2.0)"
    direction: str = "maximize"
    objective_name: str = "val/grasp_acc"
    best_params: dict | None = None
    best_value: float | None = None
    trials: list[Trial] = field(default_factory=list)
    fixed: dict = field(default_factory=dict)  # sweeper params fixed on the command line

    @property
    def trial_dirs(self) -> set[Path]:
        return {t.run_dir.resolve() for t in self.trials}

    def best_trial(self) -> Trial | None:
        """The trial ``optimization_results.yaml`` names, else the best objective."""
        if self.best_params:
            for t in self.trials:
                if all(_same(t.params.get(k), v) for k, v in self.best_params.items()):
                    return t
        scored = [t for t in self.trials if t.objective is not None]
        if not scored:
            return None
        pick = max if self.direction == "maximize" else min
        return pick(scored, key=lambda t: t.objective)


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return str(a) == str(b)


def _load_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ResultError(path, f"not readable YAML ({err})") from err
    if not isinstance(data, dict):
        raise ResultError(path, f"expected a mapping, got {type(data).__name__}")
    return data


def _sweeper_of(cfg: dict) -> dict:
    sweeper = (cfg.get("hydra") or {}).get("sweeper") if isinstance(cfg, dict) else None
    return sweeper if isinstance(sweeper, dict) else {}


def _is_optuna(path: Path) -> bool:
    """Does this multirun.yaml / .hydra/hydra.yaml name the Optuna sweeper?"""
    try:
        if "optuna" not in path.read_text(encoding="utf-8").lower():  # cheap test first
            return False
        return "optuna" in str(_sweeper_of(_load_yaml(path)).get("_target_", "")).lower()
    except (OSError, UnicodeDecodeError, ResultError):
        return False


def find_sweeps(paths) -> list[Path]:
    """Sweep folders under ``paths``: those with optimization_results.yaml, and those whose
    multirun.yaml or whose trials' .hydra/hydra.yaml name the Optuna sweeper (a study still
    running: the sweeper writes optimization_results.yaml at the end, and no multirun.yaml)."""
    found: set[Path] = set()
    for p in map(Path, paths):
        if not p.is_dir():
            continue
        found |= {f.parent.resolve() for f in p.rglob(RESULTS_FILE)}
        found |= {f.parent.resolve() for f in p.rglob(MULTIRUN_FILE) if _is_optuna(f)}
        found |= {
            f.parent.parent.parent.resolve()
            for f in p.rglob("hydra.yaml")
            if f.parent.name == ".hydra" and _is_optuna(f)
        }
    return sorted(found)


def _parse_override(item: str) -> tuple[str, object]:
    key, _, value = item.partition("=")
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError:
        parsed = value
    return key.lstrip("+~"), parsed


def _trial_dirs(sweep_dir: Path) -> list[Path]:
    return sorted(p for p in sweep_dir.iterdir() if (p / ".hydra").is_dir())


def _sweep_config(sweep_dir: Path) -> tuple[dict, str | None]:
    """(the sweeper's config, optimized_metric): from multirun.yaml when there is one, else
    from a trial's .hydra/hydra.yaml and .hydra/config.yaml (what hydra-optuna-sweeper leaves)."""
    multirun = sweep_dir / MULTIRUN_FILE
    if multirun.is_file():
        cfg = _load_yaml(multirun)
        return _sweeper_of(cfg), cfg.get("optimized_metric")
    for trial in _trial_dirs(sweep_dir):
        hydra_yaml, config_yaml = trial / ".hydra" / "hydra.yaml", trial / ".hydra" / "config.yaml"
        if hydra_yaml.is_file():
            metric = (
                _load_yaml(config_yaml).get("optimized_metric") if config_yaml.is_file() else None
            )
            return _sweeper_of(_load_yaml(hydra_yaml)), metric
    return {}, None


def read_sweep(sweep_dir: str | Path) -> OptunaSweep:
    """An Optuna sweep folder -> OptunaSweep (trials sorted by number); ResultError if unreadable.

    The searched parameters are ``best_params``' keys when the study finished; else the
    sweeper's ``params`` whose values differ between trials. A sweeper parameter given a plain
    value on the command line is fixed, not searched (the sweeper drops it): ``sweep.fixed``.
    """
    sweep_dir = Path(sweep_dir)
    sweeper, metric = _sweep_config(sweep_dir)
    space = {str(k): str(v) for k, v in (sweeper.get("params") or {}).items()}
    direction = str(sweeper.get("direction", "maximize"))
    best_params = best_value = None
    if (sweep_dir / RESULTS_FILE).is_file():
        res = _load_yaml(sweep_dir / RESULTS_FILE)
        best_params, best_value = res.get("best_params"), res.get("best_value")
        if not isinstance(best_params, dict):
            raise ResultError(sweep_dir / RESULTS_FILE, "has no best_params mapping")
    sweep = OptunaSweep(
        sweep_dir, [], space, direction, str(metric or "val/grasp_acc"), best_params, best_value
    )
    sweep.trials = sorted(
        (_read_trial(d, sweep) for d in _trial_dirs(sweep_dir)), key=lambda t: t.number
    )
    values: dict[str, set] = {}
    for t in sweep.trials:
        for k, v in t.params.items():
            values.setdefault(k, set()).add(json.dumps(v, default=str))
    if best_params:
        sweep.params = [k for k in space if k in best_params]
        sweep.params += [k for k in best_params if k not in space]
    else:
        candidates = list(space) or sorted(values)
        sweep.params = [
            k for k in candidates if len(values.get(k, ())) > 1 or len(sweep.trials) < 2
        ]
    sweep.fixed = {
        k: sweep.trials[0].params[k]
        for k in space
        if k not in sweep.params and sweep.trials and k in sweep.trials[0].params
    }
    sweep.search_space = {k: v for k, v in space.items() if k in sweep.params}
    return sweep


def _read_trial(trial_dir: Path, sweep: OptunaSweep) -> Trial:
    number = int(trial_dir.name) if trial_dir.name.isdigit() else -1
    overrides = trial_dir / ".hydra" / "overrides.yaml"
    try:
        items = yaml.safe_load(overrides.read_text()) or []
    except (OSError, yaml.YAMLError) as err:
        return Trial(number, trial_dir, {}, problem=f"{overrides}: unreadable ({err})")
    params = dict(_parse_override(str(i)) for i in items)
    trial = Trial(number, trial_dir, params)
    if (trial_dir / METRICS_FILE).is_file():
        try:
            trial.run = load_run(trial_dir / METRICS_FILE)
            trial.objective = trial.run.val_grasp_accuracy
        except ResultError as err:
            trial.problem = str(err)
    summary = trial_dir / "train_summary.json"
    if trial.objective is None and summary.is_file():
        try:
            value = json.loads(summary.read_text())["metrics"].get(sweep.objective_name)
            trial.objective = None if value is None else float(value)
        except (OSError, ValueError, KeyError, TypeError) as err:
            trial.problem = trial.problem or f"{summary}: unreadable ({err})"
    if trial.run is None and trial.objective is None and trial.problem is None:
        trial.problem = "no metrics.json or train_summary.json (failed or still running)"
    return trial


# ---------------------------------------------------------------------------------------------
# Parameter importance


def _distributions(sweep: OptunaSweep, trials: list[Trial]) -> dict:
    """optuna distributions of the search space: the sweeper's own parser when available, else
    inferred from the values seen (numbers: uniform over their range; others: categorical)."""
    from optuna.distributions import CategoricalDistribution, UniformDistribution

    dists = {}
    try:
        from hydra_plugins.hydra_optuna_sweeper._impl import create_params_from_overrides

        dists, _ = create_params_from_overrides([f"{k}={v}" for k, v in sweep.search_space.items()])
    except Exception as err:  # the plugin's private parser moved or refused the expression
        log.info(f"search space not parsed ({err}): inferring it from the trials")
    for name in sweep.params:
        values = [t.params[name] for t in trials]
        if name in dists and all(_fits(dists[name], v) for v in values):
            continue
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            lo, hi = float(min(values)), float(max(values))
            dists[name] = UniformDistribution(lo, hi if hi > lo else lo + 1.0)
        else:  # categorical by the printed value
            dists[name] = CategoricalDistribution(sorted({str(v) for v in values}))
    return {k: dists[k] for k in sweep.params}


def _fits(dist, value) -> bool:
    try:
        return bool(dist._contains(dist.to_internal_repr(value)))
    except (ValueError, TypeError):
        return False


def _trial_params(t: Trial, dists: dict) -> dict:
    """The trial's values as its distributions hold them (str for an inferred categorical)."""
    return {k: t.params[k] if _fits(d, t.params[k]) else str(t.params[k]) for k, d in dists.items()}


def param_importance(sweep: OptunaSweep) -> tuple[dict[str, float], str]:
    """({parameter: importance (sums to 1)}, which evaluator); ({}, why not) when impossible."""
    trials = [
        t
        for t in sweep.trials
        if t.objective is not None and all(k in t.params for k in sweep.params)
    ]
    if len(trials) < 2 or not sweep.params:
        return {}, f"not computed: needs 2 or more finished trials, has {len(trials)}"
    if len({t.objective for t in trials}) == 1:
        return {}, f"not computed: all {len(trials)} trials have the same objective"
    try:
        import optuna
    except ImportError:
        return {}, "not computed: optuna is not installed"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # create_trial / add_trial are "experimental" in 2.10
        dists = _distributions(sweep, trials)
        study = optuna.create_study(direction=sweep.direction)
        for t in trials:
            trial = optuna.trial.create_trial(
                params=_trial_params(t, dists), distributions=dists, value=t.objective
            )
            study.add_trial(trial)
        tried = []
        for name in ("FanovaImportanceEvaluator", "MeanDecreaseImpurityImportanceEvaluator"):
            evaluator = getattr(optuna.importance, name)(seed=0)
            try:
                found = optuna.importance.get_param_importances(study, evaluator=evaluator)
            except (
                Exception
            ) as err:  # e.g. ImportError: scikit-learn missing; fANOVA vs new sklearn
                tried.append(f"{name} failed ({type(err).__name__}: {str(err)[:120]})")
                continue
            how = f"optuna {optuna.__version__} {name} (seed 0) on {len(trials)} trials"
            return dict(found), how + (f"; {'; '.join(tried)}" if tried else "")
    return {}, "not computed: " + "; ".join(tried)


# ---------------------------------------------------------------------------------------------
# Tables


def _value_text(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "–" if v is None else str(v)


def table_sweep(sweep: OptunaSweep, note: str | None = None) -> list[Table]:
    """[trials table, importance table] of one sweep."""
    best = sweep.best_trial()
    runs = [t.run for t in sweep.trials if t.run is not None]
    rows, raw = [], []
    for t in sweep.trials:
        r = t.run
        test = Cell.accuracy().add_run(r) if r is not None else None
        obj = "–" if t.objective is None else f"{100 * t.objective:.1f}"
        if r is not None and r.val_images:
            obj += f" (n={r.val_images})"
        mark = BEST_MARK if t is best else ""
        values = [t.params.get(k) for k in sweep.params]
        split = r.split if r is not None else "–"
        rows.append(
            [mark, str(t.number), *map(_value_text, values), obj, split, test]
            + [t.problem or "", str(t.run_dir)]
        )
        ci = test.interval if test is not None else None
        raw.append(
            [mark, t.number, *values, None if t.objective is None else 100 * t.objective]
            + [r.val_images if r else None, split if r else None]
            + [100 * r.grasp_accuracy if r else None, r.num_successes if r else None]
            + [r.num_images if r else None, ci[0] if ci else None, ci[1] if ci else None]
            + [t.problem or "", str(t.run_dir)]
        )
    csv_header = ["best", "trial", *sweep.params, f"{sweep.objective_name} %", "val images"]
    csv_header += ["evaluated split", "accuracy %", "successes", "images", "ci_low", "ci_high"]
    csv_header += ["problem", "folder"]
    header = ["best", "trial", *sweep.params, f"objective: {sweep.objective_name} %"]
    header += ["evaluated split", "accuracy % [95 % CI] (n)", "problem", "folder"]
    where = sorted({dataset_label(dataset_key(r)) for r in runs})
    settings = sorted({setting_caption(setting_key(r), set()) for r in runs})
    space = ", ".join(f"{k} ∈ {v}" for k, v in sweep.search_space.items()) or "not recorded"
    if sweep.fixed:
        space += "; fixed on the command line: " + ", ".join(
            f"{k}={v}" for k, v in sweep.fixed.items()
        )
    caption = (
        f"Source: Optuna sweep `{sweep.sweep_dir}` ({sweep.direction} {sweep.objective_name}), "
        f"{len(sweep.trials)} trials; data: {', '.join(where) or 'no metrics.json'}"
        + (f", {note}" if note else "")
        + f"; evaluation: {'; '.join(settings) or '–'}; search space: {space}. Objective: the "
        "validation accuracy the sweeper maximised; the accuracy column is the split each trial "
        "evaluated (choose on validation, report test once, for the winner)."
    )
    notes = []
    if sweep.best_params is not None:
        notes.append(
            f"{BEST_MARK} best trial per `{RESULTS_FILE}`: best_value = {sweep.best_value}, "
            f"best_params = {sweep.best_params}."
        )
    elif best is not None:
        notes.append(
            f"{BEST_MARK} best objective ({RESULTS_FILE} absent: the study may be running)."
        )
    if any(r.checkpoint_selection == "test" for r in runs):
        notes.append(
            "Some trials chose their checkpoint on the test split: the objective is then a test number."
        )
    name = slug("optuna", sweep.sweep_dir.name)
    title = f"Optuna sweep — {sweep.sweep_dir.name}"
    trials = Table(name, title, caption, header, rows, notes=notes, csv=(csv_header, raw))

    importance, how = param_importance(sweep)
    rank = sorted(importance.items(), key=lambda kv: -kv[1])
    imp_rows = [[k, f"{v:.3f}"] for k, v in rank]
    imp = Table(
        name + "_importance",
        f"Parameter importance — {sweep.sweep_dir.name}",
        f"Importance of each searched parameter for the objective ({how}); fractions summing to 1. "
        "With few trials this is a rough guide, not a measurement.",
        ["parameter", "importance"],
        imp_rows,
        csv=(["parameter", "importance"], [[k, float(v)] for k, v in rank]),
    )
    return [trials, imp]
