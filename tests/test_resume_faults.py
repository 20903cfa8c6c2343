"""Kill training (SIGKILL, SIGINT) at several points, resume from last.ckpt: bit-identical weights.

Training data randomness is a function of (seed, epoch, image) and torch's global RNG is re-seeded
per epoch, so a run resumed from an epoch-end checkpoint replays exactly what the uninterrupted run
did; these tests compare every tensor of the final weights with ``torch.equal``.
"""

import signal
from pathlib import Path

import pytest
import torch

import cli
from conftest import ROOT, TINY

EPOCHS, STEPS = 3, 2  # 3 epochs x 2 batches (limit_train_batches in TINY)


def _train(run_dir: Path, data_dir: Path, *extra: str):
    return cli.run(
        "train.py", *TINY, f"trainer.max_epochs={EPOCHS}", "test=false",
        f"paths.data_dir={data_dir}", f"hydra.run.dir={run_dir}", *extra,
        ok=False, extra_path=[ROOT / "tests"],
    )  # fmt: skip


def _weights(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)["state_dict"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, data_dir):
    run = tmp_path_factory.mktemp("full") / "run"
    done = _train(run, data_dir)
    assert done.returncode == 0, done.stderr[-3000:]
    return _weights(run / "checkpoints" / "last.ckpt")


def _kill_and_resume(tmp_path, data_dir, step: int, sig: int) -> dict:
    killed = _train(
        tmp_path / "killed",
        data_dir,
        "++callbacks.kill._target_=fault_callbacks.KillAt",
        f"++callbacks.kill.step={step}",
        f"++callbacks.kill.sig={sig}",
    )
    assert killed.returncode != 0  # it really was interrupted
    last = tmp_path / "killed" / "checkpoints" / "last.ckpt"
    saved = torch.load(last, weights_only=False)["global_step"] if last.is_file() else 0
    # Killed in the batch-end hook of step `step`: the last epoch end before it was saved.
    assert saved == ((step - 1) // STEPS) * STEPS  # at most one epoch lost
    args = [f"ckpt_path={last}"] if last.is_file() else []
    resumed = _train(tmp_path / "resumed", data_dir, *args)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    return _weights(tmp_path / "resumed" / "checkpoints" / "last.ckpt")


def _assert_identical(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    differ = [k for k in a if not torch.equal(a[k], b[k])]
    assert not differ, f"{len(differ)} tensors differ, e.g. {differ[:3]}"


def test_sigkill_mid_epoch_resumes_bit_identically(uninterrupted, tmp_path, data_dir):
    _assert_identical(uninterrupted, _kill_and_resume(tmp_path, data_dir, 3, signal.SIGKILL))


@pytest.mark.slow
@pytest.mark.parametrize(
    "step, sig", [(1, signal.SIGKILL), (4, signal.SIGKILL), (3, signal.SIGINT), (5, signal.SIGINT)]
)
def test_kills_at_other_points_resume_bit_identically(uninterrupted, tmp_path, data_dir, step, sig):
    _assert_identical(uninterrupted, _kill_and_resume(tmp_path, data_dir, step, sig))
