"""Grasp success rate as torchmetrics ``Metric`` classes: thin wrappers over ``functional``.

States are SUMS (successes and images), reduced with ``dist_reduce_fx="sum"``, so a DDP sync is
exact: the synced rate equals the single-process rate over the union of the data, bit for bit.

``update(preds, targets)`` takes one list entry per image: ``preds[i]`` is ``Tensor[K_i, 5]`` ranked
best first (``K_i = 0`` is allowed and counts as a failure), ``targets[i]`` is ``Tensor[M_i, 5]``;
rows are ``(x, y, angle, opening, jaw)`` in pixels / radians. Thresholds are IoU (strictly above)
and degrees (strictly below), as in the paper's tables.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor
from torchmetrics import Metric

from vergnet.metrics.config import (
    ANGLE_THRESHOLD,
    GRID_ANGLE_THRESHOLDS,
    GRID_IOU_THRESHOLDS,
    IOU_THRESHOLD,
)
from vergnet.metrics.functional import (
    _check_top_k,
    _grasp_accuracy_compute,
    _grasp_accuracy_update,
    _thresholds,
)


class GraspAccuracyGrid(Metric):
    """Success rate on a grid of thresholds in one pass: ``compute()`` -> ``Tensor[I, A]``.

    Entry ``[i, a]`` uses ``iou_thresholds[i]`` and ``angle_thresholds[a]`` (degrees). The IoUs and
    angle differences are computed once per batch; the grid costs nothing extra.
    ``compute_dict(prefix)`` flattens it to floats keyed ``f"{prefix}iou{iou:g}_ang{angle:g}"``,
    e.g. ``"iou0.25_ang30"``, ``"iou0.3_ang25"`` (``:g``: shortest exact form, no trailing zeros).
    With no image seen, ``compute()`` is all zeros (torchmetrics also warns).
    """

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    def __init__(
        self,
        iou_thresholds: Sequence[float] = GRID_IOU_THRESHOLDS,
        angle_thresholds: Sequence[float] = GRID_ANGLE_THRESHOLDS,
        top_k: int = 1,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        # Validated once here so that a bad config fails at construction, not at the first batch.
        self.iou_thresholds = tuple(_thresholds(iou_thresholds, "iou_thresholds", 0, 1).tolist())
        self.angle_thresholds = tuple(
            _thresholds(angle_thresholds, "angle_thresholds", 0, 180).tolist()
        )
        self.top_k = _check_top_k(top_k)
        shape = (len(self.iou_thresholds), len(self.angle_thresholds))
        self.add_state("correct", default=torch.zeros(shape), dist_reduce_fx="sum")
        self.add_state("total", default=torch.tensor(0.0), dist_reduce_fx="sum")

    def update(self, preds: Sequence[Tensor], targets: Sequence[Tensor]) -> None:
        """Add one batch: lists of ``Tensor[K_i, 5]`` (ranked) and ``Tensor[M_i, 5]``, one per image."""
        correct, total = _grasp_accuracy_update(
            preds, targets, self.iou_thresholds, self.angle_thresholds, self.top_k
        )
        self.correct += correct.to(self.correct)
        self.total += total.to(self.total)

    def compute(self) -> Tensor:
        """Success fraction per threshold pair, ``Tensor[I, A]`` in [0, 1]."""
        return _grasp_accuracy_compute(self.correct, self.total)

    def compute_dict(self, prefix: str = "") -> dict[str, float]:
        """``{f"{prefix}iou{iou:g}_ang{angle:g}": rate}`` for every grid entry, as python floats."""
        rates = self.compute().tolist()
        return {
            f"{prefix}iou{iou:g}_ang{ang:g}": rates[i][a]
            for i, iou in enumerate(self.iou_thresholds)
            for a, ang in enumerate(self.angle_thresholds)
        }


class GraspAccuracy(Metric):
    """Fraction of images whose top-``top_k`` predictions match a ground-truth rectangle.

    Defaults are the paper's: IoU > 0.25 and angle difference < 30 degrees, top-1.
    ``compute()`` returns a scalar tensor; with no image seen it returns 0.0 rather than NaN
    (torchmetrics also warns that ``compute`` ran before ``update``).
    """

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    def __init__(
        self,
        iou_threshold: float = IOU_THRESHOLD,
        angle_threshold: float = ANGLE_THRESHOLD,
        top_k: int = 1,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.iou_threshold = float(_thresholds([iou_threshold], "iou_threshold", 0, 1))
        self.angle_threshold = float(_thresholds([angle_threshold], "angle_threshold", 0, 180))
        self.top_k = _check_top_k(top_k)
        self.add_state("correct", default=torch.tensor(0.0), dist_reduce_fx="sum")
        self.add_state("total", default=torch.tensor(0.0), dist_reduce_fx="sum")

    def update(self, preds: Sequence[Tensor], targets: Sequence[Tensor]) -> None:
        """Add one batch: lists of ``Tensor[K_i, 5]`` (ranked) and ``Tensor[M_i, 5]``, one per image."""
        correct, total = _grasp_accuracy_update(
            preds, targets, [self.iou_threshold], [self.angle_threshold], self.top_k
        )
        self.correct += correct[0, 0].to(self.correct)
        self.total += total.to(self.total)

    def compute(self) -> Tensor:
        """Success fraction, scalar tensor in [0, 1]."""
        return _grasp_accuracy_compute(self.correct, self.total)
