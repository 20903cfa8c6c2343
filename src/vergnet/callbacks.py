"""Lightning callbacks for what people look at: prediction panels and the threshold grid.

``GraspPanelLogger`` renders, every N epochs, the paper's Fig. 7/8 panel (darkened input with
predicted vs ground-truth grasps, the enhanced image, the Q / angle / opening maps) for a FIXED set
of validation samples, so panels from successive epochs and runs are comparable. It sends them to
wandb when a ``WandbLogger`` is present and always writes a PNG under ``<output>/panels/``.

``GridTableLogger`` logs the validation / test IoU x angle accuracy grid as a wandb table.
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_only

from vergnet.data.dataset import collate_grasp_batch
from vergnet.heads import has_enhancement
from vergnet.viz import image_grid, output_panel, save_png


def _wandb_loggers(trainer: L.Trainer) -> list[WandbLogger]:
    return [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]


class GraspPanelLogger(L.Callback):
    """Every ``every_n_epochs`` validation epochs, log panels of ``num_samples`` fixed samples."""

    def __init__(self, every_n_epochs: int = 5, num_samples: int = 4, dirname: str = "panels"):
        self.every_n_epochs = max(1, int(every_n_epochs))
        self.num_samples = int(num_samples)
        self.dirname = dirname

    @rank_zero_only
    def on_validation_epoch_end(self, trainer: L.Trainer, module) -> None:
        if trainer.sanity_checking or self.num_samples <= 0:
            return
        epoch = trainer.current_epoch
        last = epoch + 1 >= (trainer.max_epochs or 0)
        if (epoch + 1) % self.every_n_epochs and not last:
            return
        datamodule = trainer.datamodule
        dataset = datamodule.dataset("val")
        n = min(self.num_samples, len(dataset))
        if n == 0 or not module.head.has_maps:
            return
        batch = collate_grasp_batch([dataset[i] for i in range(n)])  # fixed: the first n
        image = self.render(module, batch)
        out = Path(trainer.default_root_dir) / self.dirname / f"epoch_{epoch:03d}.png"
        save_png(out, image)
        for logger in _wandb_loggers(trainer):
            logger.log_image(key="val/panels", images=[image], caption=[f"epoch {epoch}"])

    @staticmethod
    @torch.no_grad()
    def render(module, batch: dict):
        """Panels (uint8 RGB, one row per sample) for a collated batch."""
        was_training = module.training
        module.eval()
        x = batch["x"].to(module.device)
        rgb_dark = batch["rgb_dark"].to(module.device)
        outputs = module(x, rgb_dark=rgb_dark if has_enhancement(module.net) else None)
        preds, _ = module.decode(outputs, tuple(x.shape[-2:]))
        module.train(was_training)
        scale = module.decode_cfg.opening_scale
        rows = [
            output_panel(
                batch["rgb_dark"][i],
                outputs,
                i,
                preds[i].cpu(),
                batch["grasps"][i],
                scale,
                title=str(batch["id"][i]),
            )
            for i in range(x.shape[0])
        ]
        return image_grid(rows, ncols=1)


class GridTableLogger(L.Callback):
    """Log the IoU x angle accuracy grid (paper Fig. 10/11) as a wandb table after val and test."""

    def _log(self, trainer: L.Trainer, module, stage: str) -> None:
        # Lightning calls callbacks before the module's own epoch-end hook, which resets the grid.
        loggers = _wandb_loggers(trainer)
        grid = getattr(module, f"{stage}_grid", None)
        if not loggers or grid is None or int(grid.total) == 0:
            return
        ious, angles, matrix = grid.iou_thresholds, grid.angle_thresholds, grid.compute().tolist()
        columns = ["iou_threshold", *[f"angle<{a:g}" for a in angles]]
        data = [[iou, *[float(v) for v in row]] for iou, row in zip(ious, matrix)]
        for logger in loggers:
            logger.log_table(key=f"{stage}/grid_table", columns=columns, data=data)

    @rank_zero_only
    def on_validation_epoch_end(self, trainer, module) -> None:
        if not trainer.sanity_checking:
            self._log(trainer, module, "val")

    @rank_zero_only
    def on_test_epoch_end(self, trainer, module) -> None:
        self._log(trainer, module, "test")
