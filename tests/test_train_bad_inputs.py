"""train.py's bad inputs and faults, as a table: each gives a clear error, never a silent result.

Cases the data layer owns (corrupt files, labels, folders) are in tests/test_data_bad_inputs.py;
checkpoint files in tests/test_checkpoint.py. These are the training entry point's own.
"""

import json
from pathlib import Path

import pytest
import torch

import cli
from conftest import TINY, compose_config
from vergnet.module import TrainingDiverged
from vergnet.training import train


@pytest.fixture(scope="module")
def trained(tmp_path_factory, data_dir):
    """Tiny checkpoints: VERGNet at width 0.25 and GR-ConvNet, 1 epoch each."""
    out = {}
    for name, extra in (("vergnet", []), ("grconvnet", ["model=grconvnet"])):
        run = tmp_path_factory.mktemp(name)
        train(compose_config("train", [*TINY, *extra, "test=false"], run, data_dir))
        out[name] = Path(json.loads((run / "train_summary.json").read_text())["last_checkpoint"])
    return out


# (case, extra overrides, checkpoint to use for {ckpt}, expected exception, message fragment)
CASES = [
    ("NaN loss (lr 1e30)", ["optimizer.lr=1e30", "trainer.max_epochs=2"], None,
     TrainingDiverged, "non-finite term(s)"),
    ("init_from another model", ["init_from={grconvnet}", "model=vergnet"], None,
     ValueError, "the checkpoint's network differs"),
    ("init_from another width", ["init_from={vergnet}", "width=0.5"], None,
     ValueError, "channels: 8 vs 16"),
    ("resume another model", ["ckpt_path={grconvnet}"], None,
     ValueError, "cannot resume, the checkpoint's network differs"),
    ("resume and init_from", ["ckpt_path={vergnet}", "init_from={vergnet}"], None,
     ValueError, "exclude each other"),
    ("eval_split unknown", ["eval_split=foo"], None, ValueError, "eval_split='foo'"),
    ("init_from missing file", ["init_from=/nonexistent/x.ckpt"], None,
     ValueError, "no such checkpoint file"),
]  # fmt: skip


@pytest.mark.parametrize("case, extra, _, error, message", CASES, ids=[c[0] for c in CASES])
def test_training_refuses(case, extra, _, error, message, trained, tiny_train_cfg):
    extra = [e.format(**{k: str(v) for k, v in trained.items()}) for e in extra]
    cfg = tiny_train_cfg(*extra)
    with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)")):
        train(cfg)
    ckpts = list(Path(cfg.paths.output_dir).glob("checkpoints/epoch_*.ckpt"))
    if error is TrainingDiverged:
        assert not ckpts  # no "best" checkpoint of a diverged model


def test_diverged_message_names_step_term_and_learning_rate(tiny_train_cfg):
    with pytest.raises(TrainingDiverged) as err:
        train(tiny_train_cfg("optimizer.lr=1e30", "enhancement=off"))
    text = str(err.value)
    assert "step" in text and "learning rate" in text and "e+" in text and "grasp" in text


def test_init_from_takes_network_and_input_settings_from_the_checkpoint(
    trained, tmp_path, data_dir
):
    # Without explicit width / input size the composed config (scale=cpu) says width 0.5 and
    # 112 px; the checkpoint is 0.25 / 64 px: its settings are taken.
    overrides = [o for o in TINY if not o.startswith(("width=", "data.input_size="))]
    cfg = compose_config(
        "train", [*overrides, f"init_from={trained['vergnet']}", "test=false"], tmp_path, data_dir
    )
    assert cfg.model.net.channels == 16 and cfg.data.input_size == 112
    train(cfg)
    assert cfg.model.net.channels == 8 and cfg.data.input_size == 64


def test_init_from_partial_load_reports_what_was_loaded(trained, tiny_train_cfg, caplog):
    import logging

    caplog.set_level(logging.INFO)
    cfg = tiny_train_cfg(f"init_from={trained['grconvnet']}", "init_strict=false", "test=false")
    train(cfg)
    assert any("init_from=" in r.message and "tensors" in r.message for r in caplog.records)


def _cli(*args):
    return cli.run("train.py", *args, ok=False)


@pytest.mark.parametrize(
    "args, message",
    [
        (["+optimizer.lrr=0.1"], "torch.optim.Adam has no parameter 'lrr'"),
        (["+foo=1"], "top-level key that nothing reads"),
        (["data.lowlight.gamma=1.8"], "lowlight.gamma=1.8"),
        (["data.root=/my", "data/cornell"], "Quote it"),
        (["optimizer.lr=1e30", "trainer.max_epochs=1"], "non-finite"),
    ],
)
def test_cli_errors_are_one_clear_line(args, message, tmp_path, data_dir):
    run = _cli(*TINY, f"paths.data_dir={data_dir}", f"hydra.run.dir={tmp_path / 'run'}", *args)
    assert run.returncode != 0
    assert message in run.stderr, run.stderr[-2000:]
    assert "Traceback" not in run.stderr


def test_a_new_run_never_overwrites_an_earlier_one(tmp_path, data_dir):
    run_dir = tmp_path / "run"
    common = [*TINY, "trainer.limit_test_batches=1", f"paths.data_dir={data_dir}"]
    first = _cli(*common, f"hydra.run.dir={run_dir}")
    assert first.returncode == 0, first.stderr[-2000:]
    before = (run_dir / "metrics.json").read_bytes()
    log = (run_dir / "train.log").read_text()  # one line per epoch, and Lightning's own messages
    assert "epoch 1/1  step 2" in log and "`Trainer.fit` stopped" in log
    second = _cli(*common, "seed=7", f"hydra.run.dir={run_dir}")
    assert second.returncode != 0 and "is not empty" in second.stderr
    assert (run_dir / "metrics.json").read_bytes() == before
    assert not list(run_dir.glob("checkpoints/*-v1.ckpt"))
    # Resuming the run from its own last.ckpt is allowed; so is an explicit overwrite.
    resume = _cli(*common, f"ckpt_path={run_dir / 'checkpoints' / 'last.ckpt'}",
                  "trainer.max_epochs=2", f"hydra.run.dir={run_dir}")  # fmt: skip
    assert resume.returncode == 0, resume.stderr[-2000:]
    again = _cli(*common, "overwrite=true", f"hydra.run.dir={run_dir}")
    assert again.returncode == 0, again.stderr[-2000:]


def test_last_checkpoint_holds_the_final_weights_when_the_metric_stopped_improving(
    tiny_train_cfg,
):
    # lr 0: the validation metric cannot improve after epoch 1, so "best" stays epoch 1; BatchNorm
    # statistics still change every step, so the final weights differ from the best ones.
    cfg = tiny_train_cfg("optimizer.lr=0", "trainer.max_epochs=3", "test=false")
    train(cfg)
    ckpt_dir = Path(cfg.paths.output_dir) / "checkpoints"
    last = torch.load(ckpt_dir / "last.ckpt", weights_only=False)
    best = torch.load(next(ckpt_dir.glob("epoch_*.ckpt")), weights_only=False)
    assert best["epoch"] == 0 and last["global_step"] == 3 * 2  # 3 epochs x 2 batches
    assert last["epoch"] == 2
    differs = [k for k, v in last["state_dict"].items()
               if "running_mean" in k and not torch.equal(v, best["state_dict"][k])]  # fmt: skip
    assert differs
