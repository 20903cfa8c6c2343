"""Lightning callbacks for what people look at: prediction panels, Fig. 4, the threshold grid.

``GraspPanelLogger`` renders, every N epochs, the paper's Fig. 7/8 panel (the dark input and the
enhanced image with ground-truth and predicted grasps, the Q / angle / opening maps with colour
bars) for a FIXED set of validation samples, so panels from successive epochs and runs are
comparable; for a model with an enhancement branch also the paper's Fig. 4 (the image after each
curve iteration) for the first of them. It sends them to wandb (``val/panels``,
``val/enhancement_steps``) when a ``WandbLogger`` is present and always writes PNGs under
``<output>/panels/`` (``epoch_NNN.png``, ``epoch_NNN_steps.png``).

``GridTableLogger`` logs the validation / test IoU x angle accuracy grid to wandb as a table
(``<stage>/grid_table``) and as a heatmap picture (``<stage>/grid_heatmap``).
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_only

from vergnet.data.dataset import collate_grasp_batch
from vergnet.heads import has_enhancement
from vergnet.panels import grid_heatmap, output_panel, output_strip
from vergnet.viz import image_grid, save_png


def _wandb_loggers(trainer: L.Trainer) -> list[WandbLogger]:
    return [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]


class GraspPanelLogger(L.Callback):
    """Every ``every_n_epochs`` validation epochs (and the last), panels of ``num_samples`` fixed
    validation samples (the first ones), ``tile`` px per tile; and the Fig. 4 strip when the model
    has an enhancement branch and ``iterations`` is true."""

    def __init__(
        self,
        every_n_epochs: int = 5,
        num_samples: int = 4,
        dirname: str = "panels",
        tile: int = 256,
        iterations: bool = True,
    ):
        self.every_n_epochs = max(1, int(every_n_epochs))
        self.num_samples = int(num_samples)
        self.dirname = dirname
        self.tile = int(tile)
        self.iterations = bool(iterations)

    @rank_zero_only
    def on_validation_epoch_end(self, trainer: L.Trainer, module) -> None:
        if trainer.sanity_checking or self.num_samples <= 0:
            return
        epoch = trainer.current_epoch
        last = epoch + 1 >= (trainer.max_epochs or 0)
        if (epoch + 1) % self.every_n_epochs and not last:
            return
        dataset = trainer.datamodule.dataset("val")
        n = min(self.num_samples, len(dataset))
        if n == 0 or not module.head.has_maps:
            return
        batch = collate_grasp_batch([dataset[i] for i in range(n)])  # fixed: the first n
        panels, strip = self.render(module, batch, self.tile, self.iterations)
        out = Path(trainer.default_root_dir) / self.dirname
        save_png(out / f"epoch_{epoch:03d}.png", panels)
        if strip is not None:
            save_png(out / f"epoch_{epoch:03d}_steps.png", strip)
        for logger in _wandb_loggers(trainer):
            step = trainer.global_step
            logger.log_image(
                key="val/panels", images=[panels], step=step, caption=[f"epoch {epoch}"]
            )
            if strip is not None:
                caption = [f"epoch {epoch}: {batch['id'][0]}"]
                logger.log_image("val/enhancement_steps", [strip], step=step, caption=caption)

    @staticmethod
    @torch.no_grad()
    def render(module, batch: dict, tile: int = 256, iterations: bool = True):
        """(panels uint8 RGB, one row per sample; the Fig. 4 strip of the first sample or None)."""
        was_training = module.training
        module.eval()
        x = batch["x"].to(module.device)
        enhance = has_enhancement(module.net)
        rgb_dark = batch["rgb_dark"].to(module.device)
        outputs = module(x, rgb_dark=rgb_dark if enhance else None)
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
                tile=tile,
            )
            for i in range(x.shape[0])
        ]
        strip = None
        if iterations and "curves" in outputs:
            n = getattr(module.net, "curve_iterations", None)
            strip = output_strip(batch["rgb_dark"][0], outputs, 0, n, title=str(batch["id"][0]))
        return image_grid(rows, ncols=1), strip


class GridTableLogger(L.Callback):
    """Log the IoU x angle accuracy grid (paper Fig. 10/11) to wandb after val and test: a table
    (``<stage>/grid_table``) and a heatmap picture (``<stage>/grid_heatmap``)."""

    def _log(self, trainer: L.Trainer, module, stage: str) -> None:
        # Lightning calls callbacks before the module's own epoch-end hook, which resets the grid.
        loggers = _wandb_loggers(trainer)
        grid = getattr(module, f"{stage}_grid", None)
        if not loggers or grid is None or int(grid.total) == 0:
            return
        ious, angles, matrix = grid.iou_thresholds, grid.angle_thresholds, grid.compute().tolist()
        columns = ["iou_threshold", *[f"angle<{a:g}" for a in angles]]
        data = [[iou, *[float(v) for v in row]] for iou, row in zip(ious, matrix)]
        title = f"{stage} accuracy, epoch {trainer.current_epoch}"
        heatmap = grid_heatmap(matrix, ious, angles, title=title)
        step = trainer.global_step
        for logger in loggers:
            logger.log_table(key=f"{stage}/grid_table", columns=columns, data=data, step=step)
            logger.log_image(key=f"{stage}/grid_heatmap", images=[heatmap], step=step)

    @rank_zero_only
    def on_validation_epoch_end(self, trainer, module) -> None:
        if not trainer.sanity_checking:
            self._log(trainer, module, "val")

    @rank_zero_only
    def on_test_epoch_end(self, trainer, module) -> None:
        self._log(trainer, module, "test")
