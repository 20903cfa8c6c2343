"""The LightningModule: any grasp network, its losses, the optimiser, and the grasp metric.

Training minimises ``L_total = λ L_grasp + μ L_enhance`` (Eq. 16). The enhancement term exists only
when the network has the enhancement branch (B_FE) AND ``enhancement.enabled`` is true: that switch
is the paper's Table III ablation. What the network outputs, its grasp loss and its decoding belong
to its head (``vergnet.heads``). Validation and test decode the outputs into ranked grasps and
score them with the rectangle metric (``GraspAccuracy`` plus the whole threshold grid); the test
step also returns the per-image grasps for ``vergnet.evaluation.EvaluationWriter``.

Training stops at the first non-finite loss with an error naming the step, the term and the
learning rate (``TrainingDiverged``). The global torch RNG (dropout, the regression head's choice
of rectangle) is re-seeded from (seed, epoch) at every epoch start, so a run resumed from an
epoch-end checkpoint continues exactly as the uninterrupted run would.

The module stores its whole configuration with ``save_hyperparameters`` (plain dicts); a
checkpoint rebuilds its network from that alone (``vergnet.checkpoint``), no Hydra config needed.
"""

from __future__ import annotations

import copy
import hashlib
import math
from pathlib import Path

import lightning as L
import torch
from torch import Tensor

from vergnet.checkpoint import (
    CheckpointError,
    build_network,
    network_state,
    read_checkpoint,
    state_mismatch,
)
from vergnet.grasp_maps import DecodeConfig
from vergnet.heads import decode_with, has_enhancement, head_of
from vergnet.losses import enhancement_loss, total_loss
from vergnet.losses.config import EnhancementConfig, LossConfig
from vergnet.metrics import GraspAccuracy, GraspAccuracyGrid
from vergnet.metrics.config import MetricConfig
from vergnet.models import count_parameters


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite: training cannot go on meaningfully."""


def _plain(cfg) -> dict:
    """A plain dict from a dict or DictConfig (so hyper-parameters pickle without OmegaConf)."""
    if cfg is None:
        return {}
    try:
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return copy.deepcopy(dict(cfg))


def epoch_seed(seed: int, epoch: int) -> int:
    """A seed for epoch ``epoch`` of a run seeded ``seed`` (stable across processes)."""
    digest = hashlib.sha256(f"train:{int(seed)}:{int(epoch)}".encode()).digest()
    return int.from_bytes(digest[:8], "big") & (2**63 - 1)


def _partial(cfg: dict, what: str):
    """``{"_target_": ..., "_partial_": true, **kwargs}`` -> a callable taking the rest."""
    from hydra.utils import instantiate

    if "_target_" not in cfg:
        raise ValueError(f"{what} needs a _target_ (e.g. torch.optim.Adam), got {cfg}")
    return instantiate({**cfg, "_partial_": True})


class GraspModule(L.LightningModule):
    """Train / validate / test one grasp network.

    Args:
        net: config of the torch module, with ``_target_`` (``conf/model/<name>.yaml``'s ``net``).
        model_name: a short name for tables and tags.
        enhancement: ``enabled`` (B_FE on/off) and L_enhance's weights: ``exposure_weight`` (α),
            ``color_weight`` (β), ``smoothness_weight`` (γ of Eq. 15) and ``exposure_level``
            (E of Eq. 12: a number, or "clean_mean" for each image's own clean mean grey level).
        loss: ``kind`` of the grasp loss (smooth_l1 | mse), its ``reduction`` over pixels
            (mean | sum, the literal Eq. 9), ``lam`` (λ) and ``mu`` (μ).
        optimizer: a partial config (``_target_: torch.optim.Adam``, ``lr``, ...).
        scheduler: a partial config of a torch LR scheduler stepped every optimiser step (its
            ``T_max``, when it has one and it is null, becomes the number of training steps), or
            None for a constant learning rate.
        decode: ``DecodeConfig`` fields (peak picking, opening scale, jaw rule).
        metric: ``iou_threshold``, ``angle_threshold`` (degrees), ``top_k`` and the grid's
            ``iou_thresholds`` / ``angle_thresholds``.
        seed: the run's seed; each epoch re-seeds torch's global RNG from (seed, epoch).
    """

    def __init__(
        self,
        net: dict,
        model_name: str = "model",
        enhancement: dict | None = None,
        loss: dict | None = None,
        optimizer: dict | None = None,
        scheduler: dict | None = None,
        decode: dict | None = None,
        metric: dict | None = None,
        seed: int = 0,
    ):
        super().__init__()
        enh = EnhancementConfig.from_mapping(_plain(enhancement))
        loss_cfg = LossConfig.from_mapping(_plain(loss))
        metric_cfg = MetricConfig.from_mapping(_plain(metric))
        optimizer = _plain(optimizer) or {"_target_": "torch.optim.Adam", "lr": 1e-3}
        scheduler = _plain(scheduler) if scheduler else None
        self.save_hyperparameters(
            {
                "net": _plain(net),
                "model_name": model_name,
                "enhancement": enh.to_dict(),
                "loss": loss_cfg.to_dict(),
                "optimizer": optimizer,
                "scheduler": scheduler,
                "decode": _plain(decode),
                "metric": metric_cfg.to_dict(),
                "seed": int(seed),
            }
        )
        self.net = build_network(self.hparams.net)
        self.head = head_of(self.net)
        self.use_enhancement = enh.enabled and has_enhancement(self.net)
        self.exposure_level = enh.exposure_level
        # enhancement_loss names the weights after the paper's symbols α, β, γ.
        self.enh_weights = {
            "alpha": enh.exposure_weight,
            "beta": enh.color_weight,
            "gamma": enh.smoothness_weight,
        }
        self.loss_cfg = loss_cfg
        m = metric_cfg
        self.decode_cfg = decode_with(DecodeConfig(**self.hparams.decode), m.top_k)
        acc = {"iou_threshold": m.iou_threshold, "angle_threshold": m.angle_threshold}
        acc["top_k"] = m.top_k
        grid = {
            "iou_thresholds": tuple(m.iou_thresholds),
            "angle_thresholds": tuple(m.angle_thresholds),
            "top_k": m.top_k,
        }
        for stage in ("val", "test"):
            setattr(self, f"{stage}_acc", GraspAccuracy(**acc))
            setattr(self, f"{stage}_grid", GraspAccuracyGrid(**grid))

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, decode: dict | None = None, metric: dict | None = None
    ) -> GraspModule:
        """The module of a checkpoint, weights loaded strictly; ``decode`` / ``metric`` replace
        the stored settings (evaluation overrides) instead of mutating them afterwards."""
        raw = read_checkpoint(path)
        hp = dict(raw["hyper_parameters"])
        if decode is not None:
            hp["decode"] = decode
        if metric is not None:
            hp["metric"] = metric
        known = {"net", "model_name", "enhancement", "loss", "optimizer", "scheduler"}
        known |= {"decode", "metric", "seed"}
        try:
            module = cls(**{k: v for k, v in hp.items() if k in known})
        except (TypeError, ValueError) as err:
            raise CheckpointError(path, f"its settings cannot build the module: {err}") from None
        state = network_state(raw["state_dict"])
        problem = state_mismatch(module.net, state)
        if problem:
            raise CheckpointError(path, f"its weights do not fit its own network: {problem}")
        module.net.load_state_dict(state, strict=True)
        return module

    # --- forward and decoding ----------------------------------------------------------------

    def forward(self, x: Tensor, rgb_dark: Tensor | None = None) -> dict[str, Tensor]:
        """Network outputs; the enhancement head runs only when ``rgb_dark`` is given."""
        return self.net(x, rgb_dark=rgb_dark)

    def decode(self, outputs: dict[str, Tensor], size: tuple[int, int]):
        """Outputs -> (list of Tensor[K_i, 5] ranked grasps in input pixels, list of scores)."""
        return self.head.decode(outputs, size, self.decode_cfg)

    @property
    def num_parameters(self) -> int:
        return count_parameters(self.net)

    # --- losses ------------------------------------------------------------------------------

    def _exposure_level(self, batch: dict) -> float | Tensor:
        if self.exposure_level == "clean_mean":
            return batch["rgb"].mean(dim=(1, 2, 3))  # [B]: each clean crop's mean grey level
        return float(self.exposure_level)

    def _losses(self, batch: dict, outputs: dict[str, Tensor]) -> dict[str, Tensor]:
        g = self.head.grasp_loss(
            outputs,
            batch,
            self.decode_cfg.opening_scale,
            kind=self.loss_cfg.kind,
            reduction=self.loss_cfg.reduction,
            training=self.training,
        )
        terms = {f"grasp_{k}": v for k, v in g.items() if k != "total" and len(g) > 1}
        terms["grasp"] = g["total"]
        enh_total = None
        if self.use_enhancement:
            e = enhancement_loss(
                outputs["enhanced"],
                batch["rgb_dark"],
                outputs["curves"],
                exposure_level=self._exposure_level(batch),
                **self.enh_weights,
            )
            terms.update({f"enh_{k}": v for k, v in e.items() if k != "total"})
            terms["enhance"] = enh_total = e["total"]
        lam, mu = self.loss_cfg.lam, self.loss_cfg.mu
        terms["loss"] = total_loss(g["total"], enh_total, lam=lam, mu=mu)
        return terms

    def _check_finite(self, terms: dict[str, Tensor], stage: str) -> None:
        if bool(torch.isfinite(terms["loss"])):
            return
        bad = [k for k, v in terms.items() if k != "loss" and not bool(torch.isfinite(v))]
        lr = float("nan")
        if self._trainer is not None and self.trainer.optimizers:
            lr = self.trainer.optimizers[0].param_groups[0]["lr"]
        raise TrainingDiverged(
            f"{stage} loss is {float(terms['loss'])} at epoch {self.current_epoch}, step "
            f"{self.global_step}: non-finite term(s) {bad or ['loss']} (learning rate {lr:.3g}). "
            "The learning rate is probably too high (optimizer.lr) or the data holds non-finite "
            "values; no checkpoint of the diverged weights is kept."
        )

    # --- steps ---------------------------------------------------------------------------------

    def _shared_step(self, batch: dict, stage: str):
        with_enh = self.use_enhancement
        outputs = self(batch["x"], rgb_dark=batch["rgb_dark"] if with_enh else None)
        terms = self._losses(batch, outputs)
        self._check_finite(terms, stage)
        bs = batch["x"].shape[0]
        on_step = stage == "train"
        self.log_dict(
            {f"{stage}/{k}": v.detach() for k, v in terms.items() if k != "loss"},
            on_step=on_step,
            on_epoch=True,
            batch_size=bs,
            prog_bar=False,
            sync_dist=stage != "train",
        )
        self.log(
            f"{stage}/loss",
            terms["loss"].detach(),
            prog_bar=True,
            batch_size=bs,
            on_step=on_step,
            on_epoch=True,
            sync_dist=stage != "train",
        )
        if stage == "train":
            return terms["loss"]
        preds, scores = self.decode(outputs, tuple(batch["x"].shape[-2:]))
        getattr(self, f"{stage}_acc").update(preds, batch["grasps"])
        getattr(self, f"{stage}_grid").update(preds, batch["grasps"])
        self.log(
            f"{stage}/grasp_acc",
            getattr(self, f"{stage}_acc"),
            prog_bar=True,
            on_step=False,
            on_epoch=True,
            batch_size=bs,
        )
        return {"preds": preds, "scores": scores, "outputs": outputs}

    def training_step(self, batch: dict, batch_idx: int) -> Tensor:
        return self._shared_step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._shared_step(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> dict:
        """Also returns {"preds", "scores", "outputs"} for the evaluation writer."""
        return self._shared_step(batch, "test")

    def _log_grid(self, stage: str) -> None:
        grid = getattr(self, f"{stage}_grid")
        values = grid.compute_dict(prefix=f"{stage}/grid/")
        self.log_dict(values, sync_dist=False)
        grid.reset()

    def on_validation_epoch_end(self) -> None:
        self._log_grid("val")

    def on_test_epoch_end(self) -> None:
        self._log_grid("test")

    def on_train_epoch_start(self) -> None:
        # Dropout and the regression head's random rectangle draw from torch's global RNG: make
        # that a function of (seed, epoch), so a resumed run replays exactly what it would have.
        torch.manual_seed(epoch_seed(self.hparams.seed, self.current_epoch))

    def predict_step(self, batch: dict, batch_idx: int):
        outputs = self(batch["x"])
        grasps, scores = self.decode(outputs, tuple(batch["x"].shape[-2:]))
        return {"id": batch["id"], "grasps": grasps, "scores": scores}

    # --- optimisation --------------------------------------------------------------------------

    def configure_optimizers(self):
        optimizer = _partial(self.hparams.optimizer, "optimizer")(self.parameters())
        cfg = self.hparams.scheduler
        if not cfg:
            return optimizer
        make = _partial(cfg, "scheduler")
        kwargs = {}
        if "T_max" in cfg and cfg["T_max"] is None:
            kwargs["T_max"] = max(1, int(self.trainer.estimated_stepping_batches))
        if not math.isfinite(float(self.trainer.estimated_stepping_batches)):
            raise ValueError("scheduler: the number of training steps is unknown (max_epochs=-1?)")
        scheduler = make(optimizer, **kwargs)
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "interval": "step"},
        }
