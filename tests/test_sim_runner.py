"""simulate.py end to end: a trained checkpoint grasps through GraspDetector, results.jsonl and
summary.json follow their schema, workers and reruns change nothing, bad input is refused with
a clear message, an interrupted run leaves no summary that looks complete, configs compose."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, TINY, compose_config
from vergnet.sim.runner import run_from_config, run_simulation
from vergnet.sim.summary import paired_outcomes, read_results
from vergnet.stats import paired_comparison, wilson_interval
from vergnet.training import train

SMALL_CAMERA = ["sim.camera.width=320", "sim.camera.height=240", "sim.camera.fx=307.5",
                "sim.camera.fy=307.5"]  # fmt: skip
SCHEMA = {
    "kind", "schema_version", "complete", "model", "checkpoint", "modality",
    "enhancement_trained", "trained_on", "scene", "objects", "num_objects", "trials_per_object",
    "lowlight", "num_trials", "num_successes", "success_rate", "success_ci95", "per_object",
    "failures", "clutter", "time_per_trial_s", "settings", "seed", "results_file",
    "code_version",
}  # fmt: skip


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory, data_dir) -> Path:
    """A VERGNet trained for two steps on the toy synthetic data (seconds)."""
    out = tmp_path_factory.mktemp("sim_ckpt")
    cfg = compose_config("train", [*TINY, "test=false"], out, data_dir)
    train(cfg)
    summary = json.loads((out / "train_summary.json").read_text())
    return Path(summary["best_checkpoint"] or out / "checkpoints" / "last.ckpt")


def sim_cfg(out: Path, data_dir: Path, *overrides: str):
    return compose_config("simulate", [*SMALL_CAMERA, "progress=false", *overrides], out, data_dir)


def simulate(out, data_dir, *overrides):
    return run_simulation(run_from_config(sim_cfg(out, data_dir, *overrides)))


def test_checkpoint_trials_write_results_and_summary(tiny_checkpoint, tmp_path, data_dir):
    summary = simulate(
        tmp_path, data_dir, f"ckpt_path={tiny_checkpoint}", "sim.num_objects=2",
        "sim.trials_per_object=2", "lowlight=g1.8",
    )  # fmt: skip
    assert SCHEMA <= set(summary) and summary["complete"] is True
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["num_trials"] == 4 and saved["kind"] == "vergnet-sim-summary"
    assert saved["model"] == "vergnet" and saved["modality"] == "rgbd"
    assert saved["enhancement_trained"] is True
    assert saved["trained_on"]["format"] == "cornell" and saved["trained_on"]["synthetic"]
    assert saved["lowlight"]["gamma"] == 1.8 and saved["lowlight"]["how"] == "image_model"
    n, k = saved["num_trials"], saved["num_successes"]
    assert saved["success_ci95"] == pytest.approx(list(wilson_interval(k, n)))
    assert sum(saved["failures"].values()) == n - k
    assert set(saved["per_object"]) == {"duck", "teddy"}
    assert saved["settings"]["gripper"]["lateral_friction"] == 1.0  # friction is recorded
    records = read_results(tmp_path / "results.jsonl")
    assert [r["trial_key"] for r in records] == ["duck/0", "duck/1", "teddy/0", "teddy/1"]
    for r in records:
        assert r["pairable"] and r["seed"] == 0
        assert r["outcome"] in ("success", "no_grasp", "collision", "missed", "slipped")
        if r["grasp_px"] is not None:
            assert {"x", "y", "angle", "opening", "jaw", "quality"} <= set(r["grasp_px"])
        if not r["success"]:
            assert (tmp_path / r["failure_image"]).is_file()
    timings = [json.loads(line) for line in (tmp_path / "timings.jsonl").read_text().splitlines()]
    assert len(timings) == 4 and summary["time_per_trial_s"]["network"] > 0


def test_workers_and_reruns_give_identical_results(tiny_checkpoint, tmp_path, data_dir):
    args = [f"ckpt_path={tiny_checkpoint}", "sim.num_objects=2", "sim.trials_per_object=2"]
    one = simulate(tmp_path / "one", data_dir, *args, "sim.workers=1")
    two = simulate(tmp_path / "two", data_dir, *args, "sim.workers=2")
    again = simulate(tmp_path / "again", data_dir, *args, "sim.workers=1")
    text = (tmp_path / "one" / "results.jsonl").read_bytes()
    assert text == (tmp_path / "two" / "results.jsonl").read_bytes()
    assert text == (tmp_path / "again" / "results.jsonl").read_bytes()
    assert one["num_successes"] == two["num_successes"] == again["num_successes"]
    # another seed: other scenes
    simulate(tmp_path / "seed1", data_dir, *args, "seed=1")
    assert text != (tmp_path / "seed1" / "results.jsonl").read_bytes()


def test_two_models_on_the_same_seed_pair_up(tiny_checkpoint, tmp_path, data_dir):
    args = ["sim.num_objects=3", "sim.trials_per_object=1", "sim.save_failures=false"]
    simulate(tmp_path / "net", data_dir, f"ckpt_path={tiny_checkpoint}", *args)
    simulate(tmp_path / "blob", data_dir, "detector=depth_blob", *args)
    a, b, keys = paired_outcomes(
        read_results(tmp_path / "net" / "results.jsonl"),
        read_results(tmp_path / "blob" / "results.jsonl"),
    )
    assert keys == ["duck/0", "teddy/0", "r900/0"]
    assert paired_comparison(a, b).n == 3


def test_clutter_protocol_reports_clearance(tmp_path, data_dir):
    summary = simulate(
        tmp_path, data_dir, "detector=depth_blob", "sim.scene=clutter", "sim.clutter_scenes=1",
        "sim.world.clutter_count=[3,3]",
    )  # fmt: skip
    clutter = summary["clutter"]
    assert clutter["scenes"] == 1 and clutter["objects"] == 3
    assert clutter["grasp_attempts"] == summary["num_trials"] >= 1
    records = read_results(tmp_path / "results.jsonl")
    assert [r["attempt"] for r in records] == list(range(len(records)))
    assert [r["trial_key"] for r in records] == [f"clutter/0/{i}" for i in range(len(records))]
    assert {r["scene_key"] for r in records} == {"clutter/0"}
    assert [r["pairable"] for r in records] == [True] + [False] * (len(records) - 1)
    assert clutter["removed"] == clutter["grasp_successes"]
    assert clutter["cleared"] == int(clutter["removed"] == 3)


@pytest.mark.parametrize(
    "overrides, error, message",
    [
        (["ckpt_path=/nonexistent/model.ckpt"], FileNotFoundError, "no such checkpoint file"),
        ([], FileNotFoundError, "ckpt_path is missing"),
        (
            ["experiment=robot_sim", "ckpts.vergnet=null"],
            FileNotFoundError,
            "ckpts.vergnet is missing",
        ),
        (["detector=depth_blob", "sim.object_ids=[r1234]"], ValueError, "'r1234' is not a test"),
        (["detector=depth_blob", "sim.object_ids=[r005]"], ValueError, "'r005' is not a test"),
        (["detector=depth_blob", "sim.num_objects=500"], ValueError, "out of range"),
        (["detector=depth_blob", "sim.scene=pile"], ValueError, "unknown scene type"),
        (["detector=depth_blob", "sim.trials_per_object=0"], ValueError, "trials_per_object"),
        (["detector=depth_blob", "sim.trials_per_object=-2"], ValueError, "must be an integer"),
        (["detector=depth_blob", "sim/lighting=dim_scene"], ValueError, "lowlight.mode=physical"),
        (["detector=depth_blob", "+sim.gripper.opening=0.2"], ValueError, "unknown key"),
    ],
)
def test_bad_input_is_refused_clearly(tmp_path, data_dir, overrides, error, message):
    with pytest.raises(error, match=message):
        simulate(tmp_path, data_dir, *overrides)
    assert not (tmp_path / "summary.json").exists()


def test_earlier_results_are_not_overwritten_silently(tmp_path, data_dir):
    args = ["detector=depth_blob", "sim.num_objects=1", "sim.trials_per_object=1"]
    simulate(tmp_path, data_dir, *args)
    with pytest.raises(FileExistsError, match="overwrite=true"):
        simulate(tmp_path, data_dir, *args)
    assert simulate(tmp_path, data_dir, *args, "overwrite=true")["complete"]


def test_interrupted_run_leaves_no_complete_summary_and_resumes(tmp_path, data_dir):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    args = ["detector=depth_blob", "sim.num_objects=3", "sim.trials_per_object=4"]
    command = [
        sys.executable, str(ROOT / "src" / "simulate.py"), *args, f"hydra.run.dir={out}",
        "progress=false", *SMALL_CAMERA,
    ]  # fmt: skip
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    results = out / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and process.poll() is None:
        if results.is_file() and results.read_text().count("\n") >= 2:
            break
        time.sleep(0.05)
    assert process.poll() is None, process.stderr.read().decode()[-2000:]
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert not (out / "summary.json").exists()
    assert not list(out.glob(".summary.json*"))  # no temporary half-written summary either
    records = read_results(results)  # a partial last line is dropped, the rest parses
    assert 2 <= len(records) < 12
    # resume=true finishes it; the files equal an uninterrupted run's
    with pytest.raises(ValueError, match="other settings"):
        simulate(tmp_path / "x", data_dir, *args, f"out_dir={out}", "resume=true", "seed=5")
    summary = simulate(tmp_path / "x", data_dir, *args, f"out_dir={out}", "resume=true")
    assert summary["complete"] and summary["num_trials"] == 12
    simulate(tmp_path / "whole", data_dir, *args)
    assert results.read_bytes() == (tmp_path / "whole" / "results.jsonl").read_bytes()
    with pytest.raises(FileExistsError, match="nothing to resume"):
        simulate(tmp_path / "x", data_dir, *args, f"out_dir={out}", "resume=true")


def test_configs_compose(tmp_path, data_dir):
    cfg = sim_cfg(tmp_path, data_dir)
    assert cfg.lowlight.gamma == 1.5 and "data" not in cfg  # the node lives at the top level
    assert sim_cfg(tmp_path, data_dir, "lowlight=g1.8").lowlight.gamma == 1.8
    assert sim_cfg(tmp_path, data_dir, "lowlight.gamma=1.2").lowlight.gamma == 1.2
    dim = sim_cfg(tmp_path, data_dir, "lowlight=physical", "sim/lighting=dim_scene")
    assert dim.sim.lighting.how == "dim_scene" and dim.sim.lighting.ambient == [0.45, 0.65]
    exp = sim_cfg(
        tmp_path, data_dir, "experiment=robot_sim", "ckpts.vergnet=a.ckpt",
        "ckpts.grconvnet=b.ckpt",
    )  # fmt: skip
    assert exp.ckpt_path == "a.ckpt" and exp.sim.trials_per_object == 10
    assert exp.hydra.sweeper.params["lowlight.gamma"] == "1.0,1.2,1.5,1.8"
    assert sim_cfg(
        tmp_path, data_dir, "experiment=robot_sim_cpu", "model_key=grconvnet",
        "ckpts.grconvnet=b.ckpt",
    ).ckpt_path == "b.ckpt"  # fmt: skip
    for experiment in ("robot_sim_train", "finetune_sim"):
        train_cfg = compose_config("train", [f"experiment={experiment}"], tmp_path, data_dir)
        assert train_cfg.data.format == "jacquard" and train_cfg.data.synthetic.generator == "sim"
        assert train_cfg.data.root.endswith("/sim")
    ft = compose_config("train", ["experiment=finetune_sim"], tmp_path, data_dir)
    assert ft.data.synthetic.num_images == 111 and ft.data.synthetic.objects == "test"


def test_training_source_names_a_simulated_set(tmp_path):
    """Made by data=sim (generator sim) or by hand (its manifest): "sim"; else synthetic | folder."""
    from vergnet.sim.runner import _training_source

    (tmp_path / "manifest.json").write_text(json.dumps({"generator": "vergnet.sim.dataset"}))
    assert _training_source({"root": str(tmp_path), "synthetic": None}) == "sim"
    assert _training_source({"root": "/nowhere", "synthetic": {"generator": "sim"}}) == "sim"
    assert _training_source({"root": "/nowhere", "synthetic": {"num_images": 3}}) == "synthetic"
    assert _training_source({"root": "/nowhere", "synthetic": None}) == "folder"
