"""The robot runtime: camera frames in, grasps in the camera's pixels out; no training code.

``GraspDetector`` (``detector``) is the entry point::

    from vergnet.inference import GraspDetector
    detector = GraspDetector.from_checkpoint("logs/train/latest/checkpoints/best.ckpt")
    best = detector.detect(rgb, depth_mm, depth_unit="mm").best

Modules: ``detector`` (GraspDetector: crop, backend, decode, back to frame pixels), ``frames``
(checking and normalising a camera frame exactly as evaluation does), ``detections`` (Grasp,
Detections, the inverse crop), ``torch_backend`` (a checkpoint through ``vergnet.checkpoint``),
``onnx_backend`` (an exported file and its sidecar: onnxruntime + numpy, no torch), ``threads``
(the intra-op thread count, set explicitly). Shared with training: ``vergnet.checkpoint``,
``vergnet.heads``, ``vergnet.models``, ``vergnet.grasp_maps``, ``vergnet.numpy_decode``. A test
asserts that importing this package imports neither Lightning, Hydra nor matplotlib.
"""

from vergnet.inference.detections import Detections, Grasp
from vergnet.inference.detector import GraspDetector

__all__ = ["Detections", "Grasp", "GraspDetector"]
