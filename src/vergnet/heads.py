"""What a network outputs and how that becomes grasps: one object per kind of output.

Every grasp network names its head in a class attribute ``head`` ("maps" or "regression"), and
that head owns what depends on it: the training targets and grasp loss, decoding into ranked
grasps, the names of the exported outputs, and the Q / angle / opening maps that pictures and the
robot show. Module, evaluation, inference, export and benchmarks ask the head instead of testing
the kind themselves.

- ``MapsHead``: pixel-wise networks (VERGNet, GR-ConvNet, GG-CNN2) predict "quality", "cos",
  "sin", "opening", each ``Tensor[B, 1, S, S]`` (cos 2θ, sin 2θ, opening / opening_scale);
  targets are the encoded maps of the batch; decoding is peak picking (``vergnet.grasp_maps``).
- ``RegressionHead``: direct regression of one grasp per image (Redmon & Angelova's AlexNet),
  ``{"grasp": Tensor[B, 6]}``; trained against one ground-truth rectangle per image (a random
  one in training, as the paper did; the first in evaluation); decoded to one grasp, score 1.

Only torch is imported here: the robot path's torch backend (``vergnet.inference.torch_backend``) uses this
module; the ONNX backend decodes with ``vergnet.numpy_decode``, the same steps in numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import torch
from torch import Tensor, nn

from vergnet.grasp_maps import MAP_KEYS, DecodeConfig, decode_outputs
from vergnet.losses.grasp import grasp_loss, regression_loss
from vergnet.models.alexnet import decode_regression, encode_regression


class MapsHead:
    """Four maps at input resolution; see the module docstring."""

    name = "maps"
    output_names: tuple[str, ...] = MAP_KEYS
    has_maps = True

    def output_shapes(self, input_size: int) -> dict[str, list]:
        """Exported output shapes, with a symbolic batch axis."""
        return {k: ["batch", 1, input_size, input_size] for k in self.output_names}

    def grasp_loss(
        self,
        outputs: dict[str, Tensor],
        batch: dict,
        opening_scale: float,
        kind: str = "smooth_l1",
        reduction: str = "mean",
        training: bool = True,
    ) -> dict[str, Tensor]:
        """L_grasp (Eq. 9-10) against ``batch["maps"]``: the four terms and "total"."""
        return grasp_loss(outputs, batch["maps"], kind=kind, reduction=reduction)

    def decode(
        self,
        outputs: dict[str, Tensor],
        size: tuple[int, int],
        config: DecodeConfig,
        valid: Tensor | None = None,
    ) -> tuple[list[Tensor], list[Tensor]]:
        """Outputs -> per image ranked grasps ``Tensor[K_i, 5]`` (input px) and scores ``[K_i]``;
        ``valid`` ``Tensor[B, S, S]`` bool: where peaks may lie (None: anywhere)."""
        return decode_outputs(outputs, config, valid=valid)

    def maps(self, outputs: dict[str, Tensor], index: int, opening_scale: float) -> dict:
        """Image ``index``'s maps for pictures: "quality" (raw Q), "angle" (rad), "opening" (px),
        each ``Tensor[S, S]`` float32 on the CPU."""
        o = {k: outputs[k][index, 0].detach().float().cpu() for k in MAP_KEYS}
        return {
            "quality": o["quality"],
            "angle": 0.5 * torch.atan2(o["sin"], o["cos"]),
            "opening": o["opening"] * opening_scale,
        }

    def postprocessing(self, decode: dict) -> dict:
        """How exported outputs become grasps, for the export sidecar (``decode``: its dict)."""
        return {
            "quality": "raw Q (trained towards {0, 1}); Gaussian-smoothed by decode.quality_sigma",
            "smoothing": "separable Gaussian, radius ceil(decode.blur_truncate * sigma) px, edges "
            "padded by decode.blur_edge (reflect: mirror without the edge pixel; nearest: repeat it)",
            "angle": "decode.angle_smoothing cos_sin: a = 0.5 * atan2(sin, cos) after smoothing cos "
            "/ sin by decode.angle_sigma; angle: 0.5 * atan2(sin, cos) first, then smoothed; "
            "a = pi/2 is reported as -pi/2",
            "opening": "opening_px = max(1, opening * opening_scale) (smoothed by "
            "decode.opening_sigma)",
            "opening_scale": decode["opening_scale"],
            "peaks": "local maxima of smoothed Q over a (2 min_distance + 1)^2 window, Q > "
            "threshold, not within decode.border px of the map edge, only on input pixels whose "
            "frame position lies in the frame, greedy best-first with that window suppressed, "
            "top_k kept",
            "jaw": "jaw = jaw_ratio * opening (jaw_rule ratio) or jaw_px (jaw_rule fixed)",
            "to_frame": "rectangle corners mapped by the inverse of M (x = cx + (u - (S - 1) / 2) "
            "/ k, lengths / k, angle unchanged: the crop does not rotate)",
            "grasp_convention": "(x column, y row, angle anticlockwise on screen, opening, jaw)",
        }


class RegressionHead:
    """One regressed grasp per image; see the module docstring."""

    name = "regression"
    output_names: tuple[str, ...] = ("grasp",)
    has_maps = False

    def output_shapes(self, input_size: int) -> dict[str, list]:
        return {"grasp": ["batch", 6]}

    def targets(
        self, grasps: Sequence[Tensor], size: tuple[int, int], opening_scale: float, training: bool
    ) -> tuple[Tensor, Tensor]:
        """(encoded target ``Tensor[K, 6]``, indices ``[K]`` of the images that have a rectangle).

        Redmon & Angelova train against a randomly chosen rectangle of each image; evaluation
        takes the first, so its loss is deterministic.
        """
        rows, keep = [], []
        for i, g in enumerate(grasps):
            if g.shape[0]:
                j = int(torch.randint(g.shape[0], ())) if training else 0
                rows.append(g[j])
                keep.append(i)
        device = grasps[0].device if len(grasps) else torch.device("cpu")
        if not rows:
            return torch.zeros(0, 6, device=device), torch.zeros(0, dtype=torch.long, device=device)
        target = encode_regression(torch.stack(rows), size[0], size[1], opening_scale)
        return target, torch.tensor(keep, device=device)

    def grasp_loss(
        self,
        outputs: dict[str, Tensor],
        batch: dict,
        opening_scale: float,
        kind: str = "mse",
        reduction: str = "mean",
        training: bool = True,
    ) -> dict[str, Tensor]:
        """The regression loss against one rectangle per image: {"total"}.

        Always the squared error of Redmon & Angelova: ``kind`` (``loss.kind``) chooses the
        pixel-wise loss of the map heads only.
        """
        pred = outputs["grasp"]
        target, keep = self.targets(
            batch["grasps"], tuple(batch["x"].shape[-2:]), opening_scale, training
        )
        if not keep.numel():  # no image of the batch has a rectangle: a zero that keeps the graph
            return {"total": pred.sum() * 0.0}
        return regression_loss(pred[keep.to(pred.device)], target.to(pred.device), "mse", reduction)

    def decode(
        self,
        outputs: dict[str, Tensor],
        size: tuple[int, int],
        config: DecodeConfig,
        valid: Tensor | None = None,
    ) -> tuple[list[Tensor], list[Tensor]]:
        """One grasp per image, score 1 (``valid`` is not used: the robot path drops a regressed
        grasp whose centre lies outside the frame)."""
        rows = decode_regression(outputs["grasp"], size[0], size[1], config.opening_scale)
        return list(rows), [torch.ones(1, device=rows.device) for _ in range(rows.shape[0])]

    def maps(self, outputs: dict[str, Tensor], index: int, opening_scale: float) -> None:
        return None  # no maps to show

    def postprocessing(self, decode: dict) -> dict:
        return {
            "grasp": "(x / S, y / S, cos 2a, sin 2a, opening / s, jaw / s), s = opening_scale",
            "angle": "a = atan2(sin 2a, cos 2a) / 2, radians in [-pi/2, pi/2)",
            "opening_scale": decode["opening_scale"],
            "to_frame": "corners of the rectangle mapped by the inverse of M",
        }


HEADS = {"maps": MapsHead(), "regression": RegressionHead()}


def head_of(net: nn.Module) -> MapsHead | RegressionHead:
    """The head a network declares in its ``head`` class attribute (a GraspModule's net too)."""
    net = getattr(net, "net", net)
    name = getattr(net, "head", None)
    if name not in HEADS:
        raise ValueError(
            f"{type(net).__name__} declares head={name!r}; a grasp network sets the class "
            f"attribute `head` to one of {sorted(HEADS)}"
        )
    return HEADS[name]


def enhancement_modules(net: nn.Module) -> tuple[str, ...]:
    """Names of the submodules only the enhancement branch uses (``()`` for most networks)."""
    net = getattr(net, "net", net)
    return tuple(getattr(net, "enhancement_modules", ()))


def has_enhancement(net: nn.Module) -> bool:
    """Whether the network has an enhancement branch (VERGNet's B_FE)."""
    return bool(enhancement_modules(net))


def decode_with(config: DecodeConfig, top_k: int) -> DecodeConfig:
    """``config`` returning at least ``top_k`` grasps (the metric needs that many ranked)."""
    return config if config.top_k >= top_k else replace(config, top_k=int(top_k))
