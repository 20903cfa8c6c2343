"""Run directories that keep what they hold: no overwrite, a last checkpoint that is the latest, logs.

- ``RunDirGuard`` (a Hydra callback, conf/hydra/default.yaml): before Hydra writes anything, a run
  into an existing, non-empty directory (an explicit ``hydra.run.dir`` or ``hydra.sweep.dir``) is
  refused, unless the run resumes from a checkpoint inside it (``ckpt_path=<dir>/...``) or
  ``overwrite=true`` is given. DDP worker processes (LOCAL_RANK > 0) re-enter their parent's
  directory and are let through.
- ``LastCheckpoint`` (a Lightning callback): ``last.ckpt`` holds the latest weights at every epoch
  end (after validation), optionally every N optimiser steps, and the final weights when training
  ends, written atomically (a kill never leaves half a checkpoint). Lightning 2.6's
  ``ModelCheckpoint(save_last=True)`` writes it only when a top-k checkpoint is saved, so a run
  whose metric stopped improving kept the weights of that early epoch as "last".
- ``OverfitCheck`` (``debug=overfit``): the grasp loss, not the total, must fall towards 0.
- ``EpochSummary``: one log line per epoch (epoch, losses, validation accuracy, time), which a
  run writing to a file or CI shows where a progress bar shows nothing.
- ``route_lightning_logs``: Lightning's loggers propagate to the root logger, so its messages
  reach the run's log file (``<run>/<task>.log``) as well as the console.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path

import lightning as L
from hydra.experimental.callback import Callback as HydraCallback
from lightning.pytorch.callbacks import Checkpoint, ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

LAST = "last.ckpt"


class RunDirError(RuntimeError):
    """A run would overwrite an earlier run's results."""


def _is_worker_process() -> bool:
    return int(os.environ.get("LOCAL_RANK", "0") or 0) > 0


def check_run_dir(run_dir: str | Path, ckpt_path: str | None, overwrite: bool) -> None:
    """Raise ``RunDirError`` when ``run_dir`` holds files and the run neither resumes from a
    checkpoint inside it nor has ``overwrite``."""
    run_dir = Path(run_dir).resolve()
    if overwrite or not run_dir.is_dir() or not any(run_dir.iterdir()) or _is_worker_process():
        return
    if ckpt_path:
        ckpt = Path(str(ckpt_path)).expanduser().resolve()
        if run_dir in ckpt.parents:
            return  # resuming this very run
    contents = sorted(p.name for p in run_dir.iterdir())
    shown = ", ".join(contents[:6]) + (", ..." if len(contents) > 6 else "")
    raise RunDirError(
        f"run directory {run_dir} is not empty ({shown}): a new run would replace its results. "
        "Pick another hydra.run.dir, resume it with ckpt_path=<that dir>/checkpoints/last.ckpt, "
        "or pass overwrite=true"
    )


class RunDirGuard(HydraCallback):
    """Refuse to start a run or sweep in a non-empty directory (see ``check_run_dir``).

    Hydra turns exceptions raised by callbacks into warnings, so the refusal is a message on
    stderr and ``SystemExit(1)``, which it lets through.
    """

    @staticmethod
    def _check(run_dir, ckpt_path, config: DictConfig) -> None:
        try:
            check_run_dir(
                run_dir, ckpt_path, bool(OmegaConf.select(config, "overwrite", default=False))
            )
        except RunDirError as err:
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(1) from None

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        self._check(
            OmegaConf.select(config, "hydra.run.dir"),
            OmegaConf.select(config, "ckpt_path", default=None),
            config,
        )

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        self._check(OmegaConf.select(config, "hydra.sweep.dir"), None, config)


class LastCheckpoint(Checkpoint):
    """Keep ``<dirpath>/last.ckpt`` = the latest weights (see the module docstring).

    A ``Checkpoint``, so that Lightning runs it after the ``ModelCheckpoint`` that picks the best
    (Lightning moves checkpoint callbacks to the end of the list, in their order; ``train`` puts
    this one last): the saved selection state then includes this epoch's score, and a resumed run
    knows which checkpoint is best (as a plain callback it ran first and saved the state of the
    epoch before).

    Args:
        dirpath: the checkpoint folder. every_n_train_steps: also save every N optimiser steps
            (long GPU epochs); None or 0 saves at epoch ends and at the end of training only.
    """

    def __init__(self, dirpath: str | Path, every_n_train_steps: int | None = None):
        self.dirpath = Path(dirpath)
        n = int(every_n_train_steps or 0)
        if n < 0:
            raise ValueError(f"every_n_train_steps must be >= 0 or null, got {every_n_train_steps}")
        self.every_n_train_steps = n
        self.last_model_path = ""
        self._saved_step = -1

    def save(self, trainer: L.Trainer) -> None:
        """Write last.ckpt atomically (every rank calls this: saving is a collective)."""
        if trainer.sanity_checking or trainer.global_step == self._saved_step:
            return
        path = self.dirpath / LAST
        temp = self.dirpath / f".{LAST}.tmp"
        trainer.save_checkpoint(temp)  # rank 0 writes; all ranks meet at its barrier
        if trainer.is_global_zero:
            os.replace(temp, path)
        self._saved_step = trainer.global_step
        self.last_model_path = str(path)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        n = self.every_n_train_steps
        if n and trainer.global_step and trainer.global_step % n == 0:
            self.save(trainer)

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        self.save(trainer)

    def on_train_end(self, trainer, pl_module) -> None:
        self.save(trainer)

    def state_dict(self) -> dict:
        return {"last_model_path": self.last_model_path}

    def load_state_dict(self, state_dict: dict) -> None:
        self.last_model_path = state_dict.get("last_model_path", "")


class EpochSummary(L.Callback):
    """Log one line per training epoch: losses, validation accuracy and wall time."""

    KEYS = ("train/loss", "train/grasp", "val/loss", "val/grasp_acc")

    def __init__(self) -> None:
        self._start = time.perf_counter()

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._start = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero or trainer.sanity_checking:
            return
        metrics = trainer.callback_metrics
        parts = []
        for key in self.KEYS:
            for name in (f"{key}_epoch", key):
                if name in metrics:
                    parts.append(f"{key} {float(metrics[name]):.4g}")
                    break
        epochs = trainer.max_epochs if trainer.max_epochs and trainer.max_epochs > 0 else "?"
        log.info(
            f"epoch {trainer.current_epoch + 1}/{epochs}  step {trainer.global_step}  "
            + "  ".join(parts)
            + f"  ({time.perf_counter() - self._start:.1f} s)"
        )


class OverfitCheck(L.Callback):
    """``debug=overfit``: the GRASP loss must fall towards 0 on a few fixed batches.

    The total loss cannot: the enhancement terms have a floor (an image cannot be at once
    smooth, exposed at E and colour-balanced), so the check reads ``train/grasp``. At the end it
    logs the first and last epoch's grasp loss and warns when it fell by less than
    ``min_reduction`` (10x by default): the pipeline cannot fit what it is shown.
    """

    def __init__(self, min_reduction: float = 10.0):
        self.min_reduction = float(min_reduction)
        self.history: list[float] = []

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        value = trainer.callback_metrics.get("train/grasp_epoch")
        if value is not None:
            self.history.append(float(value))

    def on_train_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero or len(self.history) < 2:
            return
        first, last = self.history[0], self.history[-1]
        ratio = first / last if last > 0 else float("inf")
        enh = trainer.callback_metrics.get("train/enhance_epoch")
        floor = f"; the enhancement loss ends at {float(enh):.4g} (it has a floor)" if enh else ""
        message = f"overfit: grasp loss {first:.4g} -> {last:.4g} ({ratio:.1f}x lower){floor}"
        if ratio < self.min_reduction:
            log.warning(f"{message}: less than {self.min_reduction:g}x, the pipeline does not fit")
        else:
            log.info(message)


def route_lightning_logs() -> None:
    """Let Lightning's loggers reach the root handlers (console and the run's log file).

    Imported before Hydra configured logging, Lightning attaches its own console handler and
    stops propagation; undo that so there is one console line per message and a file copy.
    """
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        logger = logging.getLogger(name)
        for handler in list(logger.handlers):
            if type(handler) is logging.StreamHandler:
                logger.removeHandler(handler)
        logger.propagate = True


def model_checkpoint(trainer: L.Trainer) -> ModelCheckpoint | None:
    """The first ``ModelCheckpoint`` (the one that picks the best), or None; not
    ``trainer.checkpoint_callback``, which may be a ``LastCheckpoint`` when there is none."""
    return next((cb for cb in trainer.callbacks if isinstance(cb, ModelCheckpoint)), None)


def last_checkpoint_after_selection(callbacks: list) -> list:
    """``callbacks`` with every ``LastCheckpoint`` moved to the end (stable): it saves after the
    ModelCheckpoint has scored the epoch."""
    return sorted(callbacks, key=lambda cb: isinstance(cb, LastCheckpoint))
