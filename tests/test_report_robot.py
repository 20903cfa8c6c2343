"""Robot experiment in simulation: summary.json / results.jsonl fixtures made by hand, tables
beside the paper's Sec. IV-E, paired McNemar on trial keys, failure reasons, the plot."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest
from scipy.stats import binomtest

from test_report import table_rows, wilson_text
from vergnet.report import (
    collect_sim,
    make_report,
    table_robot,
    table_robot_failures,
    table_robot_paired,
    to_markdown,
)
from vergnet.report.figures import figure_lines
from vergnet.report.robot import paper_robot_table
from vergnet.results import ResultError

KEYS = [f"obj{o:02d}_t{t}" for o in range(4) for t in range(5)]  # 4 objects x 5 trials = 20


def fake_sim(
    root: Path,
    name: str,
    outcomes: dict[str, bool],
    model: str = "vergnet",
    scene: str = "single",
    gamma: float = 1.5,
    how: str = "image_model",
    seed: int = 0,
    complete: bool = True,
    failures: dict | None = None,
    clutter: dict | None = None,
    settings: dict | None = None,
) -> Path:
    """A simulated run folder with summary.json (schema 1) and results.jsonl."""
    run = root / name
    run.mkdir(parents=True)
    n, k = len(outcomes), sum(outcomes.values())
    lost = n - k
    failures = failures or {"no_grasp": lost, "collision": 0, "missed": 0, "slipped": 0}
    ci = binomtest(k, n).proportion_ci(method="wilson")
    summary = {
        "kind": "vergnet-sim-summary",
        "schema_version": 1,
        "complete": complete,
        "model": model,
        "checkpoint": f"/ckpt/{model}.ckpt",
        "modality": "rgbd",
        "enhancement_trained": model == "vergnet",
        "trained_on": {"format": "cornell", "source": "synthetic"},
        "scene": scene,
        "objects": "test",
        "num_objects": 4,
        "trials_per_object": 5,
        "lowlight": {
            "mode": "gamma",
            "gamma": gamma,
            "noise_mean": 0.0,
            "noise_std": 0.03,
            "how": how,
        },
        "num_trials": n,
        "num_successes": k,
        "success_rate": k / n,
        "success_ci95": [ci.low, ci.high],
        "per_object": {},
        "failures": failures,
        "clutter": clutter,
        "time_per_trial_s": {"render": 0.07, "network": 0.02, "physics": 0.5, "total": 0.6},
        "settings": settings or {"physics": {"friction": 1.0}, "gripper": "wsg50"},
        "seed": seed,
        "results_file": "results.jsonl",
    }
    (run / "summary.json").write_text(json.dumps(summary))
    lines = [
        json.dumps({"trial_key": key, "success": ok, "failure": None if ok else "no_grasp"})
        for key, ok in outcomes.items()
    ]
    (run / "results.jsonl").write_text("\n".join(lines) + "\n")
    return run


def _pair(root: Path, **kw) -> None:
    """VERGNet 18/20, GR-ConvNet 14/20 on the same keys: only VERGNet right 5, only GR-ConvNet 1.

    VERGNet misses trials 0 and 1; GR-ConvNet misses 1-6 (both miss 1; only GR-ConvNet gets 0).
    """
    fake_sim(root, "v", {k: i not in (0, 1) for i, k in enumerate(KEYS)}, **kw)
    fake_sim(root, "g", {k: not 1 <= i <= 6 for i, k in enumerate(KEYS)}, model="grconvnet", **kw)


def test_collect_sim_counts_incomplete_and_ignores_other_kinds(tmp_path):
    _pair(tmp_path)
    fake_sim(tmp_path, "cut", dict.fromkeys(KEYS, True), complete=False)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "summary.json").write_text(json.dumps({"kind": "data-summary"}))
    sims = collect_sim([tmp_path])
    assert sorted(s.model for s in sims) == ["grconvnet", "vergnet"]
    assert [p.parent.name for p in sims.incomplete] == ["cut"]
    assert [p.parent.name for p in sims.ignored] == ["other"]
    bad = json.loads((tmp_path / "v" / "summary.json").read_text())
    bad["num_successes"] = 21
    fake_sim(tmp_path / "more", "bad", {"a": True})
    (tmp_path / "more" / "bad" / "summary.json").write_text(json.dumps(bad))
    with pytest.raises(ResultError, match=r"bad.summary\.json.*num_successes=21"):
        collect_sim([tmp_path])
    assert [p.parent.name for p, _ in collect_sim([tmp_path], skip_bad=True).skipped] == ["bad"]


def test_robot_table_beside_the_paper(tmp_path):
    _pair(tmp_path)
    _pair(tmp_path / "dim", how="dim_scene", gamma=1.8)
    (table,) = table_robot(collect_sim([tmp_path]))
    rows = table_rows(to_markdown(table))
    assert rows[0] == [
        "model",
        "modality",
        "B_FE",
        "trained on",
        "g=1.5 (image model)",
        "g=1.8 (dimmed scene)",
        "published (paper, real robot)",
    ]
    assert rows[1][:4] == ["GR-ConvNet", "RGB-D", "–", "synthetic (Cornell format)"]
    assert rows[1][4:] == [wilson_text(14, 20), wilson_text(14, 20), "87.4"]
    assert rows[2][4:] == [wilson_text(18, 20), wilson_text(18, 20), "94.6"]
    assert "single object scenes, test objects, 4 objects × 5 trials" in table.caption
    assert "the same simulation settings for every run" in table.caption
    assert "94.6 % of 200 is not a whole count" in table.notes[0]
    assert table.notes[1].startswith("Time per trial (s")


def test_runs_of_other_settings_get_their_own_table_named_by_what_differs(tmp_path):
    """Protocol counts and how the light was made never split a table; a physics setting does,
    and the titles name that setting alone."""
    fake_sim(tmp_path, "a", dict.fromkeys(KEYS, True))
    other = {"physics": {"friction": 0.5}, "gripper": "wsg50", "protocol": {"workers": 1}}
    fake_sim(tmp_path, "b", dict.fromkeys(KEYS, True), settings=other)
    fake_sim(tmp_path, "c", dict.fromkeys(KEYS, True), how="dim_scene",
             settings={"physics": {"friction": 1.0}, "gripper": "wsg50", "protocol": {"x": 2}})  # fmt: skip
    tables = table_robot(collect_sim([tmp_path]))
    assert [t.title.split("(")[-1] for t in tables] == [
        "simulation settings physics.friction=0.5)",
        "simulation settings physics.friction=1.0)",
    ]
    assert len(table_rows(to_markdown(tables[1]))[0]) == 4 + 2 + 1  # both conditions, one table


def test_clutter_table_has_clearance(tmp_path):
    clutter = {
        "scenes": 10,
        "cleared": 7,
        "clearance_rate": 0.7,
        "grasp_attempts": 20,
        "grasp_successes": 18,
    }
    fake_sim(
        tmp_path, "c", {k: i != 0 for i, k in enumerate(KEYS)}, scene="clutter", clutter=clutter
    )
    fake_sim(tmp_path, "s", dict.fromkeys(KEYS, True))
    single, cl = table_robot(collect_sim([tmp_path]))
    assert "single object" in single.title and "clutter" in cl.title
    rows = table_rows(to_markdown(cl))
    assert rows[0][4:] == ["g=1.5 (image model) success", "g=1.5 (image model) cleared"]
    assert rows[1][4:] == [wilson_text(19, 20), wilson_text(7, 10)]
    assert "published (paper, real robot)" not in rows[0]


def test_paired_mcnemar_on_trial_keys(tmp_path):
    _pair(tmp_path)
    (table,) = table_robot_paired(collect_sim([tmp_path]))
    (row,) = table_rows(to_markdown(table))[1:]
    assert row[:3] == [
        "g=1.5 (image model)",
        "GR-ConvNet RGB-D (synthetic (Cornell format))",
        "VERGNet RGB-D +B_FE (synthetic (Cornell format))",
    ]
    assert row[3:7] == ["0", "20", "1", "5"]  # seed, n, only A right, only B right
    assert row[7].startswith("+20.0 [")  # (18 - 14) / 20
    assert float(row[8]) == pytest.approx(binomtest(1, 6).pvalue, rel=1e-2)


def test_paired_refuses_different_trial_keys(tmp_path):
    fake_sim(tmp_path, "v", dict.fromkeys(KEYS, True))
    fake_sim(tmp_path, "g", {f"other{i}": True for i in range(20)}, model="grconvnet")
    (table,) = table_robot_paired(collect_sim([tmp_path]))
    (row,) = table_rows(to_markdown(table))[1:]
    assert row[8].startswith("not paired") and "results.jsonl" in row[8]


def test_results_jsonl_errors_name_the_line(tmp_path):
    run = fake_sim(tmp_path, "v", dict.fromkeys(KEYS, True))
    (sim,) = collect_sim([tmp_path])
    text = (run / "results.jsonl").read_text().splitlines()
    (run / "results.jsonl").write_text("\n".join([*text, text[0]]) + "\n")
    with pytest.raises(ResultError, match="line 21: trial_key 'obj00_t0' appears twice"):
        sim.trials()
    (run / "results.jsonl").write_text("\n".join(text[:-1]) + "\n")
    (sim,) = collect_sim([tmp_path])
    with pytest.raises(ResultError, match="holds 19 trials, summary.json says num_trials=20"):
        sim.trials()


def test_failure_breakdown(tmp_path):
    outcomes = {k: i >= 8 for i, k in enumerate(KEYS)}  # 12 of 20
    fake_sim(
        tmp_path, "v", outcomes, failures={"no_grasp": 2, "collision": 1, "missed": 4, "slipped": 0}
    )
    rows = table_rows(to_markdown(table_robot_failures(collect_sim([tmp_path]))))
    assert rows[0][5:11] == ["trials", "successes", "no_grasp", "collision", "missed", "slipped"]
    assert rows[1][5:12] == [
        "20",
        "12",
        "2 (10.0 %)",
        "1 (5.0 %)",
        "4 (20.0 %)",
        "0 (0.0 %)",
        "1 (5.0 %)",
    ]  # 8 failures, 7 explained


def test_paper_robot_table():
    rows = table_rows(to_markdown(paper_robot_table()))
    assert rows[1][:3] == ["VERGNet", "94.6", "200"]
    ci = binomtest(189, 200).proportion_ci(method="wilson")
    assert rows[1][3] == f"[{100 * ci.low:.1f}, {100 * ci.high:.1f}]"


def test_make_report_with_simulation_only(tmp_path):
    _pair(tmp_path / "sim")
    _pair(tmp_path / "sim" / "g18", gamma=1.8)
    fake_sim(tmp_path / "sim", "cut", dict.fromkeys(KEYS, True), complete=False)
    written = make_report([tmp_path / "sim"], tmp_path / "out")
    report = written["report.md"].read_text(encoding="utf-8")
    assert "4 simulated robot run(s)" in report and "Left out: 1 simulation summary.json" in report
    assert "## Robot grasping in simulation (paper Sec. IV-E)" in report
    assert "Published (paper): real-robot grasping (Sec. IV-E)" in report
    assert "## Runs" not in report  # no evaluation results
    (png,) = [p for k, p in written.items() if k.startswith("figures/robot_")]
    image = cv2.imread(str(png))
    assert image is not None and image.std() > 5


def test_success_plot_scale_and_error_bars(tmp_path):
    _pair(tmp_path)
    (table,) = table_robot(collect_sim([tmp_path]))
    fig = figure_lines(table.data["columns"], table.data["series"], "t", "c", "x", "y")
    ax = fig.axes[0]
    assert ax.get_ylim() == (0.0, 100.0)
    spans = [
        (float(s[0][1]), float(s[1][1]))
        for container in ax.containers
        for s in container.lines[2][0].get_segments()
    ]
    for (lo, hi), k in zip(spans, (14, 18)):  # GR-ConvNet, then VERGNet
        ci = binomtest(k, 20).proportion_ci(method="wilson")
        assert (lo, hi) == pytest.approx((100 * ci.low, 100 * ci.high), abs=1e-6)


@pytest.mark.parametrize(
    "summary, label",
    [
        ({"trained_on": {"format": "jacquard", "source": "sim"}}, "simulated (Jacquard format)"),
        ({"trained_on": {"format": "cornell", "synthetic": {"num_images": 3}}},
         "synthetic (Cornell format)"),
        ({"trained_on": {"format": "cornell", "synthetic": None}}, "Cornell"),
        ({"trained_on": None, "checkpoint": None}, "no training"),
    ],
)  # fmt: skip
def test_trained_on_labels(summary, label):
    from vergnet.report.robot_collect import trained_on_label

    assert trained_on_label(summary) == label


def test_clutter_pairs_only_the_first_attempt_of_each_scene(tmp_path):
    """Later attempts depend on what the model removed before: they are counted, not paired."""
    for name, model, later in (("v", "vergnet", True), ("g", "grconvnet", False)):
        run = tmp_path / name
        run.mkdir()
        records = []
        for scene in range(3):
            records.append({"trial_key": f"clutter/{scene}/0", "pairable": True,
                            "success": model == "vergnet" or scene == 0})  # fmt: skip
            records += [
                {"trial_key": f"clutter/{scene}/{a}", "pairable": False, "success": later}
                for a in range(1, 3 if model == "vergnet" else 2)
            ]
        (run / "results.jsonl").write_text("\n".join(json.dumps(r) for r in records) + "\n")
        from vergnet.report.robot_collect import read_trials

        trials = read_trials(run / "results.jsonl", expected=len(records))
        assert sorted(trials) == ["clutter/0/0", "clutter/1/0", "clutter/2/0"]
    with pytest.raises(ResultError, match="holds 9 trials"):
        read_trials(tmp_path / "v" / "results.jsonl", expected=3)
