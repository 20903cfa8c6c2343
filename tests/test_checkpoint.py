"""vergnet.checkpoint: one table of bad files, each failing with a message that names the file, says
what it is and what was expected; the good case loads strictly without Lightning."""

from __future__ import annotations

import pickle
import random
import sys
import types
from pathlib import Path

import pytest
import torch

from vergnet.checkpoint import CheckpointError, load_checkpoint, read_checkpoint
from vergnet.inference import GraspDetector
from vergnet.models import GRConvNet, VERGNet

NET = {"_target_": "vergnet.models.vergnet.VERGNet", "in_channels": 4, "channels": 8}
DATA = {"modality": "rgbd", "input_size": 64, "crop_size": 100, "eval_crop": "image_center"}


def good(net_cfg: dict | None = None, net=None, **extra) -> dict:
    """A checkpoint dict as Lightning writes one of a GraspModule (the keys the loader reads)."""
    net_cfg = dict(net_cfg or NET)
    if net is None:
        torch.manual_seed(0)
        net = VERGNet(4, 8)
    raw = {
        "epoch": 3,
        "global_step": 12,
        "pytorch-lightning_version": "2.6.6",
        "hyper_parameters": {"net": net_cfg, "model_name": "vergnet", "decode": {"top_k": 2}},
        "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
        "datamodule_hyper_parameters": dict(DATA),
        "optimizer_states": [],
    }
    raw.update(extra)
    return raw


def save(path: Path, obj) -> Path:
    torch.save(obj, path)
    return path


def pickled_module_of_a_lost_class(path: Path) -> Path:
    """A whole nn.Module pickled from a module that no longer exists where it is loaded."""
    module = types.ModuleType("vanished_models")
    exec("from torch import nn\nclass Net(nn.Module):\n    pass\n", module.__dict__)
    sys.modules["vanished_models"] = module
    try:
        torch.save(module.Net(), path)
    finally:
        del sys.modules["vanished_models"]
    return path


def truncated(path: Path) -> Path:
    save(path, good())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


# name -> (make the file in a tmp dir, regex the message must match after "<path>: ")
CASES = {
    "missing": (lambda p: p, "no such checkpoint file"),
    "empty": (lambda p: (p.write_bytes(b""), p)[1], r"the file is empty \(an interrupted save\?\)"),
    "truncated": (truncated, r"cannot be read as a torch checkpoint .*truncated, corrupt or not"),
    "random bytes": (
        lambda p: (p.write_bytes(random.Random(0).randbytes(4096)), p)[1],
        r"cannot be read as a torch checkpoint .*truncated, corrupt or not a checkpoint",
    ),
    "a text file": (
        lambda p: (p.write_text("model: vergnet\nlr: 0.001\n"), p)[1],
        r"cannot be read as a torch checkpoint",
    ),
    "whole pickled model": (
        lambda p: save(p, VERGNet(4, 8)),
        r"holds a VERGNet, not a checkpoint dict \(a whole pickled model\?\)",
    ),
    "pickled model of a lost class": (
        pickled_module_of_a_lost_class,
        r"pickles an object whose class cannot be imported .*vanished_models.*not a vergnet "
        "training checkpoint",
    ),
    "a list": (lambda p: save(p, [1, 2, 3]), r"holds a list, not a checkpoint dict"),
    "bare state dict": (
        lambda p: save(p, VERGNet(4, 8).state_dict()),
        r"is a bare state dict \(\d+ tensors\) without the model's settings; vergnet needs a "
        r"training checkpoint",
    ),
    "dict of other things": (
        lambda p: save(p, {"model": "x", "weights": [1]}),
        r"has no 'hyper_parameters' \(keys: \['model', 'weights'\]\): not a training checkpoint",
    ),
    "Lightning checkpoint of another module": (
        lambda p: save(p, good(hyper_parameters={"lr": 0.1, "hidden": 64})),
        r"is a Lightning checkpoint of another module \(hyper-parameters \['hidden', 'lr'\]\); a "
        "vergnet checkpoint has hyper_parameters.net._target_",
    ),
    "no weights": (
        lambda p: save(p, {k: v for k, v in good().items() if k != "state_dict"}),
        r"has no 'state_dict': the weights are missing",
    ),
    "unknown network class": (
        lambda p: save(p, good({**NET, "_target_": "vergnet.models.vergnet.VERGNet9"})),
        r"its network cannot be built: _target_='vergnet.models.vergnet.VERGNet9' cannot be imported",
    ),
    "unknown network parameter": (
        lambda p: save(p, good({**NET, "chanels": 8})),
        r"its network cannot be built: .*VERGNet has no parameter\(s\) \['chanels'\]",
    ),
    "weights of a wider network": (
        lambda p: save(p, good(net=VERGNet(4, 16))),  # hparams say channels 8
        r"its weights do not fit the network its settings describe \(vergnet.models.vergnet.VERGNet, "
        r"\{'in_channels': 4, 'channels': 8\}\): \d+ mis-sized \(\S+ \(\d+, \d+, \d+, \d+\) vs "
        r"\(\d+, \d+, \d+, \d+\), .*\.\.\. \(\d+ in all\)\)\. The weights come from another network",
    ),
    "weights of another network": (
        lambda p: save(p, good(net=GRConvNet(4, 8))),
        r"its weights do not fit the network its settings describe .*: \d+ missing \(.*\); \d+ "
        r"unexpected \(",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_checkpoint_is_named_and_explained(case, tmp_path):
    make, message = CASES[case]
    path = make(tmp_path / "model.ckpt")
    with pytest.raises(CheckpointError) as info:
        load_checkpoint(path)
    text = str(info.value)
    assert text.startswith(f"{tmp_path / 'model.ckpt'}: "), text
    assert info.value.path == str(tmp_path / "model.ckpt")
    import re

    assert re.search(message, info.value.problem), info.value.problem
    assert len(text) < 600 and "tensor(" not in text  # an account, never a state-dict dump
    # The detector reports the same error (it loads through the same function).
    with pytest.raises(CheckpointError, match=re.escape(info.value.problem[:40])):
        GraspDetector.from_checkpoint(path, device="cpu")


def test_good_checkpoint_loads_strictly(tmp_path):
    raw = good()
    path = save(tmp_path / "last.ckpt", raw)
    ckpt = load_checkpoint(path)
    assert isinstance(ckpt.net, VERGNet) and not ckpt.net.training
    assert (ckpt.epoch, ckpt.global_step, ckpt.model_name) == (3, 12, "vergnet")
    assert ckpt.data == DATA and ckpt.decode_config().top_k == 2
    for key, value in ckpt.net.state_dict().items():
        assert torch.equal(value, raw["state_dict"][f"net.{key}"]), key
    assert read_checkpoint(path)["hyper_parameters"]["net"] == NET
    detector = GraspDetector.from_checkpoint(path, device="cpu")
    assert detector.settings()["checkpoint"] == str(path)


def test_checkpoint_without_data_settings_needs_them_given(tmp_path):
    raw = good()
    del raw["datamodule_hyper_parameters"]
    path = save(tmp_path / "nodata.ckpt", raw)
    assert load_checkpoint(path).data is None  # the network itself loads
    with pytest.raises(ValueError, match=r"nodata\.ckpt: the checkpoint holds no DataModule"):
        GraspDetector.from_checkpoint(path, device="cpu")


def test_plain_pickle_is_not_a_checkpoint(tmp_path):
    path = tmp_path / "numbers.pkl"
    path.write_bytes(pickle.dumps({"a": 1}))  # pickle's format, not torch's
    with pytest.raises(
        CheckpointError, match=r"numbers\.pkl: cannot be read as a torch checkpoint"
    ):
        read_checkpoint(path)
