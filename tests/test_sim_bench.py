"""bench/bench_sim.py --quick: every section present, trial totals are the sum of their parts;
the README figure script writes a picture of one trial."""

import importlib.util
import json
from pathlib import Path

import cv2
import pytest

from vergnet.sim.figure import trial_figure

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_sim.py"


def test_quick_benchmark_reports_every_split(tmp_path):
    spec = importlib.util.spec_from_file_location("vergnet_bench_sim", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "sim.json"
    module.main(["--quick", "--out", str(out)])
    result = json.loads(out.read_text())
    assert set(result["render"]) == {"640x480", "300x300"}
    assert set(result["trial"]) == {"vergnet", "grconvnet", "depth_blob"}
    for entry in result["trial"].values():
        assert entry["trials"] == 2
        parts = sum(entry[k]["median"] for k in ("render", "network", "physics"))
        assert entry["total"]["median"] == pytest.approx(parts, rel=0.5)  # medians: roughly
        assert all(entry[k]["median"] > 0 for k in ("render", "network", "physics"))
    scene = result["dataset_scene"]
    assert scene["total"]["median"] >= scene["labels"]["median"] > 0


def test_figure_of_one_trial(tmp_path):
    record = trial_figure(tmp_path / "trial.jpg", None, "r905", 0, 1.5)
    image = cv2.imread(str(tmp_path / "trial.jpg"))
    assert record["trial_key"] == "r905/0" and image.shape[1] > 3 * image.shape[0]
