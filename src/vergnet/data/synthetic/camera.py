"""The synthetic camera and table, at Cornell's scale (480 image rows; lengths scale with the image).

A Kinect-like structured-light RGB-D camera looks down at a table about 0.55-0.70 m away.
"""

from __future__ import annotations

FOCAL = 525.0  # px, Kinect-like focal length
BASELINE = 0.075  # m, projector-camera baseline (the projector sits to the camera's right)
TABLE_DEPTH = (0.55, 0.70)  # m, table depth at the image centre
# Depth change from the top to the bottom row (m): nearer at the bottom. Real Cornell frames tilt
# ~10x more (d.tiff runs from ~1.9 m at the top to ~0.8 m at the bottom, -1.9 mm per row).
TABLE_TILT = (-0.15, -0.02)
PX_TO_M = 0.65 / FOCAL  # metres per pixel on the table at s = 1 (1.24 mm)
