"""bench/benchmark.py: its helpers against hand-computed values, and one ``--quick`` run whose
JSON must hold every section (the robot's cold start and detect latency included) with positive
numbers, and targets equal to the quotients of their parts."""

from __future__ import annotations

import importlib.util
import json
import math
import statistics
from pathlib import Path

import pytest
import torch
from torch import nn

BENCH = Path(__file__).resolve().parents[1] / "bench" / "benchmark.py"


def load_benchmark():
    """The script as a module (bench/ is not a package)."""
    spec = importlib.util.spec_from_file_location("vergnet_benchmark", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    return load_benchmark()


# --- helpers -------------------------------------------------------------------------------------


def test_summarize_quartiles_by_hand(bench):
    s = bench.summarize([4.0, 1.0, 3.0, 2.0])
    # Inclusive quartiles of 1, 2, 3, 4: positions 1.75, 2.5, 3.25 on the sorted values.
    assert (s["q25"], s["median"], s["q75"]) == (1.75, 2.5, 3.25)
    assert s["iqr"] == 1.5
    assert s["runs"] == [4.0, 1.0, 3.0, 2.0]
    one = bench.summarize([7.0])
    assert (one["median"], one["iqr"]) == (7.0, 0.0)
    with pytest.raises(ValueError):
        bench.summarize([])


def test_interleaved_rotates_the_order(bench):
    calls = []
    fns = {name: (lambda name=name: calls.append(name)) for name in "abc"}
    times = bench.interleaved(fns, warmup=1, repeats=3, sync=lambda: None)
    assert calls == list("abcabcbcacab")  # one warm-up round, then rotated rounds
    assert {k: len(v) for k, v in times.items()} == {"a": 3, "b": 3, "c": 3}
    assert all(t >= 0 for v in times.values() for t in v)


def test_count_macs_by_hand(bench):
    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.conv = nn.Conv2d(3, 8, 3, padding=1)  # 8 x 8 output
            self.up = nn.ConvTranspose2d(8, 2, 2, stride=2)  # 8 x 8 -> 16 x 16
            self.fc = nn.Linear(16, 5)

        def forward(self, x, rgb_dark=None):
            return self.fc(self.up(self.conv(x)).mean(dim=(1, 2)).flatten(1)[:, :16])

    macs = bench.count_macs(Net(), torch.rand(1, 3, 8, 8), None)
    conv = 8 * 8 * 8 * 3 * 3 * 3  # output pixels x out channels x (in channels x kernel)
    up = 8 * 8 * 8 * 2 * 2 * 2  # input pixels x in channels x out channels x kernel
    assert macs == conv + up + 16 * 5


def test_cpu_load_starts_and_stops_its_processes(bench):
    import os

    from bench_timing import cpu_load

    if not Path("/proc/self/stat").is_file():
        pytest.skip("needs /proc to read process states")
    with cpu_load(2) as load:
        pids = load.pids
        assert len(pids) == 2
        for pid in pids:
            os.kill(pid, 0)  # running (raises if not)
        load.off()
        for pid in pids:  # stopped: state "T" in /proc/<pid>/stat
            assert open(f"/proc/{pid}/stat").read().split(")")[1].split()[0] == "T"
        load.on()
        for pid in pids:
            assert open(f"/proc/{pid}/stat").read().split(")")[1].split()[0] in "RS"
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_networks_come_from_the_model_configs(bench):
    from bench_project import network

    from vergnet.models import GGCNN2, VERGNet

    net = network(["model=vergnet"], 0.5)
    assert isinstance(net, VERGNet) and net.in_channels == 4
    assert net.grasp_head[-1].in_channels == 16  # channels = 32 x width (conf/model/vergnet.yaml)
    depth = network(["model=ggcnn2", "modality=depth"], 1.0)
    assert isinstance(depth, GGCNN2) and depth.in_channels == 1


def test_sections_leave_out_the_targets_they_do_not_measure(bench):
    from bench_report import compute_limits, compute_ratios

    args = bench.parse_args(["--quick", "--sections", "robot"])
    assert args.sections == ["robot"]
    assert compute_ratios({}, args) == {} and compute_limits({}) == {}
    with pytest.raises(SystemExit):
        bench.parse_args(["--sections", "gpu"])


def test_bad_arguments(bench):
    with pytest.raises(ValueError, match="multiples of 4"):
        bench.parse_args(["--sizes", "66"])
    with pytest.raises(ValueError, match="AlexNet"):
        bench.parse_args(["--sizes", "32"])
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA"):
            bench.resolve_device("cuda")


# --- one quick run -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick(bench, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    out = tmp / "quick.json"
    returned = bench.main(["--quick", "--out", str(out), "--data-root", str(tmp / "data")])
    return returned, json.loads(out.read_text())


def _stats_ok(s: dict, runs: int) -> None:
    assert s["median"] > 0 and s["q25"] > 0
    assert s["q25"] <= s["median"] <= s["q75"]
    assert s["iqr"] == pytest.approx(s["q75"] - s["q25"])
    assert len(s["runs"]) == runs and all(r > 0 for r in s["runs"])
    assert s["median"] == pytest.approx(statistics.median(s["runs"]))


def test_quick_run_has_every_section(bench, quick):
    returned, data = quick
    assert json.loads(json.dumps(returned)) == data  # the file is what main returned
    for key in (
        "machine",
        "settings",
        "complexity",
        "inference",
        "train",
        "decode_metric",
        "data_loading",
        "data_profile",
        "robot",
        "ratios",
        "limits",
        "targets",
    ):
        assert key in data, key
    m = data["machine"]
    assert m["device"] in ("cpu", "cuda") and m["torch_threads"] >= 1 and m["cpu"]
    settings = data["settings"]
    size = str(settings["sizes"][0])

    complexity = data["complexity"][size]
    assert set(complexity) == set(bench.INFER)
    assert all(r["parameters"] > 0 and r["macs"] > 0 for r in complexity.values())
    # The enhancement head adds parameters and work; the grasp path does not run it.
    assert complexity["vergnet+enh"]["parameters"] > complexity["vergnet"]["parameters"]
    assert complexity["vergnet+enh"]["macs"] > complexity["vergnet"]["macs"]
    assert complexity["ggcnn2-depth"]["parameters"] == 66_676  # the published GG-CNN2 count

    for batch in map(str, settings["batches"]):
        rows = data["inference"][size][batch]
        assert set(rows) == set(bench.INFER)
        for s in rows.values():
            _stats_ok(s, settings["repeats"])

    train = data["train"]["main"]
    assert set(train["models"]) == set(bench.TRAIN)
    for r in train["models"].values():
        _stats_ok(r["ms_per_image"], settings["train_repeats"])
        assert r["images_per_s"] == pytest.approx(1000 / r["ms_per_image"]["median"])
    assert set(data["decode_metric"]) == set(data["train"])  # one per training scale
    decode = data["decode_metric"]["main"]
    _stats_ok(decode["ms_per_image"], settings["train_repeats"])
    assert decode["size"] == settings["sizes"][0] and 0 <= decode["accuracy"] <= 1

    for workers in map(str, settings["workers"]):
        _stats_ok(data["data_loading"][size][workers]["images_per_s"], settings["load_repeats"])
    profile = data["data_profile"]
    assert profile["getitem_ms"] > 0 and profile["functions_ms"] and profile["files_ms"]
    assert all(v > 0 for v in (*profile["functions_ms"].values(), *profile["files_ms"].values()))

    robot = data["robot"]
    cold = robot["cold_start"]
    assert set(cold) == {"torch", "onnx"}
    for r in cold.values():
        _stats_ok(r["import_load_s"], settings["cold_runs"])
        assert r["import_load_s"]["median"] == pytest.approx(
            statistics.median(i + lo for i, lo in zip(r["import_s"]["runs"], r["load_s"]["runs"])),
            rel=1e-6,
        )
    assert cold["torch"]["torch_imported"] and not cold["onnx"]["torch_imported"]
    assert set(robot["latency_idle"]) == set(robot["latency_loaded"]) >= {"torch", "onnx"}
    for key in ("latency_idle", "latency_loaded"):
        for s in robot[key].values():
            _stats_ok(s, settings["robot_repeats"])
    assert robot["threads"]["torch"] == robot["threads"]["onnx"] == robot["default_threads"]
    assert robot["load"]["busy_processes"] == settings["load_procs"]
    assert set(robot["latency_paired_ratio"]) == set(robot["latency_idle"])
    assert all(v > 0 for v in robot["latency_paired_ratio"].values())
    assert set(robot["cpu_ms_idle"]) == set(robot["cpu_ms_loaded"]) == set(robot["latency_idle"])


def test_quick_run_ratios_are_quotients_of_their_parts(bench, quick):
    _, data = quick
    ratios = data["ratios"]
    size = str(data["settings"]["sizes"][0])
    expected = {f"latency_{size}_b{b}" for b in data["settings"]["batches"]}
    expected |= {"decode_vs_train_main", "loader_vs_train_main"}
    expected |= {"robot_load_torch", "robot_load_onnx"}
    assert set(ratios) == expected
    for r in ratios.values():
        assert r["numerator"] == bench.lookup(data, r["numerator_path"]) > 0
        assert r["denominator"] == bench.lookup(data, r["denominator_path"]) > 0
        assert r["value"] == pytest.approx(r["numerator"] / r["denominator"], rel=1e-12)
        op, threshold = r["target"].split()
        wanted = r["value"] <= float(threshold) if op == "<=" else r["value"] >= float(threshold)
        assert r["pass"] == wanted
    # The latency ratio compares medians of the same run; the paired one, round by round.
    lat = ratios[f"latency_{size}_b1"]
    rows = data["inference"][size]["1"]
    assert lat["numerator"] == rows["vergnet"]["median"]
    assert lat["denominator"] == rows["grconvnet"]["median"]
    paired = [v / g for v, g in zip(rows["vergnet"]["runs"], rows["grconvnet"]["runs"])]
    assert lat["paired_median"] == pytest.approx(statistics.median(paired))
    # Loader ratio: images/s with the most workers over VERGNet+B_FE training images/s.
    most = str(max(data["settings"]["workers"]))
    loader = ratios["loader_vs_train_main"]
    assert loader["numerator"] == data["data_loading"][size][most]["images_per_s"]["median"]
    assert loader["denominator"] == data["train"]["main"]["models"]["vergnet+bfe"]["images_per_s"]
    decode = ratios["decode_vs_train_main"]
    assert decode["numerator"] == data["decode_metric"]["main"]["ms_per_image"]["median"]
    assert math.isclose(
        decode["denominator"],
        data["train"]["main"]["models"]["vergnet+bfe"]["ms_per_image"]["median"],
    )
    load = ratios["robot_load_onnx"]
    assert load["numerator"] == data["robot"]["latency_loaded"]["onnx"]["median"]
    assert load["denominator"] == data["robot"]["latency_idle"]["onnx"]["median"]
    (cold,) = data["limits"].values()
    assert cold["value"] == bench.lookup(data, cold["path"])
    assert cold["value"] == data["robot"]["cold_start"]["torch"]["import_load_s"]["median"]
    assert cold["pass"] == (cold["value"] <= 2.0)
    every = [*ratios.values(), *data["limits"].values()]
    assert [t["pass"] for t in data["targets"]] == [r["pass"] for r in every]
