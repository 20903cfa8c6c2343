"""The loss settings (``loss`` and ``enhancement`` config nodes): one home for their defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

LOSS_KINDS = ("smooth_l1", "mse")
REDUCTIONS = ("mean", "sum")
EXPOSURE_LEVELS = ("clean_mean",)  # besides a number: E = each image's own clean mean grey level


def _from_mapping(cls, node, where: str):
    node = dict(node or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(node) - known)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(known)}")
    return cls(**node)


@dataclass
class LossConfig:
    """L_total = lam L_grasp + mu L_enhance (Eq. 16); L_grasp's kind and pixel reduction (Eq. 9)."""

    kind: str = "smooth_l1"  # Eq. 10; mse = GG-CNN's choice
    # sum (the literal Eq. 9) | mean over pixels (GR-ConvNet). sum: on the CPU ablation the mean
    # lets the enhancement terms outweigh the grasp loss ~2,600x and B_FE then costs the grasp
    # path 5.4 points; with the sum B_FE costs nothing, and every row scores higher (README
    # "Results so far").
    reduction: str = "sum"
    lam: float = 1.0  # λ
    mu: float = 0.9  # μ

    @classmethod
    def from_mapping(cls, node) -> LossConfig:
        cfg = _from_mapping(cls, node, "loss")
        if cfg.kind not in LOSS_KINDS:
            raise ValueError(f"loss.kind must be one of {LOSS_KINDS}, got {cfg.kind!r}")
        if cfg.reduction not in REDUCTIONS:
            raise ValueError(f"loss.reduction must be one of {REDUCTIONS}, got {cfg.reduction!r}")
        return cfg

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class EnhancementConfig:
    """B_FE switch and L_enhance = L_sc + α L_ce + β L_ccd + γ L_als (Eq. 15)."""

    enabled: bool = True
    exposure_weight: float = 10.0  # α
    color_weight: float = 5.0  # β
    smoothness_weight: float = 1600.0  # γ
    exposure_level: Any = 0.6  # E of Eq. 12: a number (Zero-DCE: 0.6) or "clean_mean"

    @classmethod
    def from_mapping(cls, node) -> EnhancementConfig:
        cfg = _from_mapping(cls, node, "enhancement")
        level = cfg.exposure_level
        if isinstance(level, str):
            if level not in EXPOSURE_LEVELS:
                raise ValueError(
                    f"enhancement.exposure_level must be a number in (0, 1) or one of "
                    f"{EXPOSURE_LEVELS}, got {level!r}"
                )
        elif not 0.0 < float(level) < 1.0:
            raise ValueError(f"enhancement.exposure_level must be in (0, 1), got {level}")
        return cfg

    def to_dict(self) -> dict:
        return asdict(self)
