"""Grasp detection losses (paper Sec. III-B-1, Eq. 9-10).

Eq. 9 sums the smooth-L1 loss of Eq. 10 over the grasp maps and over the N grasp candidates
(the pixels). Eq. 9 names k in {Phi, W, Q}; the angle map Phi is predicted as the two maps
cos 2theta and sin 2theta, so there are four terms: "quality", "cos", "sin", "opening".

Eq. 10 is torch's smooth-L1 with beta = 1 exactly:
    l1(d) = 0.5 d^2      if |d| < 1
          = |d| - 0.5    otherwise            (both branches give 0.5 at |d| = 1)

Reduction. `reduction="sum"` is the literal Eq. 9: the sum over every pixel of every image in
the batch. `reduction="mean"` (GR-ConvNet's) averages over pixels and batch instead. Training
uses the sum by default (``LossConfig.reduction``, the one home of that default): with the mean,
the enhancement terms (means over regions, Eq. 11-14, weighted up to 1600) outweigh the grasp
term by three orders of magnitude and shape the shared stem; on the CPU ablation B_FE then cost
the grasp path 5.4 points, while with the sum it cost nothing (+0.7, within noise), and the sum
also trained the RGB-D baseline 2.5 points better (README "Results so far"). This function's own
default stays "mean" (GR-ConvNet's); callers pass the config's.
"""

import torch
import torch.nn.functional as F
from torch import Tensor

from vergnet.losses.config import LOSS_KINDS, REDUCTIONS  # noqa: F401  (their one home)

GRASP_MAPS = ("quality", "cos", "sin", "opening")


def _elementwise(pred: Tensor, target: Tensor, kind: str, reduction: str) -> Tensor:
    """One loss term; `kind` and `reduction` are already checked."""
    if kind == "smooth_l1":
        return F.smooth_l1_loss(pred, target, reduction=reduction, beta=1.0)  # Eq. 10
    return F.mse_loss(pred, target, reduction=reduction)  # GG-CNN's choice


def _check_kind_reduction(kind: str, reduction: str) -> None:
    if kind not in LOSS_KINDS:
        raise ValueError(f"kind must be one of {LOSS_KINDS}, got {kind!r}")
    if reduction not in REDUCTIONS:
        raise ValueError(f"reduction must be one of {REDUCTIONS}, got {reduction!r}")


def grasp_loss(
    pred: dict[str, Tensor],
    target: dict[str, Tensor],
    kind: str = "smooth_l1",
    reduction: str = "mean",
) -> dict[str, Tensor]:
    """Pixel-wise grasp loss L_grasp (Eq. 9-10) over the four grasp maps.

    Args:
        pred: model outputs; must hold "quality", "cos", "sin", "opening", each Tensor[B,1,H,W]
            (other keys, e.g. "enhanced" / "curves", are ignored).
        target: the training maps under the same four keys, each of the same shape as in `pred`.
        kind: "smooth_l1" (Eq. 10, beta = 1; the paper) or "mse" (GG-CNN's choice).
        reduction: "mean" over pixels and batch (GR-ConvNet) or "sum" (literal Eq. 9, the
            training default: see the module docstring).

    Returns:
        dict of scalar tensors: one term per map ("quality", "cos", "sin", "opening") and
        "total" = their sum.

    Raises:
        ValueError: unknown kind / reduction, a key missing from pred or target, or a pair of
            maps with different shapes (no silent broadcasting).
    """
    _check_kind_reduction(kind, reduction)
    for name, maps in (("pred", pred), ("target", target)):
        missing = [k for k in GRASP_MAPS if k not in maps]
        if missing:
            raise ValueError(
                f"grasp_loss: {name} lacks the map(s) {missing}; it needs {list(GRASP_MAPS)}"
            )
    terms = {}
    for k in GRASP_MAPS:
        if pred[k].shape != target[k].shape:
            raise ValueError(
                f"grasp_loss: pred[{k!r}] has shape {tuple(pred[k].shape)} but "
                f"target[{k!r}] has shape {tuple(target[k].shape)}"
            )
        terms[k] = _elementwise(pred[k], target[k], kind, reduction)
    terms["total"] = torch.stack([terms[k] for k in GRASP_MAPS]).sum()
    return terms


def regression_loss(
    pred: Tensor, target: Tensor, kind: str = "mse", reduction: str = "mean"
) -> dict[str, Tensor]:
    """Loss of a direct-regression baseline (Redmon & Angelova's AlexNet): one grasp per image.

    Args:
        pred: Tensor[B, 6], the regressed grasp parameters (one row per image).
        target: Tensor[B, 6], the encoded ground-truth grasp of each image, same encoding.
        kind: "mse" (default, Redmon & Angelova) or "smooth_l1" (Eq. 10, beta = 1).
        reduction: "mean" over all B*6 numbers or "sum".

    Returns:
        {"total": scalar tensor}.

    Raises:
        ValueError: unknown kind / reduction or shapes that are not both [B, 6].
    """
    _check_kind_reduction(kind, reduction)
    if pred.ndim != 2 or pred.shape[1] != 6:
        raise ValueError(f"regression_loss: pred must be [B, 6], got {tuple(pred.shape)}")
    if pred.shape != target.shape:
        raise ValueError(
            f"regression_loss: pred {tuple(pred.shape)} and target {tuple(target.shape)} differ"
        )
    return {"total": _elementwise(pred, target, kind, reduction)}
