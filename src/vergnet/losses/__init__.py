"""Losses of VERGNet and its baselines (paper Sec. III-B, Eq. 9-16).

grasp.py: the pixel-wise grasp loss (Eq. 9-10) and the direct-regression loss of the AlexNet
baseline. enhancement.py: the four unsupervised enhancement losses (Eq. 11-15) and the total
loss (Eq. 16). config.py: the ``loss`` / ``enhancement`` settings (Hydra schemas, no torch).
Exports load on first use (PEP 562), so the settings import without torch.
"""

from importlib import import_module

_EXPORTS = {
    **dict.fromkeys(
        (
            "ENHANCEMENT_TERMS",
            "color_constancy_loss",
            "enhancement_loss",
            "exposure_loss",
            "illumination_smoothness_loss",
            "spatial_consistency_loss",
            "total_loss",
        ),
        "vergnet.losses.enhancement",
    ),
    **dict.fromkeys(
        ("GRASP_MAPS", "LOSS_KINDS", "grasp_loss", "regression_loss"), "vergnet.losses.grasp"
    ),
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'vergnet.losses' has no attribute {name!r}")
