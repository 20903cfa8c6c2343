"""Checkpoints in, networks out, without Lightning: the one loader for robot, evaluation and training.

A training checkpoint (written by Lightning's ``ModelCheckpoint``) is a dict holding, among
others, ``hyper_parameters`` (the ``GraspModule``'s whole configuration: ``net`` with its
``_target_``, ``model_name``, ``decode``, ``metric``, ``loss``, ...), ``state_dict`` (the
module's tensors; the network's under the ``net.`` prefix) and ``datamodule_hyper_parameters``
(modality, input and crop size, the data source). ``load_checkpoint`` reads the file once, checks
that it is one of ours, builds the network from ``hyper_parameters["net"]`` by importing its
``_target_`` (no Hydra), and loads the weights strictly: a missing, unexpected or mis-sized
tensor is an error that says which, never a partial load.

Every failure names the file and says what it is and what was expected: a missing file, an empty,
truncated or foreign file, a whole pickled model, a bare state dict, a Lightning checkpoint of
another LightningModule, weights that do not fit the network the settings describe
(tests/test_checkpoint.py holds the table).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

from vergnet.grasp_maps import DecodeConfig

NET_PREFIX = "net."  # GraspModule keeps its network as the attribute `net`


class CheckpointError(ValueError):
    """A file that cannot be used as asked; the message names it and says what was expected."""

    def __init__(self, path: str | Path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")


def resolve_device(name: str | torch.device = "auto") -> torch.device:
    """``auto`` -> CUDA when present, else CPU; anything else goes to ``torch.device``."""
    if isinstance(name, torch.device):
        return name
    if name in (None, "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as err:
        raise ValueError(f"device={name!r}: {err}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r}, but no CUDA device is available (use auto or cpu)")
    return device


def _first_line(err: BaseException) -> str:
    return str(err).splitlines()[0][:160] if str(err) else type(err).__name__


def read_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict, with clear errors for files that are not vergnet checkpoints."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(path, "the file is empty (an interrupted save?)")
    try:
        raw = torch.load(path, map_location="cpu", weights_only=False)  # our own files only
    except (ImportError, AttributeError) as err:  # a pickled object of a class not found here
        raise CheckpointError(
            path,
            f"pickles an object whose class cannot be imported here ({_first_line(err)}): a "
            "whole model saved from other code, not a vergnet training checkpoint",
        ) from None
    except Exception as err:  # noqa: BLE001  (corrupt files make the unpickler raise anything)
        raise CheckpointError(
            path,
            f"cannot be read as a torch checkpoint ({_first_line(err)}); the file is truncated, "
            "corrupt or not a checkpoint",
        ) from None
    if not isinstance(raw, dict):
        raise CheckpointError(
            path, f"holds a {type(raw).__name__}, not a checkpoint dict (a whole pickled model?)"
        )
    if "hyper_parameters" not in raw:
        if raw and all(isinstance(v, torch.Tensor) for v in raw.values()):
            raise CheckpointError(
                path,
                f"is a bare state dict ({len(raw)} tensors) without the model's settings; vergnet "
                "needs a training checkpoint (<run>/checkpoints/*.ckpt)",
            )
        raise CheckpointError(
            path, f"has no 'hyper_parameters' (keys: {sorted(raw)[:8]}): not a training checkpoint"
        )
    hp = raw["hyper_parameters"]
    if not isinstance(hp, dict) or "net" not in hp or "_target_" not in dict(hp["net"] or {}):
        keys = sorted(dict(hp)) if isinstance(hp, dict) else type(hp).__name__
        raise CheckpointError(
            path,
            f"is a Lightning checkpoint of another module (hyper-parameters {keys}); a vergnet "
            "checkpoint has hyper_parameters.net._target_ naming the grasp network",
        )
    if "state_dict" not in raw:
        raise CheckpointError(path, "has no 'state_dict': the weights are missing")
    return raw


def _import(target: str):
    module_name, _, attr = target.rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"_target_={target!r} cannot be imported ({err})") from None


def build_network(net_cfg: dict) -> nn.Module:
    """The network ``{"_target_": "vergnet.models.vergnet.VERGNet", **kwargs}`` describes."""
    cfg = dict(net_cfg)
    target = cfg.pop("_target_", None)
    if not target:
        raise ValueError(f"net config has no _target_: {cfg}")
    cls = _import(target)
    params = inspect.signature(cls).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(cfg) - set(params))
        if unknown:
            raise ValueError(f"{target} has no parameter(s) {unknown}; it takes {sorted(params)}")
    return cls(**cfg)


def network_state(state_dict: dict) -> dict:
    """The network's tensors of a GraspModule state dict (the ``net.`` prefix removed)."""
    return {k[len(NET_PREFIX) :]: v for k, v in state_dict.items() if k.startswith(NET_PREFIX)}


def state_mismatch(net: nn.Module, state: dict) -> str:
    """'' when ``state`` fits ``net`` exactly, else a short account of what differs."""
    own = net.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    sized = [
        f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}"
        for k in sorted(set(own) & set(state))
        if tuple(state[k].shape) != tuple(own[k].shape)
    ]
    parts = []
    for label, items in (("missing", missing), ("unexpected", unexpected), ("mis-sized", sized)):
        if items:
            shown = ", ".join(items[:3]) + (
                f", ... ({len(items)} in all)" if len(items) > 3 else ""
            )
            parts.append(f"{len(items)} {label} ({shown})")
    return "; ".join(parts)


def settings_difference(a: dict, b: dict, keys=None) -> list[str]:
    """``["channels: 16 (checkpoint) vs 32 (config)", ...]`` for the keys whose values differ."""
    keys = sorted(set(a) | set(b)) if keys is None else keys
    return [f"{k}: {a.get(k)!r} vs {b.get(k)!r}" for k in keys if a.get(k) != b.get(k)]


@dataclass
class Checkpoint:
    """A loaded checkpoint: the network in eval mode and the settings it was trained with.

    ``hparams``: the GraspModule's hyper-parameters (plain dicts). ``data``: the DataModule's
    hyper-parameters, or None when the checkpoint has none. ``epoch`` / ``global_step``: where
    training was when it was saved.
    """

    path: Path
    net: nn.Module
    hparams: dict
    data: dict | None = None
    epoch: int | None = None
    global_step: int | None = None
    raw_keys: list = field(default_factory=list)

    @property
    def model_name(self) -> str:
        return str(self.hparams.get("model_name", type(self.net).__name__))

    def decode_config(self, **overrides) -> DecodeConfig:
        """The decoding settings the model was trained with, with ``overrides`` applied."""
        return DecodeConfig(**{**dict(self.hparams.get("decode") or {}), **overrides})


def load_checkpoint(
    path: str | Path, device: str | torch.device = "cpu", raw: dict | None = None
) -> Checkpoint:
    """Read ``path`` (or use its already-read ``raw`` dict) -> ``Checkpoint`` on ``device``."""
    path = Path(path)
    raw = raw if raw is not None else read_checkpoint(path)
    hp = dict(raw["hyper_parameters"])
    try:
        net = build_network(dict(hp["net"]))
    except (TypeError, ValueError) as err:
        raise CheckpointError(path, f"its network cannot be built: {err}") from None
    state = network_state(raw["state_dict"])
    problem = state_mismatch(net, state)
    if problem:
        net_cfg = {k: v for k, v in dict(hp["net"]).items() if k != "_target_"}
        raise CheckpointError(
            path,
            f"its weights do not fit the network its settings describe "
            f"({hp['net']['_target_']}, {net_cfg}): {problem}. The weights come from another "
            "network (another model or width) than hyper_parameters.net says",
        )
    net.load_state_dict(state, strict=True)
    net.eval().to(resolve_device(device))
    return Checkpoint(
        path=path,
        net=net,
        hparams=hp,
        data=raw.get("datamodule_hyper_parameters"),
        epoch=raw.get("epoch"),
        global_step=raw.get("global_step"),
        raw_keys=sorted(raw),
    )
