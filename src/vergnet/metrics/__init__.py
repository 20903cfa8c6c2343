"""The rectangle metric: exact grasp IoU, matching, and torchmetrics success-rate classes.

Exports load on first use (PEP 562), so ``vergnet.metrics.config`` (the metric's settings, a Hydra
schema) can be imported without torch and torchmetrics.
"""

from importlib import import_module

_EXPORTS = {
    "GraspAccuracy": "vergnet.metrics.accuracy",
    "GraspAccuracyGrid": "vergnet.metrics.accuracy",
    "angle_difference": "vergnet.metrics.functional",
    "grasp_accuracy": "vergnet.metrics.functional",
    "grasp_iou": "vergnet.metrics.functional",
    "grasp_match": "vergnet.metrics.functional",
    "paired_grasp_iou": "vergnet.metrics.functional",
    "per_image_grid_success": "vergnet.metrics.functional",
    "per_image_match": "vergnet.metrics.functional",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'vergnet.metrics' has no attribute {name!r}")
