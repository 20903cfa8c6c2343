"""Statistics in the report's tables: intervals, seeds, the † flag, warnings, latency provenance,
data sources, grouping by content (single runs and multiruns mixed), and the figures' scales."""

from __future__ import annotations

import csv
import math

import pytest
from scipy.stats import binomtest

from test_report import fake_v2, lead, table_rows, wilson_text, write_run
from vergnet.report import (
    Cell,
    collect_metrics,
    figure_accuracy_vs_gamma,
    figure_threshold_grid,
    make_report,
    table_models_by_gamma,
    table_paper_comparison,
    table_runs,
    table_threshold_grid,
    to_csv,
    to_markdown,
)
from vergnet.report.cells import TEST_FOOTNOTE
from vergnet.stats import (
    mcnemar_detectable_difference,
    mcnemar_sample_size,
    unpaired_detectable_difference,
    unpaired_sample_size,
)

# Three seeds of one configuration on 30 test images: 18, 20, 22 right.
SEEDS = {0: 18, 1: 20, 2: 22}


def _seed_runs(root, **kw):
    for seed, k in SEEDS.items():
        write_run(root, f"s{seed}", fake_v2(successes=k, n=30, seed=seed, **kw))


def _table(root):
    (table,) = table_models_by_gamma(collect_metrics([root]))
    return table


def test_single_run_cell_has_wilson_interval_and_n(tmp_path):
    write_run(tmp_path, "a", fake_v2(successes=27, n=30))
    rows = table_rows(to_markdown(_table(tmp_path)))
    assert rows[1][3] == wilson_text(27, 30) == "90.0 [74.4, 96.5] (n=30)"


def test_seeds_show_as_mean_std_and_csv_keeps_every_seed(tmp_path):
    _seed_runs(tmp_path)
    table = _table(tmp_path)
    # values 60, 66.67, 73.33: mean 66.67, sample std 6.67
    assert table_rows(to_markdown(table))[1][3] == "66.7 ± 6.7 (n=3 seeds)"
    with open(to_csv(table, tmp_path / "t.csv"), newline="", encoding="utf-8") as f:
        row = next(csv.DictReader(f))
    assert float(row["g=1.5"]) == pytest.approx(200 / 3, abs=1e-5)
    assert float(row["g=1.5 std"]) == pytest.approx(20 / 3, abs=1e-5)
    assert row["g=1.5 n"] == "3" and row["g=1.5 images"] == "30"
    assert [float(v) for v in row["g=1.5 values"].split(";")] == pytest.approx(
        [60, 200 / 3, 220 / 3]
    )
    assert row["g=1.5 seeds"] == "0;1;2" and row["g=1.5 flag"] == ""
    # Pooled interval: Wilson at the seed mean (20 of 30) with the per-run n, not 3 x 30.
    ci = binomtest(20, 30).proportion_ci(method="wilson")
    assert float(row["g=1.5 ci_low"]) == pytest.approx(100 * ci.low, abs=1e-4)
    assert float(row["g=1.5 ci_high"]) == pytest.approx(100 * ci.high, abs=1e-4)


def test_repeated_seed_counts_as_runs_and_mixed_sizes_have_no_pooled_interval():
    cell = Cell.accuracy().add(9, 10, seed=0).add(18, 20, seed=0)
    assert cell.text() == "90.0 ± 0.0 (n=2 runs)" and cell.interval is None
    assert Cell.accuracy().text() == "–"
    assert Cell.accuracy().add_fraction(0.5, 0).text() == "50.0 (n unknown)"


def test_checkpoint_chosen_on_test_is_flagged_everywhere(tmp_path):
    write_run(tmp_path, "a", fake_v2(successes=27, n=30, selection="test", fmt="cornell"))
    write_run(
        tmp_path, "b", fake_v2(successes=20, n=30, model="grconvnet", warnings=["val of 2 images"])
    )
    runs = collect_metrics([tmp_path])
    (table,) = table_models_by_gamma(runs)
    md = to_markdown(table)
    rows = {r[0]: r for r in table_rows(md)[1:]}
    assert rows["VERGNet"][3] == "90.0† [74.4, 96.5] (n=30)"
    assert lead(rows["GR-ConvNet"][3]) == "66.7"  # unflagged
    assert TEST_FOOTNOTE in md
    assert "val of 2 images" in md and str(tmp_path / "b" / "metrics.json") in md
    with open(to_csv(table, tmp_path / "t.csv"), newline="", encoding="utf-8") as f:
        flags = {r["model"]: r["g=1.5 flag"] for r in csv.DictReader(f)}
    assert flags == {"GR-ConvNet": "", "VERGNet": "test"}
    runs_md = to_markdown(table_runs(runs))
    assert "90.0†" in runs_md and TEST_FOOTNOTE in runs_md
    (cmp, _) = table_paper_comparison(runs)
    assert "90.0†" in to_markdown(cmp) and TEST_FOOTNOTE in to_markdown(cmp)
    (grid,) = table_threshold_grid(runs)
    assert "†" in to_markdown(grid)
    # A seed mean with one flagged seed is flagged too.
    cell = Cell.accuracy().add(9, 10, 0).add(8, 10, 1, flagged=True)
    assert cell.text() == "85.0† ± 7.1 (n=2 seeds)"


def test_latency_comes_from_the_timing_and_names_its_device_and_load(tmp_path):
    timing = {"median": 12.0, "iqr": 0.5, "repeats": 20, "threads": 2, "device": "cpu", "load": 1.5}
    write_run(tmp_path, "a", fake_v2(ms=10.0, timing=timing))
    write_run(
        tmp_path,
        "b",
        fake_v2(
            model="grconvnet", ms=3.0, timing={**timing, "median": 3.0, "device": "NVIDIA H100"}
        ),
    )
    table = _table(tmp_path)
    rows = {r[0]: r for r in table_rows(to_markdown(table))[1:]}
    assert rows["VERGNet"][4:] == ["12.0", "cpu"]  # the timing's median, not the 10 ms field
    assert rows["GR-ConvNet"][4:] == ["3.0", "NVIDIA H100"]
    (latency,) = [n for n in table.notes if n.startswith("ms/image")]
    assert "indicative" in latency and "2 threads" in latency and "median of 20 repeats" in latency
    assert "load 1.5 while timing" in latency
    assert "mixes 2 devices" in latency and "same device" in latency


def test_caption_names_the_data_source(tmp_path):
    folder = fake_v2(source="folder", fmt="cornell")
    folder["data"]["root"] = "/data/cornell"
    write_run(tmp_path / "f", "a", folder)
    write_run(tmp_path / "s", "a", fake_v2(source="sim"))
    tables = table_models_by_gamma(collect_metrics([tmp_path]))
    titles = sorted(t.title for t in tables)
    assert "— Cornell, gt_center crop" in titles[0]
    assert "— simulated (Cornell format), gt_center crop" in titles[1]
    caption = next(t.caption for t in tables if "— Cornell," in t.title)
    assert "Cornell data from `/data/cornell`" in caption and "n = 30 images per run" in caption


def test_single_runs_and_multiruns_group_by_content_not_folder(tmp_path):
    logs = tmp_path / "logs" / "train"
    write_run(logs / "runs", "2024_a", fake_v2(successes=18, seed=0))
    write_run(logs / "multiruns" / "x", "0", fake_v2(successes=20, seed=1))
    write_run(logs / "multiruns" / "x", "1", fake_v2(successes=9, seed=1, gamma=1.8))
    write_run(logs / "multiruns" / "y", "3", fake_v2(successes=22, seed=2))
    write_run(logs / "multiruns" / "y", "4", fake_v2(successes=5, seed=2, crop="image_center"))
    tables = table_models_by_gamma(collect_metrics([logs]))
    assert len(tables) == 2  # the crop mode splits tables, folders do not
    gt = next(t for t in tables if "gt_center" in t.title)
    rows = table_rows(to_markdown(gt))
    assert rows[0][3:5] == ["g=1.5", "g=1.8"]
    assert rows[1][3:5] == ["66.7 ± 6.7 (n=3 seeds)", wilson_text(9, 30)]


def test_make_report_states_source_and_statistics(tmp_path):
    _seed_runs(tmp_path / "runs")
    written = make_report([tmp_path / "runs"], tmp_path / "out", paper_reference=False)
    report = written["report.md"].read_text(encoding="utf-8")
    assert "66.7 ± 6.7 (n=3 seeds)" in report
    assert "Source: synthetic data in Cornell format" in report
    assert "gt_center crop, IoU>0.25 & angle<30°" in report and "n = 30 images per run" in report


# ---------------------------------------------------------------------------------------------
# Figures: fixed 0-100 % scales, interval error bars


def test_all_zero_heatmap_uses_the_metric_range(tmp_path):
    r = fake_v2(successes=0, n=30)
    r["grid"]["accuracy"] = [[0.0] * 3 for _ in range(3)]
    write_run(tmp_path, "a", r)
    (grid,) = table_threshold_grid(collect_metrics([tmp_path]))
    fig = figure_threshold_grid(grid)
    image = fig.axes[0].get_images()[0]
    assert image.get_clim() == (0.0, 100.0)
    colorbar = fig.axes[-1]
    assert colorbar.get_ylim() == (0.0, 100.0) and "%" in colorbar.get_ylabel()


def test_accuracy_plot_has_fixed_axis_and_wilson_error_bars(tmp_path):
    write_run(tmp_path, "a", fake_v2(successes=0, n=30, gamma=1.2))
    write_run(tmp_path, "b", fake_v2(successes=27, n=30, gamma=1.8))
    fig = figure_accuracy_vs_gamma(_table(tmp_path))
    ax = fig.axes[0]
    assert ax.get_ylim() == (0.0, 100.0)
    (bars,) = ax.containers
    segments = bars.lines[2][0].get_segments()
    spans = [(float(s[0][1]), float(s[1][1])) for s in segments]
    for (lo, hi), k in zip(spans, (0, 27)):
        ci = binomtest(k, 30).proportion_ci(method="wilson")
        assert (lo, hi) == pytest.approx((100 * ci.low, 100 * ci.high), abs=1e-6)


def test_seed_error_bars_are_the_std(tmp_path):
    _seed_runs(tmp_path)
    fig = figure_accuracy_vs_gamma(_table(tmp_path))
    ((lo, hi),) = [
        (float(s[0][1]), float(s[1][1]))
        for s in fig.axes[0].containers[0].lines[2][0].get_segments()
    ]
    assert (lo, hi) == pytest.approx((200 / 3 - 20 / 3, 200 / 3 + 20 / 3))


# ---------------------------------------------------------------------------------------------
# Sample sizes added to vergnet.stats


def test_mcnemar_sample_size_by_hand_and_inverse():
    # Connor (1987): (1.95996 sqrt(0.2) + 0.84162 sqrt(0.2 - 0.01))^2 / 0.01 = 154.6
    assert mcnemar_sample_size(0.1, 0.2) == pytest.approx(154.6, abs=0.1)
    n = mcnemar_sample_size(0.05, 0.15)
    assert mcnemar_detectable_difference(math.ceil(n), 0.15) <= 0.05
    assert mcnemar_detectable_difference(math.floor(n), 0.15) > 0.05
    assert mcnemar_sample_size(0.3, 0.2) == float("inf")
    with pytest.raises(ValueError):
        mcnemar_sample_size(0.0, 0.2)


def test_unpaired_sample_size_inverts_the_detectable_difference():
    # (1.95996 + 0.84162)^2 * 2 * 0.25 / 0.198^2 = 100.1
    assert unpaired_sample_size(0.198) == pytest.approx(100.1, abs=0.1)
    assert unpaired_detectable_difference(round(unpaired_sample_size(0.1, 0.8)), 0.8) == (
        pytest.approx(0.1, rel=1e-3)
    )
