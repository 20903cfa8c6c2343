"""The rectangle metric: exact grasp IoU, matching, and torchmetrics success-rate classes."""

from vergnet.metrics.accuracy import GraspAccuracy, GraspAccuracyGrid
from vergnet.metrics.functional import (
    angle_difference,
    grasp_accuracy,
    grasp_iou,
    grasp_match,
    paired_grasp_iou,
    per_image_grid_success,
    per_image_match,
)

__all__ = [
    "GraspAccuracy",
    "GraspAccuracyGrid",
    "angle_difference",
    "grasp_accuracy",
    "grasp_iou",
    "grasp_match",
    "paired_grasp_iou",
    "per_image_grid_success",
    "per_image_match",
]
