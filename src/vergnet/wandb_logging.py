"""wandb the way its users expect: WANDB_MODE, resumed runs, best-value summaries, evaluations.

- ``WandbLogger`` (conf/logger/wandb.yaml) is Lightning's logger with three changes:

  * **mode**: ``logger.wandb.mode`` (default ``${oc.env:WANDB_MODE,offline}``): "online",
    "offline" or "disabled" ("dryrun" / "run" are wandb's old names for offline / online). It is
    passed to ``wandb.init(mode=...)``; Lightning's ``offline`` flag is never set, because
    Lightning implements it by overwriting ``os.environ["WANDB_MODE"]`` for the whole process.
    The older switch ``logger.wandb.offline=true|false`` still works and wins over ``mode``.
  * **resume**: the run id is stored in ``<run dir>/wandb_run_id.txt``. A run started with
    ``ckpt_path=<old run>/checkpoints/last.ckpt`` (``logger.wandb.resume_from``) reads
    ``<old run>/wandb_run_id.txt`` and continues that wandb run (``resume="allow"``), also when
    Hydra gives the resumed job a new run directory (which then stores the same id).
  * **summaries**: ``define_metric(name, summary="max" | "min")`` for ``logger.wandb.summaries``
    (``val/grasp_acc``: max, the losses: min), so the runs table shows the best epoch's value.

- ``log_evaluation(logger, result, rows, panels, split)``: what an evaluation (metrics.json,
  per_image.csv, panels) looks like in wandb: scalars under ``eval/<split>/``, the per-image
  table (with panel pictures where given), the IoU x angle grid as a table and a heatmap, and the
  best / worst / Fig. 4 pictures.

Offline runs are uploaded later with ``wandb sync <run dir>/wandb/offline-run-*`` (a resumed
run's directories carry the same id, so they land in one online run).
"""

from __future__ import annotations

import logging
import math
import os
import random
import re
import string
from pathlib import Path

from lightning.pytorch.loggers import WandbLogger as _LightningWandbLogger
from lightning.pytorch.loggers.logger import rank_zero_experiment
from lightning.pytorch.utilities import rank_zero_only

from vergnet.io import atomic_write_text
from vergnet.results import PER_IMAGE_FIELDS, EvaluationResult

log = logging.getLogger(__name__)

MODES = ("online", "offline", "disabled")
MODE_ALIASES = {"dryrun": "offline", "run": "online"}  # wandb's older names
RUN_ID_FILE = "wandb_run_id.txt"
SUMMARIES = ("min", "max", "mean", "best", "last", "none")  # wandb's define_metric options
DEFAULT_SUMMARIES = {"val/grasp_acc": "max", "val/loss": "min", "train/loss_epoch": "min"}
STEP_METRIC = "trainer/global_step"  # Lightning's x-axis
PANEL_KEYS = ("best", "worst", "iterations", "per_image")
_LIGHTNING_CKPT_ALIASES = ("last", "best", "hpc", "registry")  # ckpt_path names, not files
_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,128}$")


# --------------------------------------------------------------------------------------------
# Mode


def resolve_mode(mode: str | None = None, offline: bool | None = None) -> str:
    """The wandb mode of a run: "online", "offline" or "disabled".

    ``offline`` (the older bool switch) wins when it is set; else ``mode``; else the
    ``WANDB_MODE`` environment variable; else "offline". An empty string counts as unset.
    """
    if os.environ.get("WANDB_OFFLINE_DEFAULT") is not None:
        raise ValueError(
            "WANDB_OFFLINE_DEFAULT is no longer read: set WANDB_MODE=online|offline|disabled "
            "(or logger.wandb.mode=...)"
        )
    if offline is not None:
        if not isinstance(offline, bool):
            raise ValueError(
                f"logger.wandb.offline must be true, false or null, got {offline!r} "
                "(or use logger.wandb.mode=online|offline|disabled)"
            )
        return "offline" if offline else "online"
    if mode is None or mode == "":
        mode = os.environ.get("WANDB_MODE") or "offline"
    name = MODE_ALIASES.get(str(mode).strip().lower(), str(mode).strip().lower())
    if name not in MODES:
        raise ValueError(
            f"logger.wandb.mode (default: the WANDB_MODE environment variable) must be one of "
            f"{list(MODES)}, got {mode!r}"
        )
    return name


# --------------------------------------------------------------------------------------------
# Run ids: stored in the run directory, read back when a checkpoint is resumed


def new_run_id() -> str:
    """A fresh wandb-style run id: 8 lowercase letters and digits."""
    alphabet = string.ascii_lowercase + string.digits
    return "".join(random.SystemRandom().choice(alphabet) for _ in range(8))


def read_run_id(run_dir: str | Path) -> str | None:
    """The id in ``<run_dir>/wandb_run_id.txt``, or None when the file does not exist."""
    path = Path(run_dir) / RUN_ID_FILE
    if not path.is_file():
        return None
    run_id = path.read_text().strip()
    if not _RUN_ID.match(run_id):
        raise ValueError(f"{path}: not a wandb run id (letters, digits, _ and -): {run_id!r}")
    return run_id


def checkpoint_run_dir(ckpt_path: str | Path, output_dir: str | Path) -> Path:
    """The run directory a checkpoint belongs to: ``<run>/checkpoints/x.ckpt`` -> ``<run>``.

    Lightning's names ("last", "best", ...) mean this run's own checkpoints: ``output_dir``.
    """
    if str(ckpt_path) in _LIGHTNING_CKPT_ALIASES:
        return Path(output_dir)
    return Path(ckpt_path).resolve().parent.parent


def run_id_for(
    output_dir: str | Path, ckpt_path: str | Path | None = None, run_id: str | None = None
) -> str:
    """The wandb run id for a job writing into ``output_dir``; stored in its ``wandb_run_id.txt``.

    In order: ``run_id`` when given (``logger.wandb.id``); ``WANDB_RUN_ID`` (set by ``wandb
    agent`` for sweep runs); the id stored next to ``ckpt_path``'s run
    (``<ckpt>/../../wandb_run_id.txt``) when resuming; else a new id. A resume whose run has no
    stored id (an older run) starts a new wandb run, with a warning. The file is written on the
    global-zero process only.
    """
    chosen = run_id or os.environ.get("WANDB_RUN_ID") or None
    if chosen is None and ckpt_path:
        source = checkpoint_run_dir(ckpt_path, output_dir)
        chosen = read_run_id(source)
        if chosen is None:
            log.warning(
                f"resuming {ckpt_path}: no {source / RUN_ID_FILE}, so this starts a new wandb run"
            )
        else:
            log.info(f"resuming wandb run {chosen} (from {source / RUN_ID_FILE})")
    chosen = chosen or new_run_id()
    if not _RUN_ID.match(str(chosen)):
        raise ValueError(f"logger.wandb.id / WANDB_RUN_ID: not a wandb run id: {chosen!r}")
    _write_run_id(Path(output_dir), str(chosen))
    return str(chosen)


@rank_zero_only
def _write_run_id(output_dir: Path, run_id: str) -> None:
    atomic_write_text(output_dir / RUN_ID_FILE, run_id + "\n")


# --------------------------------------------------------------------------------------------
# The logger


class WandbLogger(_LightningWandbLogger):
    """Lightning's ``WandbLogger`` with ``mode``, stored run ids and summaries (module docstring).

    Args (besides Lightning's, e.g. project, name, group, tags, job_type):
        save_dir: the run directory (``wandb/`` and ``wandb_run_id.txt`` go there).
        mode: "online" | "offline" | "disabled"; None reads ``WANDB_MODE`` (default offline).
        offline: the older switch; true / false force offline / online (wins over ``mode``).
        resume_from: the checkpoint training resumes from (``ckpt_path``), or None.
        summaries: {metric: "max" | "min" | ...} for ``define_metric``; None: the defaults.
        id / version: a fixed run id (else stored / new, see ``run_id_for``).
    """

    def __init__(
        self,
        save_dir: str = ".",
        mode: str | None = None,
        offline: bool | None = None,
        resume_from: str | None = None,
        summaries: dict | None = None,
        id: str | None = None,
        version: str | None = None,
        log_model: bool | str = False,
        **kwargs,
    ):
        self.mode = resolve_mode(mode, offline)
        if log_model and self.mode != "online":
            raise ValueError(
                f"logger.wandb.log_model={log_model!r} uploads checkpoints and needs mode "
                f"online, but the mode is {self.mode!r} (WANDB_MODE / logger.wandb.mode)"
            )
        self.summaries = dict(DEFAULT_SUMMARIES if summaries is None else summaries)
        for name, summary in self.summaries.items():
            if summary not in SUMMARIES:
                raise ValueError(
                    f"logger.wandb.summaries.{name} must be one of {list(SUMMARIES)}, "
                    f"got {summary!r}"
                )
        run_id = run_id_for(save_dir, resume_from, run_id=version or id)
        kwargs.setdefault("resume", "allow")
        super().__init__(
            save_dir=save_dir,
            offline=False,
            id=run_id,
            log_model=log_model,
            mode=self.mode,
            **kwargs,
        )
        if self._wandb_init.get("anonymous") is None:  # wandb >= 0.19 warns about the unused key
            self._wandb_init.pop("anonymous", None)

    @property
    @rank_zero_experiment
    def experiment(self):
        fresh = self._experiment is None
        run = super().experiment
        if fresh and hasattr(run, "define_metric"):
            for name, summary in self.summaries.items():
                run.define_metric(name, step_metric=STEP_METRIC, step_sync=True, summary=summary)
        return run


# --------------------------------------------------------------------------------------------
# Evaluations


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _per_image_table(rows: list[dict], per_image_panels: dict):
    import wandb

    columns = [*PER_IMAGE_FIELDS, "panel"]
    data = []
    for i, row in enumerate(rows):
        missing = [k for k in PER_IMAGE_FIELDS if k not in row]
        if missing:
            raise ValueError(f"log_evaluation: per-image row {i} has no {missing}")
        panel = per_image_panels.get(row["id"])
        image = None if panel is None else wandb.Image(panel, caption=str(row["id"]))
        data.append([_finite_or_none(row[k]) for k in PER_IMAGE_FIELDS] + [image])
    return wandb.Table(columns=columns, data=data)


def _grid_payload(grid: dict, prefix: str, split: str) -> dict:
    import wandb

    from vergnet.panels import grid_heatmap

    ious, angles, acc = grid["iou_thresholds"], grid["angle_thresholds"], grid["accuracy"]
    columns = ["iou_threshold", *[f"angle<{a:g}" for a in angles]]
    data = [[iou, *[float(v) for v in row]] for iou, row in zip(ious, acc)]
    heatmap = grid_heatmap(acc, ious, angles, title=f"{split}: accuracy by IoU x angle threshold")
    return {
        f"{prefix}/grid_table": wandb.Table(columns=columns, data=data),
        f"{prefix}/grid_heatmap": wandb.Image(heatmap),
    }


@rank_zero_only
def log_evaluation(
    logger: _LightningWandbLogger,
    result: EvaluationResult,
    rows: list[dict],
    panels: dict,
    split: str,
) -> list[str]:
    """Log one evaluation to the logger's wandb run; returns the history keys it logged.

    logger: a Lightning ``WandbLogger`` (this module's or Lightning's). result: what metrics.json
    holds. rows: the per-image dicts (keys ``vergnet.results.PER_IMAGE_FIELDS``). panels: any of
    "best", "worst" (best.png / worst.png), "iterations" (the Fig. 4 strip): uint8 RGB
    ``(H, W, 3)`` arrays or None; and "per_image": {image id: uint8 RGB panel} shown in the
    per-image table's "panel" column. split: the evaluated split's name.

    Logged under ``eval/<split>/``: grasp_accuracy, accuracy_ci95_low / _high, num_images,
    num_successes, inference_ms_per_image (also in the run summary); per_image (table);
    grid_table and grid_heatmap; panels/best, panels/worst, panels/iterations (images). The
    evaluation's conditions (model, checkpoint, the wandb run id stored next to it, its
    selection, crop, low light, decoding) go to the run config under ``eval/<split>``.
    """
    import wandb

    if not isinstance(logger, _LightningWandbLogger):
        raise TypeError(f"log_evaluation needs a WandbLogger, got {type(logger).__name__}")
    unknown = sorted(set(panels or {}) - set(PANEL_KEYS))
    if unknown:
        raise ValueError(f"log_evaluation: unknown panels {unknown}; expected {list(PANEL_KEYS)}")
    panels = dict(panels or {})
    prefix = f"eval/{split}"
    low, high = result.accuracy_ci95
    scalars = {
        f"{prefix}/grasp_accuracy": float(result.grasp_accuracy),
        f"{prefix}/accuracy_ci95_low": float(low),
        f"{prefix}/accuracy_ci95_high": float(high),
        f"{prefix}/num_images": int(result.num_images),
        f"{prefix}/num_successes": int(result.num_successes),
        f"{prefix}/inference_ms_per_image": float(result.inference_ms_per_image),
    }
    scalars = {k: v for k, v in scalars.items() if _finite_or_none(v) is not None}
    payload = dict(scalars)
    payload[f"{prefix}/per_image"] = _per_image_table(rows, panels.get("per_image") or {})
    if result.grid.get("accuracy"):
        payload.update(_grid_payload(result.grid, prefix, split))
    for name in ("best", "worst", "iterations"):
        if panels.get(name) is not None:
            payload[f"{prefix}/panels/{name}"] = wandb.Image(
                panels[name], caption=f"{split} {name}"
            )
    source = checkpoint_run_dir(result.checkpoint, ".") if result.checkpoint else None
    run = logger.experiment
    run.log(payload)
    run.summary.update(scalars)
    run.config.update(
        {
            prefix: {
                "model": result.model,
                "checkpoint": result.checkpoint,
                "checkpoint_wandb_run": read_run_id(source) if source else None,
                "checkpoint_selection": result.checkpoint_selection,
                "crop_mode": result.crop_mode,
                "lowlight": result.lowlight,
                "decode": result.decode,
                "iou_threshold": result.iou_threshold,
                "angle_threshold": result.angle_threshold,
            }
        },
        allow_val_change=True,
    )
    return sorted(payload)
