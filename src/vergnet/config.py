"""OmegaConf resolvers the configs use; the entry points register them (``register_resolvers``)."""

from __future__ import annotations

import uuid
from pathlib import Path

from omegaconf import OmegaConf

from vergnet.imaging import MODALITY_CHANNELS  # noqa: F401  (their one home; re-exported)


def in_channels(modality: str) -> int:
    """Network input channels for a data modality (channel order: depth first, then R, G, B)."""
    if modality not in MODALITY_CHANNELS:
        raise ValueError(
            f"data.modality must be one of {sorted(MODALITY_CHANNELS)}, got {modality!r}"
        )
    return MODALITY_CHANNELS[modality]


def scaled(base: int, width: float) -> int:
    """``${scaled:32,${width}}``: a channel count scaled by the width multiplier (at least 1)."""
    return max(1, int(round(base * float(width))))


def project_root() -> str:
    """The checkout holding ``conf/`` (editable install), else the working directory."""
    here = Path(__file__).resolve().parents[2]
    return str(here if (here / "conf").is_dir() else Path.cwd())


def run_suffix() -> str:
    """A short random id; cached, so one process resolves it to one value."""
    return uuid.uuid4().hex[:6]


def training_resume(task_name: str, ckpt_path: str | None) -> str | None:
    """``${training_resume:${task_name},${oc.select:ckpt_path,null}}``: the checkpoint a training
    run resumes from (its wandb run continues), or None. Only ``task_name`` "train" resumes:
    eval.py's ``ckpt_path`` is the checkpoint it scores, and its wandb run is its own."""
    return ckpt_path if task_name == "train" and ckpt_path else None


def register_resolvers() -> None:
    """Register the resolvers (idempotent): in_channels, scaled, project_root, run_suffix,
    training_resume."""
    resolvers = {
        "in_channels": in_channels,
        "scaled": scaled,
        "project_root": project_root,
        "run_suffix": run_suffix,
        "training_resume": training_resume,
    }
    for name, fn in resolvers.items():
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn, use_cache=name == "run_suffix")
