"""The rectangle metric (Jiang et al.), functional core: exact rotated-rectangle IoU and matching.

A predicted grasp is correct for a ground-truth rectangle when BOTH (paper Eq. 19-20, strict):

- their Jaccard index (polygon IoU of the two rotated rectangles) is ``> iou_threshold``, and
- their angles differ by ``< angle_threshold`` (angles compared modulo pi: a rectangle is
  unchanged by a half turn).

An image is a success when one of its first ``top_k`` predictions (ranked best first; the paper
uses ``top_k = 1``) is correct for the SAME ground-truth rectangle on both counts. An image with no
prediction is a failure.

The IoU is exact polygon geometry, not a pixel raster (GUIDE section 4). The intersection area
comes from Green's theorem: the boundary of ``A n B`` is the part of A's edges inside B plus the
part of B's edges inside A, each edge is clipped (Liang-Barsky) in the frame where the other
rectangle is an axis-aligned box, and every clipped piece adds ``1/2 cross(p, d) (t1 - t0)``. No
polygon has to be built or sorted, so the cost is a few dozen elementwise ops over ``[P, 4]``.
Everything is vectorised over pairs, so a whole evaluation set (all images' prediction x target
pairs concatenated) is ONE call. Arithmetic runs in float64 (float32 on MPS, which has no float64)
on the inputs' device, in coordinates centred on one rectangle so large pixel values lose nothing.
Measured against shapely's ``intersection`` on 50k random pairs: max |diff| ~3e-12 and ~10x faster
(see bench/bench_metric.py).

Angles are radians everywhere except the ``*_deg`` / ``angle_threshold`` arguments, which are
degrees as in the paper's tables.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from vergnet.grasp import ANGLE, check_grasps, grasps_to_corners
from vergnet.metrics.config import ANGLE_THRESHOLD, IOU_THRESHOLD

# Pairs per chunk of the vectorised IoU: bounds memory for huge N x M, and 2k pairs keep the
# [P, 4, 2] temporaries in cache and below torch's intra-op parallel grain (32k elements), which
# on a busy CPU is faster than fanning ~50 tiny ops out to threads (measured: 1k..64k).
_CHUNK = 2048
# Boundary slack, in units of the dtype's epsilon times the pair's size: far above the rounding of
# the frame change (a few eps), far below anything that matters (~1e-13 relative in float64).
_SLACK_EPS = 1000.0


def _work_dtype(device: torch.device) -> torch.dtype:
    return torch.float32 if device.type == "mps" else torch.float64


def _cross(a: Tensor, b: Tensor) -> Tensor:
    """z-component of the 2-D cross product, broadcasting over ``[..., 2]``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _clip_fraction(p: Tensor, d: Tensor, lo: Tensor, hi: Tensor) -> Tensor:
    """Fraction of each segment ``p + t d`` (t in [0, 1]) inside the box ``lo <= (x, y) <= hi``.

    Liang-Barsky clipping against the two slabs. ``p``, ``d``, ``lo``, ``hi``: ``Tensor[P, E, 2]``
    -> ``Tensor[P, E]``. A convex box cuts a segment in one interval, so the result is ``t1 - t0``.
    """
    # A segment parallel to a slab (d = 0) gets d = tiny: (bound - p) / tiny is then -inf..+inf
    # when p is strictly inside the slab and an empty range when outside, with no branching. (Lying
    # exactly on a bound is measure-zero here: the slack keeps bounds off shared sides.)
    safe = torch.where(d == 0, torch.finfo(d.dtype).tiny, d)
    ta, tb = (lo - p) / safe, (hi - p) / safe
    t_in, t_out = torch.minimum(ta, tb), torch.maximum(ta, tb)
    t0 = t_in.amax(-1).clamp_min(0)
    t1 = t_out.amin(-1).clamp_max(1)
    return (t1 - t0).clamp_min(0)


def _intersection_area(a: Tensor, b: Tensor) -> Tensor:
    """Exact area of the intersection of rectangles ``a`` and ``b``: ``Tensor[P, 5]`` -> ``Tensor[P]``.

    Green's theorem: the area of ``A n B`` is ``1/2`` the loop integral of ``x dy - y dx`` along its
    boundary, which is made of the parts of A's edges inside B and of B's edges inside A (both
    anticlockwise). A straight piece ``p + t d``, ``t in [t0, t1]``, contributes
    ``1/2 (t1 - t0) cross(p, d)``. Each edge is clipped in the frame where the other rectangle is
    an axis-aligned box; the contributions are summed in A's frame (origin at A's centre).

    An edge that lies ON the other rectangle's boundary must be counted once when both run the same
    way (a shared side) and not at all when they run opposite ways (rectangles touching from
    outside): A's edges are clipped by B grown by a tiny slack for same-direction sides and shrunk
    for opposite ones, B's edges by A always shrunk. Rounding within the slack therefore cannot
    double-count a side; the slack itself moves the area by ~1e-13 relative.
    """
    ha, hb = a[:, 3:5] / 2, b[:, 3:5] / 2  # half extents (along u, along v), [P, 2]
    phi = b[:, ANGLE] - a[:, ANGLE]
    delta = b[:, :2] - a[:, :2]  # B's centre minus A's, image frame

    def to_frame(vec: Tensor, angle: Tensor) -> Tensor:
        # Coordinates along (u, v) of a grasp with this angle: u = (cos, -sin), v = (sin, cos).
        c, s = torch.cos(angle), torch.sin(angle)
        return torch.stack((vec[:, 0] * c - vec[:, 1] * s, vec[:, 0] * s + vec[:, 1] * c), dim=1)

    def rect(centre: Tensor, angle: Tensor, half: Tensor) -> Tensor:
        return grasps_to_corners(torch.cat((centre, angle[:, None], 2 * half), dim=1))

    b_in_a = rect(to_frame(delta, a[:, ANGLE]), phi, hb)  # [P, 4, 2]
    a_in_b = rect(to_frame(-delta, b[:, ANGLE]), -phi, ha)
    db = b_in_a.roll(-1, dims=1) - b_in_a  # edge vectors, [P, 4, 2]
    da = a_in_b.roll(-1, dims=1) - a_in_b
    size = ha.sum(1) + hb.sum(1) + delta.abs().sum(1)
    slack = (_SLACK_EPS * torch.finfo(a.dtype).eps * size)[:, None, None]  # [P, 1, 1]

    # B's edges against A shrunk by the slack.
    half_a = ha[:, None, :] - slack
    frac_b = _clip_fraction(b_in_a, db, -half_a, half_a)
    # A's edges against B, shifted per edge: x-slab sides run along +-y, y-slab sides along -+x.
    sign = torch.sign(da)
    shift = slack * torch.stack((sign[..., 1], -sign[..., 0]), dim=-1)
    half_b = hb[:, None, :]
    frac_a = _clip_fraction(a_in_b, da, shift - half_b, shift + half_b)

    # In A's frame each side of A has cross(p, d) = 2 ax ay; B's sides need their own.
    area_a_part = ha.prod(1) * frac_a.sum(1)
    area_b_part = 0.5 * (frac_b * _cross(b_in_a, db)).sum(1)
    return (area_a_part + area_b_part).clamp_min(0)


def _paired_iou(a: Tensor, b: Tensor) -> Tensor:
    """IoU of row ``i`` of ``a`` with row ``i`` of ``b``: ``Tensor[P, 5]`` x 2 -> ``Tensor[P]`` (work dtype)."""
    dtype = _work_dtype(a.device)
    a, b = a.detach().to(dtype), b.detach().to(dtype)
    # |sizes|: a rectangle is the same set whatever the sign, and the clipping wants them >= 0.
    a = torch.cat((a[:, :3], a[:, 3:5].abs()), dim=1)
    b = torch.cat((b[:, :3], b[:, 3:5].abs()), dim=1)
    area_a, area_b = a[:, 3] * a[:, 4], b[:, 3] * b[:, 4]
    inter = _intersection_area(a, b)
    # A zero-area rectangle meets nothing; the min guards the last ulp of rounding.
    inter = torch.where(
        (area_a > 0) & (area_b > 0), torch.minimum(inter, area_a.minimum(area_b)), 0
    )
    union = area_a + area_b - inter
    iou = torch.where(union > 0, inter / torch.where(union > 0, union, 1), 0)
    return iou.clamp(0, 1)  # NaN rows fail both comparisons above and come out as 0


def paired_grasp_iou(a: Tensor, b: Tensor) -> Tensor:
    """Row-wise exact IoU: ``a``, ``b``: ``Tensor[P, 5]`` grasp rows -> ``Tensor[P]`` in [0, 1].

    Zero-area or NaN rectangles give 0. Chunked so that millions of pairs fit in memory.
    """
    check_grasps(a, "a")
    check_grasps(b, "b")
    if a.ndim != 2 or a.shape != b.shape:
        raise ValueError(
            f"a and b must both be Tensor[P, 5], got {tuple(a.shape)}, {tuple(b.shape)}"
        )
    out_dtype = _out_dtype(a, b)
    if a.shape[0] == 0:
        return torch.zeros(0, dtype=out_dtype, device=a.device)
    parts = [
        _paired_iou(a[i : i + _CHUNK], b[i : i + _CHUNK]) for i in range(0, a.shape[0], _CHUNK)
    ]
    return torch.cat(parts).to(out_dtype)


def _out_dtype(a: Tensor, b: Tensor) -> torch.dtype:
    dtype = torch.promote_types(a.dtype, b.dtype)
    return dtype if dtype.is_floating_point else torch.get_default_dtype()


def grasp_iou(a: Tensor, b: Tensor) -> Tensor:
    """Exact polygon IoU of every rectangle in ``a`` with every rectangle in ``b``.

    Args:
        a: ``Tensor[N, 5]`` grasp rows ``(x, y, angle, opening, jaw)`` (pixels, radians).
        b: ``Tensor[M, 5]`` grasp rows.

    Returns:
        ``Tensor[N, M]`` in [0, 1] on ``a``'s device (float dtype of the inputs). Zero-area
        rectangles give 0 (never NaN); empty inputs give an empty ``[N, M]``.
    """
    check_grasps(a, "a")
    check_grasps(b, "b")
    if a.ndim != 2 or b.ndim != 2:
        raise ValueError(f"a and b must be Tensor[N, 5], got {tuple(a.shape)}, {tuple(b.shape)}")
    b = b.to(a.device)
    n, m = a.shape[0], b.shape[0]
    pairs_a = a[:, None, :].expand(n, m, 5).reshape(-1, 5)
    pairs_b = b[None, :, :].expand(n, m, 5).reshape(-1, 5)
    return paired_grasp_iou(pairs_a, pairs_b).reshape(n, m)


def angle_difference(a: Tensor, b: Tensor) -> Tensor:
    """Difference of angles (radians) modulo pi, broadcasting: a value in [0, pi/2].

    Rectangles are unchanged by a half turn, so 10 deg and 170 deg differ by 20 deg. Taking
    ``|a - b|`` first makes the result exactly symmetric in ``a`` and ``b``.
    """
    # Python numbers become 0-d float64 tensors: they never narrow a tensor operand to float32.
    a = a if isinstance(a, Tensor) else torch.tensor(a, dtype=torch.float64)
    b = b if isinstance(b, Tensor) else torch.tensor(b, dtype=torch.float64)
    d = torch.remainder((a - b).abs(), math.pi)
    return torch.minimum(d, math.pi - d)


# --------------------------------------------------------------------------------------------
# Matching: one image, then a whole list of images in one vectorised pass.
# --------------------------------------------------------------------------------------------


def _thresholds(values, name: str, low: float, high: float) -> Tensor:
    t = torch.as_tensor(values, dtype=torch.float64).reshape(-1)
    if t.numel() == 0 or not bool(((t >= low) & (t <= high)).all()):
        raise ValueError(f"{name} must be non-empty values in [{low}, {high}], got {values!r}")
    return t


def _pair_ok(iou: Tensor, ang: Tensor, iou_thr: Tensor, ang_thr_rad: Tensor) -> Tensor:
    """``iou``, ``ang``: ``Tensor[...]`` -> ``Tensor[..., I, A]`` bool, both strict (Eq. 19-20)."""
    iou_ok = iou[..., None, None] > iou_thr.to(iou)[:, None]
    ang_ok = ang[..., None, None] < ang_thr_rad.to(ang)[None, :]
    return iou_ok & ang_ok


def grasp_match(
    preds: Tensor,
    targets: Tensor,
    iou_thresholds: Tensor,
    angle_thresholds_rad: Tensor,
    top_k: int = 1,
) -> Tensor:
    """Success of one image on a whole grid of thresholds.

    Args:
        preds: ``Tensor[K, 5]`` predicted grasps, ranked best first.
        targets: ``Tensor[M, 5]`` ground-truth rectangles.
        iou_thresholds: ``Tensor[I]`` IoU thresholds (success needs IoU strictly above).
        angle_thresholds_rad: ``Tensor[A]`` angle thresholds in radians (strictly below).
        top_k: how many of the first predictions may match.

    Returns:
        ``Tensor[I, A]`` bool: whether one of the first ``top_k`` predictions matches one target
        on both criteria. IoU and angles are computed once for all thresholds.
    """
    check_grasps(preds, "preds")
    check_grasps(targets, "targets")
    iou_thr = torch.as_tensor(iou_thresholds, dtype=torch.float64).reshape(-1)
    ang_thr = torch.as_tensor(angle_thresholds_rad, dtype=torch.float64).reshape(-1)
    preds = preds[: _check_top_k(top_k)]
    shape = (iou_thr.numel(), ang_thr.numel())
    if preds.shape[0] == 0 or targets.shape[0] == 0:
        return torch.zeros(shape, dtype=torch.bool, device=preds.device)
    dtype = _work_dtype(preds.device)
    preds, targets = preds.to(dtype), targets.to(preds.device, dtype)
    iou = grasp_iou(preds, targets)  # [K, M]
    ang = angle_difference(preds[:, None, ANGLE], targets[None, :, ANGLE])
    return _pair_ok(iou, ang, iou_thr, ang_thr).flatten(0, 1).any(0)


def _check_top_k(top_k: int) -> int:
    if isinstance(top_k, bool) or not isinstance(top_k, int) or top_k < 1:
        raise ValueError(f"top_k must be an integer >= 1, got {top_k!r}")
    return top_k


def _check_lists(preds: Sequence[Tensor], targets: Sequence[Tensor]) -> None:
    if not isinstance(preds, (list, tuple)) or not isinstance(targets, (list, tuple)):
        raise ValueError(
            "preds and targets must be lists of Tensor[K_i, 5] / Tensor[M_i, 5] (one per image), "
            f"got {type(preds).__name__} and {type(targets).__name__}"
        )
    if len(preds) != len(targets):
        raise ValueError(
            f"preds and targets must have one entry per image: got {len(preds)} and {len(targets)}"
        )
    for name, seq in (("preds", preds), ("targets", targets)):
        for i, g in enumerate(seq):
            if not isinstance(g, Tensor) or g.ndim != 2 or g.shape[1] != 5:
                shape = tuple(g.shape) if isinstance(g, Tensor) else type(g).__name__
                raise ValueError(
                    f"{name}[{i}] must be a Tensor[N, 5] of (x, y, angle, opening, jaw), got {shape}"
                )


def _image_pairs(preds: Sequence[Tensor], targets: Sequence[Tensor], top_k: int):
    """All (prediction, target) pairs of all images, concatenated.

    Returns ``(pred_rows [P, 5], target_rows [P, 5], image [P], counts [B])``: ``image`` is the
    image index of each pair and ``counts`` the number of pairs of each image. Images are laid out
    one after another; within an image, prediction-rank-major, then target order.
    """
    device = next((g.device for g in (*preds, *targets) if g.numel()), torch.device("cpu"))
    dtype = _work_dtype(device)
    rows = torch.tensor([p.shape[0] for p in preds], dtype=torch.long)  # K_i
    m = torch.tensor([t.shape[0] for t in targets], dtype=torch.long)  # M_i
    k = rows.clamp(max=top_k)  # only the first top_k predictions of each image take part
    n = k * m
    image = torch.repeat_interleave(torch.arange(len(preds)), n)  # [P]
    j = torch.arange(image.numel()) - (n.cumsum(0) - n)[image]  # index of the pair in its image
    mi = m[image]
    rank, tgt = j // mi, j % mi
    pred_idx = (rows.cumsum(0) - rows)[image] + rank
    tgt_idx = (m.cumsum(0) - m)[image] + tgt
    if image.numel() == 0:
        empty = torch.zeros(0, 5, dtype=dtype, device=device)
        return empty, empty, image.to(device), n.to(device)
    # One concatenation and one conversion for the whole set (not one per image).
    all_preds = torch.cat(list(preds)).detach().to(device, dtype)
    all_tgts = torch.cat(list(targets)).detach().to(device, dtype)
    return (
        all_preds[pred_idx.to(device)],
        all_tgts[tgt_idx.to(device)],
        image.to(device),
        n.to(device),
    )


def _image_success(
    preds: Sequence[Tensor],
    targets: Sequence[Tensor],
    iou_thr: Tensor,
    ang_thr_rad: Tensor,
    top_k: int,
) -> Tensor:
    """``Tensor[B, I, A]`` bool: success of every image on the threshold grid, in one IoU call."""
    pred_rows, tgt_rows, _, counts = _image_pairs(preds, targets, top_k)
    iou = paired_grasp_iou(pred_rows, tgt_rows)
    ang = angle_difference(pred_rows[:, ANGLE], tgt_rows[:, ANGLE])
    ok = _pair_ok(iou, ang, iou_thr, ang_thr_rad).flatten(1).long()  # [P, I*A]
    # Each image's pairs are contiguous: hits per image are differences of a running sum (exact
    # and deterministic on every device, unlike atomic scatter-adds).
    running = torch.cat((ok.new_zeros(1, ok.shape[1]), ok.cumsum(0)))
    end = counts.cumsum(0)
    hits = running[end] - running[end - counts]  # [B, I*A]
    return (hits > 0).reshape(len(preds), iou_thr.numel(), ang_thr_rad.numel())


def per_image_grid_success(
    preds: Sequence[Tensor],
    targets: Sequence[Tensor],
    iou_thresholds,
    angle_thresholds_deg,
    top_k: int = 1,
) -> Tensor:
    """``Tensor[N, I, A]`` bool: whether each image succeeds at every (IoU, angle) threshold.

    ``preds`` / ``targets``: per image ``Tensor[K_i, 5]`` / ``Tensor[M_i, 5]`` grasp rows (preds
    best first); thresholds as in ``grasp_accuracy`` (strict; angles in degrees).
    """
    _check_lists(preds, targets)
    iou_thr = _thresholds(iou_thresholds, "iou_thresholds", 0.0, 1.0)
    ang_thr = torch.deg2rad(_thresholds(angle_thresholds_deg, "angle_thresholds", 0.0, 180.0))
    return _image_success(preds, targets, iou_thr, ang_thr, _check_top_k(top_k))


def _grasp_accuracy_update(
    preds: Sequence[Tensor],
    targets: Sequence[Tensor],
    iou_thresholds,
    angle_thresholds_deg,
    top_k: int = 1,
) -> tuple[Tensor, Tensor]:
    """Counts for one batch of images.

    Args:
        preds: list of ``Tensor[K_i, 5]``, one per image, ranked best first (may be empty).
        targets: list of ``Tensor[M_i, 5]``, one per image.
        iou_thresholds: ``I`` IoU thresholds (sequence or tensor).
        angle_thresholds_deg: ``A`` angle thresholds in DEGREES.
        top_k: predictions per image that may match.

    Returns:
        ``(correct, total)``: ``Tensor[I, A]`` float successes and a float scalar image count, on
        the inputs' device (CPU for an empty batch).
    """
    _check_lists(preds, targets)
    top_k = _check_top_k(top_k)
    iou_thr = _thresholds(iou_thresholds, "iou_thresholds", 0.0, 1.0)
    ang_thr = torch.deg2rad(_thresholds(angle_thresholds_deg, "angle_thresholds", 0.0, 180.0))
    success = _image_success(preds, targets, iou_thr, ang_thr, top_k)
    correct = success.sum(0).to(torch.get_default_dtype())
    total = torch.tensor(float(len(preds)), device=correct.device)
    return correct, total


def _grasp_accuracy_compute(correct: Tensor, total: Tensor) -> Tensor:
    """Success fraction ``correct / total``; 0 (not NaN) when no image was seen."""
    # correct <= total and both are counts, so the clamp only changes 0 / 0 (and needs no sync).
    return correct / total.clamp_min(1)


def grasp_accuracy(
    preds: Sequence[Tensor],
    targets: Sequence[Tensor],
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
    top_k: int = 1,
) -> Tensor:
    """Fraction of images whose top-``top_k`` predictions hit a target (angle in degrees).

    Returns a scalar tensor; an empty list gives 0.0.
    """
    correct, total = _grasp_accuracy_update(
        preds, targets, [iou_threshold], [angle_threshold], top_k
    )
    return _grasp_accuracy_compute(correct, total)[0, 0]


def per_image_match(
    preds: Sequence[Tensor],
    targets: Sequence[Tensor],
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
    top_k: int = 1,
) -> list[dict]:
    """Per-image details for CSVs, one dict per image:

    - ``success`` (bool): as in ``grasp_accuracy`` (top ``top_k`` predictions, strict thresholds);
    - ``best_iou`` (float): the highest IoU of the TOP-RANKED prediction over the targets
      (0.0 when the image has no prediction or no target);
    - ``angle_error_deg`` (float): angle difference in degrees between the top-ranked prediction
      and that best-IoU target (the first one on ties; NaN when there is no prediction or target).
    """
    _check_lists(preds, targets)
    top_k = _check_top_k(top_k)
    iou_thr = _thresholds([iou_threshold], "iou_threshold", 0.0, 1.0)
    ang_thr = torch.deg2rad(_thresholds([angle_threshold], "angle_threshold", 0.0, 180.0))
    success = _image_success(preds, targets, iou_thr, ang_thr, top_k)[:, 0, 0].tolist()

    # Top-ranked prediction only: its best target per image.
    pred_rows, tgt_rows, image, _ = _image_pairs(preds, targets, 1)
    best_iou = torch.zeros(len(preds), dtype=torch.float64)
    angle_err = torch.full((len(preds),), math.nan, dtype=torch.float64)
    if image.numel():
        iou = paired_grasp_iou(pred_rows, tgt_rows).double().cpu()
        ang = angle_difference(pred_rows[:, ANGLE], tgt_rows[:, ANGLE]).double().cpu()
        image = image.cpu()
        best_iou.scatter_reduce_(0, image, iou, reduce="amax", include_self=True)
        # First pair reaching its image's maximum (pairs are in target order within an image).
        pair = torch.arange(image.numel())
        first = torch.full((len(preds),), image.numel(), dtype=torch.long)
        at_max = iou == best_iou[image]
        first.scatter_reduce_(0, image[at_max], pair[at_max], reduce="amin", include_self=True)
        has = first < image.numel()
        angle_err[has] = torch.rad2deg(ang[first[has]])
    return [
        {"success": bool(s), "best_iou": float(b), "angle_error_deg": float(e)}
        for s, b, e in zip(success, best_iou.tolist(), angle_err.tolist())
    ]
