"""Paired comparisons: compare=[A,B], and Table III's paired tests per seed and pooled, with the
power statement. Outcomes are hand-made so that every discordant count is known."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy.stats import binomtest

import cli
from test_report import fake_v2, table_rows, write_outcomes, write_run
from vergnet.report import (
    collect_metrics,
    compare_runs,
    make_report,
    table_ablation,
    table_ablation_tests,
    to_csv,
    to_markdown,
)
from vergnet.results import ResultError
from vergnet.stats import mcnemar_detectable_difference, mcnemar_sample_size

ROOT = Path(__file__).resolve().parents[1]


def _run(root: Path, name: str, outcomes: dict[str, bool], **kw) -> Path:
    run = write_run(root, name, fake_v2(successes=sum(outcomes.values()), n=len(outcomes), **kw))
    write_outcomes(run.parent, outcomes)
    return run.parent


def _newcombe_pair(tmp_path):
    """Newcombe (1998) example (a): both right 36, only A 12, only B 2, neither 0."""
    ids = [f"img{i:02d}" for i in range(50)]
    a = {i: k < 48 for k, i in enumerate(ids)}
    b = {i: k < 36 or k >= 48 for k, i in enumerate(ids)}
    return (
        _run(tmp_path, "a", a, model="vergnet", bfe=True),
        _run(tmp_path, "b", b, model="grconvnet"),
    )


def test_compare_runs_matches_published_example(tmp_path):
    a, b = _newcombe_pair(tmp_path)
    result = compare_runs(a, b / "metrics.json", out_dir=tmp_path / "out")
    c = result.comparison
    assert (c.n, c.both, c.only_a, c.only_b, c.neither) == (50, 36, 12, 2, 0)
    assert c.difference == pytest.approx(0.2)
    assert c.interval == pytest.approx((0.0569, 0.3404), abs=1e-4)  # Newcombe's Table II
    assert c.p_value == pytest.approx(binomtest(2, 14, 0.5).pvalue)
    text = result.describe()
    assert "A - B = +20.0 points [+5.7, +34.0]" in text
    assert "only A right 12, only B right 2" in text
    assert result.label_a.startswith("VERGNet RGB-D +B_FE") and "GR-ConvNet" in result.label_b
    saved = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert saved["only_a"] == 12 and saved["p_value"] == pytest.approx(c.p_value)
    assert "exact McNemar" in (tmp_path / "out" / "comparison.md").read_text()


def test_compare_refuses_different_images_and_missing_outcomes(tmp_path):
    a = _run(tmp_path, "a", {"x": True, "y": False})
    b = _run(tmp_path, "b", {"x": True, "z": False})
    with pytest.raises(ValueError, match="same test images"):
        compare_runs(a, b)
    c = write_run(tmp_path, "c", fake_v2()).parent
    with pytest.raises(ResultError, match="per-image outcomes"):
        compare_runs(a, c)


def test_compare_names_what_else_differs(tmp_path):
    outcomes = {f"img{i}": i % 3 > 0 for i in range(30)}
    a = _run(tmp_path, "a", outcomes, seed=0)
    b = _run(tmp_path, "b", {k: not v for k, v in outcomes.items()}, seed=0, gamma=1.8)
    result = compare_runs(a, b)
    assert result.differences == ["low light (g=1.5 vs g=1.8)"]
    assert "note: the runs differ in low light (g=1.5 vs g=1.8)" in result.describe()
    assert result.comparison.neither == 0 and result.comparison.both == 0  # all discordant


def test_compare_cli(tmp_path):
    a, b = _newcombe_pair(tmp_path)
    proc = cli.run(
        "report.py",
        f"compare=[{a},{b}]",
        f"out={tmp_path / 'cmp'}",
        f"paths.log_dir={tmp_path / 'logs'}",
    )
    assert "A - B = +20.0 points" in proc.stdout and "exact McNemar p" in proc.stdout
    assert (tmp_path / "cmp" / "comparison.json").is_file()
    assert not (tmp_path / "cmp" / "report.md").exists()


# ---------------------------------------------------------------------------------------------
# Table III: three rows x three seeds on the same 40 images

N = 40
IDS = [f"img{i:02d}" for i in range(N)]
# per seed: RGB-D right on images < base; Depth: x extra right (images base..), y lost (0..);
# B_FE: u lost (base-1 down), v extra right (39 down).
DESIGN = {0: (30, 2, 6, 1, 3), 1: (28, 1, 5, 2, 2), 2: (32, 3, 4, 0, 4)}


def _ablation(root: Path, seeds=DESIGN, depth_ids=None, n: int = N) -> None:
    ids_all = [f"img{i:03d}" for i in range(n)]
    for seed, (base, x, y, u, v) in seeds.items():
        rgbd = [k < base for k in range(n)]
        depth = [(k < base and k >= y) or (base <= k < base + x) for k in range(n)]
        bfe = [(k < base - u) or (k >= n - v) for k in range(n)]
        for name, outcome, modality, flag in (
            ("depth", depth, "depth", False),
            ("rgbd", rgbd, "rgbd", False),
            ("bfe", bfe, "rgbd", True),
        ):
            ids = depth_ids if name == "depth" and depth_ids else ids_all
            _run(
                root,
                f"{name}_{seed}",
                dict(zip(ids, outcome)),
                seed=seed,
                modality=modality,
                bfe=flag,
                fmt="cornell",
            )


def test_ablation_rows_show_the_seed_spread(tmp_path):
    _ablation(tmp_path)
    (table,) = table_ablation(collect_metrics([tmp_path]))
    rows = {(r[1], r[2]): r[3] for r in table_rows(to_markdown(table))[1:]}
    # RGB-D: 30, 28, 32 of 40 -> 75, 70, 80 %: 75.0 ± 5.0
    assert rows["RGB-D", "–"] == "75.0 ± 5.0 (n=3 seeds)"
    # Depth: base - y + x = 26, 24, 31 of 40 -> 65, 60, 77.5: mean 67.5, std 9.01
    assert rows["Depth", "–"] == "67.5 ± 9.0 (n=3 seeds)"


def test_ablation_paired_tests_per_seed_and_pooled(tmp_path):
    _ablation(tmp_path)
    runs = collect_metrics([tmp_path])
    (table,) = table_ablation_tests(runs)
    rows = table_rows(to_markdown(table))
    assert rows[0][4:] == [
        "seed",
        "n",
        "only A right",
        "only B right",
        "B − A points [95 % CI]",
        "exact McNemar p",
    ]
    depth = [r for r in rows[1:] if r[2] == "Depth"]
    bfe = [r for r in rows[1:] if r[3] == "RGB-D + B_FE"]
    assert [r[4:8] for r in depth] == [
        ["0", "40", "2", "6"],
        ["1", "40", "1", "5"],
        ["2", "40", "3", "4"],
        ["pooled (3 seeds)", "120", "6", "15"],
    ]
    assert [r[4:8] for r in bfe][-1] == ["pooled (3 seeds)", "120", "3", "9"]
    # Seed 0: B - A = (6 - 2) / 40 = +10.0 points; p exact binomial of 2 in 8.
    assert depth[0][8].startswith("+10.0 [") and float(depth[0][9]) == pytest.approx(
        binomtest(2, 8).pvalue, rel=1e-2
    )
    # Pooled: the stratified exact McNemar = binomial test on the summed discordant counts.
    assert float(depth[3][9]) == pytest.approx(binomtest(6, 21).pvalue, rel=1e-2)
    assert depth[3][8].startswith("+7.5 [")  # (15 - 6) / 120
    with open(to_csv(table, tmp_path / "t.csv"), newline="", encoding="utf-8") as f:
        lines = f.read().splitlines()
    assert "B - A points" in lines[0] and "exact McNemar p" in lines[0]
    pooled = next(line for line in lines if "pooled" in line and ",Depth," in line)
    assert ",120,6,15,7.4999" in pooled or ",120,6,15,7.5," in pooled
    assert f",{float(binomtest(6, 21).pvalue)!r}"[:9] in pooled  # unrounded in the CSV


def test_power_statement_uses_n_and_the_discordant_fraction(tmp_path):
    _ablation(tmp_path)
    (table,) = table_ablation_tests(collect_metrics([tmp_path]))
    depth_note, bfe_note = table.notes
    psi = 21 / 120
    # Even d = psi needs 42.4 pairs (Connor): 40 images per seed detect nothing at 80 % power.
    assert mcnemar_detectable_difference(40, psi) == float("inf")
    assert "n = 40 test images" in depth_note and "ψ = 0.175" in depth_note
    assert "detects no difference at all (too few images" in depth_note
    d_pool = mcnemar_detectable_difference(120, psi)
    assert f"{100 * d_pool:.1f} points pooled over the 3 seeds" in depth_note
    assert "The paper's own effect is +3.3 points (Depth 94.4 → RGB-D 97.7, Cornell" in depth_note
    psi_b = 12 / 120
    d_pool = mcnemar_detectable_difference(120, psi_b)
    assert f"({100 * d_pool:.1f} points pooled over the 3 seeds" in bfe_note
    assert "The paper's own effect is +0.6 points" in bfe_note
    needed = math.ceil(mcnemar_sample_size(0.006, psi_b))
    assert f"needs about {needed:,} paired test images" in bfe_note
    assert "10 % of 885 images ≈ 88), 0.6 points is 0.5 images" in bfe_note


def test_power_statement_per_seed_with_enough_images(tmp_path):
    # 200 images, one seed, 5 + 15 discordant: psi = 0.1, d = psi needs 76 pairs, so finite.
    _ablation(tmp_path, seeds={0: (150, 5, 15, 2, 2)}, n=200)
    (table,) = table_ablation_tests(collect_metrics([tmp_path]))
    d = mcnemar_detectable_difference(200, 0.1)
    assert 0 < d < 0.1
    assert (
        f"detects a difference of {100 * d:.1f} points with 80 % power per seed." in table.notes[0]
    )
    assert "pooled" not in table.notes[0]


def test_unpairable_seeds_are_named_not_hidden(tmp_path):
    _ablation(tmp_path, depth_ids=[f"other{i}" for i in range(N)])
    (table,) = table_ablation_tests(collect_metrics([tmp_path]))
    rows = table_rows(to_markdown(table))
    depth = [r for r in rows[1:] if r[2] == "Depth"]
    assert len(depth) == 3 and all(
        "not paired" in r[9] and "same test images" in r[9] for r in depth
    )
    assert "no per-image outcomes pair these rows" in table.notes[0]
    bfe = [r for r in rows[1:] if r[3] == "RGB-D + B_FE"]
    assert bfe[-1][4] == "pooled (3 seeds)"


def test_rows_without_a_common_seed(tmp_path):
    _ablation(tmp_path, seeds={0: DESIGN[0]})
    for path in tmp_path.rglob("metrics.json"):
        if path.parent.name == "depth_0":
            r = json.loads(path.read_text())
            r["seed"] = 7
            path.write_text(json.dumps(r))
    (table,) = table_ablation_tests(collect_metrics([tmp_path]))
    depth = [r for r in table_rows(to_markdown(table))[1:] if r[2] == "Depth"]
    assert depth == [[*depth[0][:4], "–", "–", "–", "–", "–", "no seed in both rows"]]


def test_make_report_puts_the_paired_tests_beside_table_iii(tmp_path):
    _ablation(tmp_path / "runs")
    written = make_report([tmp_path / "runs"], tmp_path / "out")
    report = written["report.md"].read_text(encoding="utf-8")
    section = next(s for s in report.split("\n## ") if s.startswith("Ablation"))
    assert "75.0 ± 5.0 (n=3 seeds)" in section and "pooled (3 seeds)" in section
    assert "stratified exact McNemar" in section and "images repeat across seeds" in section
    assert "Power (RGB-D + B_FE vs RGB-D" in section
    assert section.count("n = 40 images per run") >= 2  # Table III and its paired tests


def test_a_training_recipe_is_its_own_row_and_is_paired_with_the_default(tmp_path):
    """B_FE trained with loss.reduction=mean is not merged into the default (sum) B_FE row; it is
    paired with that row and with the RGB-D baseline. Older files without ``training`` read as
    the code of their time trained them (mean), overrides on top."""
    from vergnet.report.keys import recipe_of

    mean = {"loss": {"kind": "smooth_l1", "reduction": "mean", "lam": 1.0, "mu": 0.9},
            "exposure_level": 0.6}  # fmt: skip
    ids = [f"img{i:02d}" for i in range(20)]
    _run(tmp_path, "rgbd", {i: k < 10 for k, i in enumerate(ids)}, seed=1, bfe=False)
    _run(tmp_path, "bfe", {i: k < 14 for k, i in enumerate(ids)}, seed=1, bfe=True)
    _run(tmp_path, "bfe_mean", {i: k < 8 for k, i in enumerate(ids)}, seed=1, bfe=True,
         training=mean)  # fmt: skip
    runs = collect_metrics([tmp_path])
    (table,) = table_ablation(runs)
    labels = sorted(r[0] for r in table_rows(to_markdown(table))[1:])
    assert labels == ["VERGNet", "VERGNet", "VERGNet (loss mean)"]
    (tests,) = table_ablation_tests(runs)
    pairs = {(r[2], r[3]): r[4:8] for r in table_rows(to_markdown(tests))[1:]}
    assert pairs["RGB-D", "RGB-D + B_FE"] == ["1", "20", "0", "4"]
    assert pairs["RGB-D + B_FE", "RGB-D + B_FE (loss mean)"] == ["1", "20", "6", "0"]

    class Old:  # a metrics.json written before `training` was recorded
        training = None
        overrides = ["experiment=ablation", "enhancement.exposure_level=clean_mean"]

    assert recipe_of(Old()) == "loss mean, E=clean_mean"
    Old.overrides = ["loss.reduction=sum"]
    assert recipe_of(Old()) == ""


def test_results_without_a_recorded_recipe_are_named_in_the_log(tmp_path, caplog):
    old = fake_v2(successes=10, n=20, seed=1)
    del old["training"]  # written before metrics.json recorded it
    write_run(tmp_path, "old", old)
    write_run(tmp_path, "new", fake_v2(successes=10, n=20, seed=1))
    with caplog.at_level("WARNING", logger="vergnet.report.collect"):
        runs = collect_metrics([tmp_path])
    assert "1 of 2 results predate the recorded training recipe" in caplog.text
    assert sorted(variant_labels_of(r) for r in runs) == ["VERGNet", "VERGNet (loss mean)"]


def variant_labels_of(r) -> str:
    from vergnet.report.keys import variant_key, variant_labels

    return variant_labels(variant_key(r))[0]
