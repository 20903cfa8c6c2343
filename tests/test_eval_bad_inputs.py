"""eval.py's bad inputs, as a table, and evaluation on folders of one's own (real samples both ways).

Checkpoint files in detail: tests/test_checkpoint.py; data folders in detail:
tests/test_data_bad_inputs.py. These are what a user meets through the evaluation entry point.
"""

import json
from pathlib import Path

import pytest
from omegaconf import open_dict

import cli
from conftest import TINY, compose_config
from vergnet.data.lowlight_copy import make_lowlight_copy
from vergnet.evaluation import evaluate
from vergnet.training import train


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, data_dir):
    """A tiny VERGNet checkpoint on the toy synthetic set, and that set's folder."""
    out = tmp_path_factory.mktemp("train")
    train(compose_config("train", [*TINY, "test=false"], out, data_dir))
    ckpt = Path(json.loads((out / "train_summary.json").read_text())["best_checkpoint"])
    folder = next((data_dir / "synthetic").glob("cornell-*"))
    return ckpt, folder


def _eval(tmp_path, data_dir, *overrides):
    overrides = list(overrides)
    cfg = compose_config("eval", [*overrides, "logger=csv"], tmp_path, data_dir)
    with open_dict(cfg):
        cfg.timing_repeats = 2
    return evaluate(cfg, overrides=overrides)


def _garbage(tmp_path: Path, name: str, content: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content)
    return path


# (case, overrides with {ckpt} / {folder} / {tmp} placeholders, expected message fragment)
CASES = [
    ("missing checkpoint", ["ckpt_path={tmp}/nope.ckpt"], "no such checkpoint file"),
    ("empty checkpoint", ["ckpt_path={tmp}/empty.ckpt"], "the file is empty"),
    ("random bytes", ["ckpt_path={tmp}/noise.ckpt"], "cannot be read as a torch checkpoint"),
    ("unknown split", ["ckpt_path={ckpt}", "split=foo"], "split='foo'"),
    ("real root missing", ["ckpt_path={ckpt}", "data=cornell", "data.root={tmp}/nowhere"],
     "is not a directory"),
    ("synthetic into a real folder", ["ckpt_path={ckpt}", "data=synthetic", "data.root={folder}/.."],
     "holds"),
    ("low-light copy darkened again", ["ckpt_path={ckpt}", "data=cornell", "data.root={tmp}/dark"],
     "already a low-light copy"),
]  # fmt: skip


@pytest.mark.parametrize("case, overrides, message", CASES, ids=[c[0] for c in CASES])
def test_evaluation_refuses(case, overrides, message, tiny, tmp_path, data_dir):
    ckpt, folder = tiny
    _garbage(tmp_path, "empty.ckpt", b"")
    _garbage(tmp_path, "noise.ckpt", bytes(range(256)) * 40)
    if "dark" in " ".join(overrides):
        make_lowlight_copy(folder, tmp_path / "dark", "cornell", {"mode": "gamma"}, progress=False)
    if case == "synthetic into a real folder":  # a folder holding a real dataset beside the cache
        (folder.parent / "01").mkdir(exist_ok=True)
    values = {"ckpt": ckpt, "folder": folder, "tmp": tmp_path}
    try:
        with pytest.raises(ValueError, match=message.replace("(", r"\(")):
            _eval(tmp_path / "run", data_dir, *[o.format(**values) for o in overrides])
    finally:
        if (folder.parent / "01").is_dir():
            (folder.parent / "01").rmdir()


def test_a_low_light_copy_is_scored_as_it_is(tiny, tmp_path, data_dir):
    ckpt, folder = tiny
    make_lowlight_copy(folder, tmp_path / "dark", "cornell", {"mode": "gamma"}, progress=False)
    result = _eval(
        tmp_path / "run", data_dir, f"ckpt_path={ckpt}", "data=cornell",
        f"data.root={tmp_path / 'dark'}", "lowlight=none", "split=all",
    )  # fmt: skip
    assert result["num_images"] == 16 and result["data"]["source"] == "folder"
    assert result["lowlight"]["applied"].startswith("offline copy")


def test_eval_cli_errors_are_one_line(tiny, tmp_path, data_dir):
    ckpt, _ = tiny
    done = cli.run("eval.py", f"ckpt_path={ckpt}", "split=foo", f"paths.data_dir={data_dir}",
                   f"hydra.run.dir={tmp_path / 'run'}", "logger=csv", ok=False)  # fmt: skip
    assert done.returncode == 1 and "split='foo'" in done.stderr and "Traceback" not in done.stderr
    assert (done.stdout + done.stderr).count("split='foo'") == 1  # once on the console ...
    assert "split='foo'" in (tmp_path / "run" / "eval.log").read_text()  # ... and in the log


@pytest.fixture(scope="module")
def real_checkpoints(tmp_path_factory, shared_data):
    """Tiny checkpoints trained on the real Cornell and on the real Jacquard samples."""
    out = {}
    for name, data in (("cornell", ["data=cornell"]), ("jacquard", ["data=jacquard"])):
        run = tmp_path_factory.mktemp(name)
        tiny = [o for o in TINY if not o.startswith(("data.synthetic", "++data.synthetic"))]
        root = shared_data / name / ("01" if name == "cornell" else "")
        cfg = compose_config(
            "train", [*data, *tiny, f"data.root={root}", "data.split.train_fraction=0.7",
                      "data.crop_size=null" if name == "jacquard" else "data.crop_size=224",
                      "test=false"], run, tmp_path_factory.mktemp("d"),
        )  # fmt: skip
        train(cfg)
        out[name] = json.loads((run / "train_summary.json").read_text())["best_checkpoint"]
    return out


@pytest.mark.parametrize("trained, scored", [("cornell", "jacquard"), ("jacquard", "cornell")])
def test_cross_dataset_evaluation_on_real_samples(trained, scored, real_checkpoints, shared_data,
                                                  tmp_path):  # fmt: skip
    root = shared_data / scored / ("01" if scored == "cornell" else "")
    result = _eval(
        tmp_path / "run", tmp_path / "d", f"ckpt_path={real_checkpoints[trained]}",
        f"data={scored}", f"data.root={root}", "split=all",
    )  # fmt: skip
    crop = result["data"]["crop"]
    assert result["data"]["format"] == scored and result["num_images"] >= 10
    assert crop["input_size"] == 64  # the checkpoint's network input
    # ... and the scored dataset's own crop window: Jacquard's whole frame, Cornell's 224 px.
    assert crop["crop_size"] == (None if scored == "jacquard" else 224)
    assert crop["crop_window"] == ("whole shorter side" if scored == "jacquard" else "224 frame px")
    assert result["data"]["source"] == "folder" and 0 <= result["grasp_accuracy"] <= 1
