"""How network maps become grasps: every decoding parameter and its default, in one place.

``DecodeConfig`` is configuration (``conf/decode/*.yaml`` holds only differences from it) and is
recorded with every result (GUIDE §4: GR-ConvNet's peak-picking parameters changed between
releases and silently changed its published numbers). It is frozen: a changed setting is a new
object (``dataclasses.replace``), so nothing downstream can alter what was recorded.

Only the standard library is imported here: the torch decoder (``vergnet.grasp_maps``), the numpy
decoder of the ONNX backend (``vergnet.numpy_decode``) and Hydra's schema all read this class.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

JAW_RULES = ("ratio", "fixed")
ANGLE_SMOOTHINGS = ("cos_sin", "angle")
BLUR_EDGES = ("reflect", "nearest")


# Openings are stored in the maps as opening / OPENING_SCALE (px), and decoded with the SAME
# constant (GUIDE §2: GR-ConvNet encoded with output_size / 2 and decoded with 150). The one home of
# the default; every encoder and decoder takes it from here or from a DecodeConfig.
OPENING_SCALE = 150.0


@dataclass(frozen=True)
class DecodeConfig:
    """How maps become grasps. Distances are in output-map pixels; ``opening_scale`` must equal
    the encoder's.

    Smoothing: Q, the angle and the opening are Gaussian-smoothed (``*_sigma`` px; 0 = off) with a
    kernel of radius ``ceil(blur_truncate * sigma)`` px, padded at the map edge by ``blur_edge``:
    "reflect" mirrors without repeating the edge pixel (torch's "reflect", scipy's "mirror"),
    "nearest" repeats it (``skimage.filters.gaussian``'s default, which GR-ConvNet uses, with
    truncate 4). ``angle_smoothing``: "cos_sin" smooths cos 2θ and sin 2θ and takes atan2 after
    (no wrap-around at ±90°); "angle" is GR-ConvNet's ``post_process_output``: atan2 first, then
    the angle map itself is smoothed (averaging across the ±90° wrap, as it did).

    Peaks: local maxima of smoothed Q over a (2 min_distance + 1)^2 window, Q > ``threshold``, not
    within ``border`` px of the map edge (skimage's ``peak_local_max`` excludes ``min_distance``
    px by default: GR-ConvNet's numbers need ``border = min_distance``), picked greedily best
    first with each pick's window suppressed; ``top_k`` kept. Jaw: ``jaw_ratio`` x opening
    ("ratio") or ``jaw_px`` ("fixed").
    """

    opening_scale: float = OPENING_SCALE
    quality_sigma: float = 2.0  # Gaussian smoothing of Q before peak picking (GR-ConvNet: 2)
    angle_sigma: float = 2.0  # smoothing of the angle (see angle_smoothing)
    opening_sigma: float = 1.0
    angle_smoothing: str = "cos_sin"  # "cos_sin" (ours) | "angle" (GR-ConvNet)
    blur_edge: str = "reflect"  # "reflect" (ours) | "nearest" (skimage, GR-ConvNet)
    blur_truncate: float = 3.0  # kernel radius in sigmas (skimage / scipy: 4)
    min_distance: int = 20  # peaks closer than this (Chebyshev, px) are merged, best kept
    threshold: float = 0.2  # a peak must have smoothed Q > threshold
    border: int = 0  # peaks within this many pixels of the edge are ignored
    top_k: int = 1  # grasps returned per image, best first
    jaw_rule: str = "ratio"  # "ratio": jaw = jaw_ratio * opening; "fixed": jaw = jaw_px
    jaw_ratio: float = 0.5
    jaw_px: float = 20.0

    def __post_init__(self):
        if self.jaw_rule not in JAW_RULES:
            raise ValueError(f"decode.jaw_rule must be 'ratio' or 'fixed', got {self.jaw_rule!r}")
        if self.angle_smoothing not in ANGLE_SMOOTHINGS:
            raise ValueError(
                f"decode.angle_smoothing must be one of {ANGLE_SMOOTHINGS}, "
                f"got {self.angle_smoothing!r}"
            )
        if self.blur_edge not in BLUR_EDGES:
            raise ValueError(
                f"decode.blur_edge must be one of {BLUR_EDGES}, got {self.blur_edge!r}"
            )
        if not self.blur_truncate > 0:
            raise ValueError(f"decode.blur_truncate must be > 0, got {self.blur_truncate}")
        if min(self.quality_sigma, self.angle_sigma, self.opening_sigma) < 0:
            raise ValueError("decode.quality_sigma, angle_sigma and opening_sigma must be >= 0")
        if self.top_k < 1:
            raise ValueError(f"decode.top_k must be >= 1, got {self.top_k}")
        if self.min_distance < 0 or self.border < 0:
            raise ValueError("decode.min_distance and decode.border must be >= 0")
        if self.opening_scale <= 0:
            raise ValueError(f"decode.opening_scale must be > 0, got {self.opening_scale}")

    def to_dict(self) -> dict:
        return asdict(self)


def kernel_radius(sigma: float, truncate: float, size: tuple[int, int], edge: str) -> int:
    """Radius (px) of the Gaussian kernel for ``sigma`` on a map of (height, width) ``size``.

    ``ceil(truncate * sigma)``, at least 1; with "reflect" padding at most ``min(size) - 1`` (a
    mirror cannot reach further). For GR-ConvNet's sigmas (1, 2) and truncate 4 this equals
    scipy's ``int(truncate * sigma + 0.5)``.
    """
    radius = max(1, int(math.ceil(truncate * sigma - 1e-9)))
    if edge == "reflect":
        radius = min(radius, size[0] - 1, size[1] - 1)
    return max(radius, 0)
