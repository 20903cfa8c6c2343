"""The rectangle metric's settings: one home for the thresholds (paper Sec. IV-C, Fig. 10/11)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

IOU_THRESHOLD = 0.25  # Jaccard index must EXCEED this (Jiang et al.)
ANGLE_THRESHOLD = 30.0  # degrees; the angle difference must be BELOW this
GRID_IOU_THRESHOLDS = (0.25, 0.30, 0.35)  # the paper's Fig. 10/11 grid
GRID_ANGLE_THRESHOLDS = (30.0, 25.0, 20.0)


@dataclass
class MetricConfig:
    """The ``metric`` config node: the thresholds of one accuracy and of the whole grid."""

    iou_threshold: float = IOU_THRESHOLD
    angle_threshold: float = ANGLE_THRESHOLD
    top_k: int = 1  # an image succeeds when one of its top-k grasps is correct
    iou_thresholds: list[float] = field(default_factory=lambda: list(GRID_IOU_THRESHOLDS))
    angle_thresholds: list[float] = field(default_factory=lambda: list(GRID_ANGLE_THRESHOLDS))

    @classmethod
    def from_mapping(cls, node) -> MetricConfig:
        node = dict(node or {})
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(node) - known)
        if unknown:
            raise ValueError(f"metric: unknown key(s) {unknown}; known: {sorted(known)}")
        cfg = cls(**node)
        if not 0.0 <= cfg.iou_threshold < 1.0 or not 0.0 < cfg.angle_threshold <= 90.0:
            raise ValueError(
                f"metric: iou_threshold must be in [0, 1) and angle_threshold in (0, 90], got "
                f"{cfg.iou_threshold} and {cfg.angle_threshold}"
            )
        if int(cfg.top_k) < 1:
            raise ValueError(f"metric.top_k must be >= 1, got {cfg.top_k}")
        return cfg

    def to_dict(self) -> dict:
        return asdict(self)
