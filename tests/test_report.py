"""Result tables and figures (vergnet.report) from fake metrics.json in evaluation's schema.

The helpers here (``fake_result``, ``fake_v2``, ``write_run``, ``write_outcomes``, ``wilson_text``,
``table_rows``) are shared by the other tests/test_report_*.py files. ``fake_result`` writes a
first-wave (schema 1) file, as the old evaluation did; ``fake_v2`` the current schema with counts.
"""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import cv2
import pytest
from scipy.stats import binomtest

import cli
from vergnet.report import (
    Cell,
    collect_metrics,
    make_report,
    table_ablation,
    table_models_by_gamma,
    table_threshold_grid,
    to_csv,
    to_markdown,
)

ROOT = Path(__file__).resolve().parents[1]
_CKPT = itertools.count()
IOUS, ANGLES = [0.25, 0.3, 0.35], [30.0, 25.0, 20.0]


_DEFAULT_TRAINING = {  # the defaults' recipe, as evaluation records it
    "loss": {"kind": "smooth_l1", "reduction": "sum", "lam": 1.0, "mu": 0.9},
    "exposure_level": 0.6,
}


def fake_result(
    model: str = "vergnet",
    accuracy: float = 0.9,
    gamma: float = 1.5,
    crop: str = "gt_center",
    modality: str = "rgbd",
    bfe: bool = False,
    fmt: str = "cornell",
    synthetic: bool = True,
    ms: float = 10.0,
    min_distance: int = 20,
    checkpoint: str | None = None,
    training: dict | None = None,
    **lowlight_changes,
) -> dict:
    """A metrics.json dict with exactly the keys vergnet.evaluation.evaluate writes."""
    lowlight = {
        "mode": "gamma",
        "gamma": gamma,
        "noise_mean": 0.0,
        "noise_std": 0.03,
        "light_level": 0.1,
        "full_well": 1000.0,
        "read_noise": 2.0,
        "bits": 8,
        "seed": 0,
        **lowlight_changes,
    }
    # Grid: accuracy at the loosest pair, 1 point lower per stricter step (distinct values).
    grid = [[max(0.0, accuracy - 0.01 * (i + a)) for a in range(3)] for i in range(3)]
    flat = {
        f"iou{i:g}_ang{a:g}": grid[x][y] for x, i in enumerate(IOUS) for y, a in enumerate(ANGLES)
    }
    return {
        "model": model,
        "num_parameters": 1000,
        # A distinct checkpoint per call unless given: repeated runs are different models (seeds).
        "checkpoint": checkpoint or f"/x/{next(_CKPT)}.ckpt",
        "split": "test",
        "num_images": 100,
        "grasp_accuracy": accuracy,
        "iou_threshold": 0.25,
        "angle_threshold": 30.0,
        "top_k": 1,
        "grid": {
            "iou_thresholds": IOUS,
            "angle_thresholds": ANGLES,
            "accuracy": grid,
            "flat": flat,
        },
        "decode": {
            "opening_scale": 150.0,
            "quality_sigma": 2.0,
            "angle_sigma": 2.0,
            "opening_sigma": 1.0,
            "min_distance": min_distance,
            "threshold": 0.2,
            "border": 0,
            "top_k": 1,
            "jaw_rule": "ratio",
            "jaw_ratio": 0.5,
            "jaw_px": 20.0,
        },
        "crop_mode": crop,
        "modality": modality,
        "lowlight": lowlight,
        "enhancement_trained": bfe,
        "training": training or _DEFAULT_TRAINING,
        "data": {
            "format": fmt,
            "synthetic": {"num_images": 300, "seed": 0} if synthetic else None,
            "modality": modality,
            "input_size": 112,
            "crop_size": 300,
            "train_crop": "random",
            "eval_crop": crop,
            "lowlight": lowlight,
            "split": {"mode": "image"},
            "summary": {"root": "/x", "images": 300, "problems": 0},
        },
        "inference_ms_per_image": ms,
        "inference_device": "cpu",
        "experiment": None,
        "tags": [],
    }


def write_run(root: Path, name: str, result: dict) -> Path:
    path = root / name / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2))
    return path


def fake_v2(
    model: str = "vergnet",
    successes: int = 27,
    n: int = 30,
    seed: int | None = None,
    selection: str = "val",
    warnings: tuple = (),
    source: str | None = None,
    timing: dict | None = None,
    **kwargs,
) -> dict:
    """A schema 2 metrics.json: counts, interval, seed, selection, warnings, data source."""
    r = fake_result(model, successes / n, **kwargs)
    lo, hi = binomtest(successes, n).proportion_ci(method="wilson") if n else (0.0, 1.0)
    r.update(
        schema_version=2,
        num_images=n,
        num_successes=successes,
        accuracy_ci95=[float(lo), float(hi)],
        seed=seed,
        checkpoint_selection=selection,
        warnings=list(warnings),
        inference_timing=timing or {},
    )
    if source:
        r["data"]["source"] = source
        r["data"]["synthetic"] = None if source != "synthetic" else r["data"]["synthetic"]
    return r


def write_outcomes(run_dir: Path, outcomes: dict[str, bool]) -> Path:
    """per_image.csv with the id and success columns (the others left empty)."""
    from vergnet.results import write_per_image

    run_dir.mkdir(parents=True, exist_ok=True)
    return write_per_image(run_dir, [{"id": k, "success": int(v)} for k, v in outcomes.items()])


def wilson_text(k: int, n: int) -> str:
    """The cell text of k/n, the interval from scipy's Wilson (an independent reference)."""
    ci = binomtest(k, n).proportion_ci(method="wilson")
    return f"{100 * k / n:.1f} [{100 * ci.low:.1f}, {100 * ci.high:.1f}] (n={n})"


def lead(text: str) -> str:
    """The number a cell starts with: "95.0 [88.8, 97.8] (n=100)" -> "95.0"."""
    return text.split()[0]


# Table I layout: 2 models x 3 gammas; GR-ConvNet at g=1.5 twice (seeds 0.9 and 0.8).
ACC = {
    ("grconvnet", 1.2): [0.95],
    ("grconvnet", 1.5): [0.9, 0.8],
    ("grconvnet", 1.8): [0.7],
    ("vergnet", 1.2): [0.97],
    ("vergnet", 1.5): [0.93],
    ("vergnet", 1.8): [0.91],
}


@pytest.fixture
def runs(tmp_path) -> Path:
    """A multirun dir: Table I runs, ablation runs (VERGNet depth / rgbd without B_FE), and a
    second crop mode for one model."""
    root = tmp_path / "multiruns" / "2024-01-01_00-00-00_abc123"
    k = 0
    for (model, gamma), values in ACC.items():
        for acc in values:
            bfe = model == "vergnet"
            write_run(root, str(k), fake_result(model, acc, gamma, bfe=bfe, ms=5.0 + k))
            k += 1
    write_run(root, str(k), fake_result("vergnet", 0.85, 1.5, modality="depth"))
    write_run(root, str(k + 1), fake_result("vergnet", 0.88, 1.5, modality="rgbd"))
    write_run(root, str(k + 2), fake_result("grconvnet", 0.5, 1.5, crop="image_center"))
    return root


def table_rows(markdown: str) -> list[list[str]]:
    """Rows of the GitHub table in ``markdown`` (header first, separator dropped)."""
    lines = [line for line in markdown.splitlines() if line.startswith("|")]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    return [rows[0], *rows[2:]]


def test_cell_mean_std():
    cell = Cell([90.0, 80.0])
    assert cell.mean == pytest.approx(85.0)
    assert cell.std == pytest.approx(7.0710678)  # sample std: sqrt(50)
    assert cell.text() == "85.0 ± 7.1 (n=2)"
    assert Cell([90.0]).text() == "90.0"
    assert Cell().text() == "–"


def test_models_by_gamma_table(runs):
    results = collect_metrics([runs])
    assert len(results) == 10
    tables = table_models_by_gamma(results, note="CPU-sized runs")
    # Two crop modes -> two tables, never mixed.
    assert len(tables) == 2
    gt = next(t for t in tables if "gt_center" in t.title)
    center = next(t for t in tables if "image_center" in t.title)
    md = to_markdown(gt)
    rows = table_rows(md)
    assert rows[0] == ["model", "modality", "B_FE", "g=1.2", "g=1.5", "g=1.8", "ms/image", "device"]
    by_row = {(r[0], r[1], r[2]): r for r in rows[1:]}
    assert set(by_row) == {
        ("GR-ConvNet", "RGB-D", "–"),
        ("VERGNet", "Depth", "–"),
        ("VERGNet", "RGB-D", "–"),
        ("VERGNet", "RGB-D", "✓"),
    }
    # One run: accuracy [Wilson 95 %] (n images); two runs without seeds: mean ± std (n runs).
    assert by_row["GR-ConvNet", "RGB-D", "–"][3:6] == [
        wilson_text(95, 100),
        "85.0 ± 7.1 (n=2 runs)",
        wilson_text(70, 100),
    ]
    assert [lead(c) for c in by_row["VERGNet", "RGB-D", "✓"][3:6]] == ["97.0", "93.0", "91.0"]
    assert by_row["VERGNet", "Depth", "–"][3:6] == ["–", wilson_text(85, 100), "–"]
    # ms: mean of the row's runs (GR-ConvNet runs k=0..3 -> 5, 6, 7, 8 ms).
    assert by_row["GR-ConvNet", "RGB-D", "–"][6] == "6.5 ± 1.3 (n=4)"
    # Paper row order: GR-ConvNet before VERGNet; Depth before RGB-D; no B_FE before B_FE.
    assert [r[:3] for r in rows[1:]][0] == ["GR-ConvNet", "RGB-D", "–"]
    assert [r[1:3] for r in rows[2:]] == [["Depth", "–"], ["RGB-D", "–"], ["RGB-D", "✓"]]
    # The caption names the source settings.
    for text in (
        "synthetic data in Cornell format",
        "CPU-sized runs",
        "gt_center crop",
        "IoU>0.25 & angle<30°",
        "decode min_distance=20 threshold=0.2",
        "N(0, 0.03)",
        "n = 100 images per run",
    ):
        assert text in gt.caption, text
    assert "image_center crop" in center.caption and "gt_center" not in center.caption
    assert table_rows(to_markdown(center))[1][3:5] == [wilson_text(50, 100), "10.0"]


def test_csv_round_trip(runs, tmp_path):
    tables = table_models_by_gamma(collect_metrics([runs]))
    gt = next(t for t in tables if "gt_center" in t.title)
    path = to_csv(gt, tmp_path / "t.csv")
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    row = next(r for r in rows if r["model"] == "GR-ConvNet")
    assert float(row["g=1.5"]) == pytest.approx(85.0)
    assert float(row["g=1.5 std"]) == pytest.approx(50**0.5)
    assert int(row["g=1.5 n"]) == 2
    assert float(row["g=1.2"]) == pytest.approx(95.0) and row["g=1.2 std"] == ""
    depth = next(r for r in rows if r["modality"] == "Depth")
    assert depth["g=1.2"] == "" and depth["g=1.2 n"] == "0"
    assert float(depth["g=1.5"]) == pytest.approx(85.0)


def test_decode_settings_never_mixed(tmp_path):
    write_run(tmp_path, "a", fake_result(accuracy=0.9, min_distance=20))
    write_run(tmp_path, "b", fake_result(accuracy=0.5, min_distance=10))
    tables = table_models_by_gamma(collect_metrics([tmp_path]))
    assert len(tables) == 2
    captions = sorted(t.caption for t in tables)
    assert "min_distance=10" in captions[0] and "min_distance=20" in captions[1]
    assert len({t.name for t in tables}) == 2  # distinct file names


def test_condition_columns_keep_noise_apart(tmp_path):
    write_run(tmp_path, "a", fake_result(accuracy=0.9, mode="none"))
    write_run(tmp_path, "b", fake_result(accuracy=0.8, gamma=1.5))
    write_run(tmp_path, "c", fake_result(accuracy=0.6, gamma=1.5, noise_std=0.05))
    write_run(tmp_path, "d", fake_result(accuracy=0.4, mode="physical", light_level=0.05))
    (table,) = table_models_by_gamma(collect_metrics([tmp_path]))
    rows = table_rows(to_markdown(table))
    assert rows[0][3:7] == ["normal light", "g=1.5 N(0, 0.03)", "g=1.5 N(0, 0.05)", "light=0.05"]
    assert [lead(c) for c in rows[1][3:7]] == ["90.0", "80.0", "60.0", "40.0"]


def test_ablation_table(runs):
    tables = table_ablation(collect_metrics([runs]), models=["vergnet"])
    assert len(tables) == 1  # the image_center run is GR-ConvNet: filtered out
    rows = table_rows(to_markdown(tables[0]))
    assert rows[0] == [
        "model",
        "modality",
        "B_FE",
        "synthetic (Cornell format), g=1.2",
        "synthetic (Cornell format), g=1.5",
        "synthetic (Cornell format), g=1.8",
    ]
    assert [[r[1], r[2], *map(lead, r[3:])] for r in rows[1:]] == [
        ["Depth", "–", "–", "85.0", "–"],
        ["RGB-D", "–", "–", "88.0", "–"],
        ["RGB-D", "✓", "97.0", "93.0", "91.0"],
    ]
    assert rows[1][4] == wilson_text(85, 100)


def test_ablation_datasets_are_columns(tmp_path):
    write_run(tmp_path, "c", fake_result(accuracy=0.9, fmt="cornell", synthetic=False))
    write_run(tmp_path, "j", fake_result(accuracy=0.8, fmt="jacquard", synthetic=False))
    (table,) = table_ablation(collect_metrics([tmp_path]))
    rows = table_rows(to_markdown(table))
    assert rows[0][3:] == ["Cornell, g=1.5", "Jacquard, g=1.5"]
    assert rows[1][3:] == [wilson_text(90, 100), wilson_text(80, 100)]


def test_threshold_grid_table(runs):
    tables = table_threshold_grid(collect_metrics([runs]))
    gt = next(t for t in tables if "gt_center" in t.title)
    rows = table_rows(to_markdown(gt))
    assert rows[0] == [
        "model",
        "modality",
        "B_FE",
        "condition",
        "IoU",
        "angle<30°",
        "angle<25°",
        "angle<20°",
    ]
    # VERGNet + B_FE at g=1.8: accuracy 0.91 minus 1 point per stricter step.
    block = [r for r in rows[1:] if r[0] == "VERGNet" and r[2] == "✓" and r[3] == "g=1.8"]
    assert [[r[4], *map(lead, r[5:])] for r in block] == [
        [">0.25", "91.0", "90.0", "89.0"],
        [">0.3", "90.0", "89.0", "88.0"],
        [">0.35", "89.0", "88.0", "87.0"],
    ]
    # Each grid entry counts its images once: 87 % of 100 -> Wilson of 87/100.
    assert block[2][7] == wilson_text(87, 100)
    # The duplicated GR-ConvNet g=1.5 cell: (90 and 80) -> 85 at the loosest pair.
    dup = next(r for r in rows[1:] if r[0] == "GR-ConvNet" and r[3] == "g=1.5" and r[4] == ">0.25")
    assert dup[5] == "85.0 ± 7.1 (n=2 runs)"


def test_same_checkpoint_counted_once(tmp_path):
    # A training run's own metrics.json and eval.py of the same checkpoint: one model, not n=2.
    write_run(tmp_path, "train", fake_result(accuracy=0.9, checkpoint="/x/a.ckpt"))
    write_run(tmp_path, "eval", fake_result(accuracy=0.9, checkpoint="/x/a.ckpt"))
    write_run(tmp_path, "eval_g18", fake_result(accuracy=0.7, gamma=1.8, checkpoint="/x/a.ckpt"))
    written = make_report([tmp_path], tmp_path / "out", paper_reference=False)
    report = written["report.md"].read_text(encoding="utf-8")
    assert "Counted once: 1 repeated evaluation" in report
    rows = table_rows(
        written["tables/accuracy_by_gamma_synthetic-cornell-format_gt-center.md"].read_text()
    )
    assert rows[1][3:5] == [wilson_text(90, 100), wilson_text(70, 100)]
    kept = make_report([tmp_path], tmp_path / "out2", paper_reference=False, dedupe=False)
    rows = table_rows(
        kept["tables/accuracy_by_gamma_synthetic-cornell-format_gt-center.md"].read_text()
    )
    assert rows[1][3] == "90.0 ± 0.0 (n=2 runs)"


def test_malformed_metrics_named(tmp_path, runs):
    bad = write_run(tmp_path / "more", "broken", {"model": "vergnet"})
    with pytest.raises(ValueError, match=r"broken.metrics\.json.*grasp_accuracy"):
        collect_metrics([runs, tmp_path / "more"])
    (tmp_path / "more" / "truncated").mkdir()
    (tmp_path / "more" / "truncated" / "metrics.json").write_text('{"model": ')
    results = collect_metrics([runs, tmp_path / "more"], skip_bad=True)
    assert len(results) == 10
    assert sorted(p.parent.name for p, _ in results.skipped) == ["broken", "truncated"]
    off = fake_result()
    off["grid"]["accuracy"][0][0] = -0.01
    write_run(tmp_path / "grid", "off", off)
    with pytest.raises(ValueError, match=r"off.metrics\.json.*outside \[0, 1\]"):
        collect_metrics([tmp_path / "grid"])
    with pytest.raises(FileNotFoundError, match="nowhere"):
        collect_metrics([tmp_path / "nowhere"])
    assert bad.is_file()
    assert len(collect_metrics([runs, runs / "0", runs / "0" / "metrics.json"])) == 10  # once each


def _assert_png(path: Path) -> None:
    image = cv2.imread(str(path))
    assert image is not None, path
    assert image.shape[0] > 200 and image.shape[1] > 300
    assert image.std() > 5  # not a blank canvas


def test_make_report(runs, tmp_path):
    out = tmp_path / "report"
    written = make_report([runs], out, note="CPU-sized runs")
    report = (out / "report.md").read_text(encoding="utf-8")
    assert written["report.md"] == out / "report.md"
    figures = [p for k, p in written.items() if k.startswith("figures/")]
    assert len(figures) == 4  # accuracy vs gamma and heatmap, per crop mode
    for p in figures:
        _assert_png(p)
        assert f"]({p.relative_to(out).as_posix()})" in report
    for key, path in written.items():
        assert path.is_file(), key
        if key.startswith("tables/") and key.endswith(".md"):
            assert (out / key).with_suffix(".csv").is_file()
    assert "85.0 ± 7.1 (n=2 runs)" in report
    # Published numbers beside this run's, labelled as such.
    assert "published (paper)" in report and "this run" in report
    cmp_md = next(
        p
        for k, p in written.items()
        if k.startswith("tables/paper_vs_this_run") and "gt-center" in k
    )
    rows = table_rows(cmp_md.read_text(encoding="utf-8"))
    grc = next(r for r in rows if r[0] == "GR-ConvNet")
    assert grc[3:9] == [
        "97.2",
        wilson_text(95, 100),
        "96.1",
        "85.0 ± 7.1 (n=2 runs)",
        "95.5",
        wilson_text(70, 100),
    ]
    alex = next(r for r in rows if r[0] == "AlexNet")
    assert alex[3:9] == ["72.3", "–", "68.3", "–", "63.1", "–"]
    # A second report into the same folder from fewer runs leaves no stale table behind.
    only_gt = tmp_path / "only_gt"
    for path in runs.rglob("metrics.json"):
        if json.loads(path.read_text())["crop_mode"] == "gt_center":
            write_run(only_gt, path.parent.name, json.loads(path.read_text()))
    again = make_report([only_gt], out)
    assert not any("image-center" in p.name for p in out.rglob("*.*"))
    assert sorted(out.rglob("*.*")) == sorted(again.values())
    # No paper reference: no published numbers.
    plain = make_report([runs], tmp_path / "plain", paper_reference=False)
    assert "published (paper)" not in plain["report.md"].read_text(encoding="utf-8")
    with pytest.raises(ValueError, match="no metrics.json, sim summary.json or Optuna sweep"):
        make_report([tmp_path / "plain" / "figures"], tmp_path / "empty")


def test_cli(runs, tmp_path):
    out = tmp_path / "cli"
    proc = cli.run(
        "report.py",
        f"runs=[{runs}]",
        f"out={out}",
        f"paths.log_dir={tmp_path / 'logs'}",
        "note=CPU-sized runs",
    )
    assert "85.0 ± 7.1 (n=2 runs)" in proc.stdout
    assert "CPU-sized runs" in proc.stdout
    assert (out / "report.md").is_file()
    assert (tmp_path / "logs" / "report" / "runs").is_dir()  # Hydra's own run dir, out of the tree
