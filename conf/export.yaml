# `python src/export.py ckpt_path=<run>/checkpoints/last.ckpt format=onnx|torchscript`: the grasp
# path only (no enhancement head), dynamic batch axis, written next to the checkpoint (or to out=)
# with a <file>.json sidecar: preprocessing, outputs, decoding (src/vergnet/export.py).
defaults:
  - _self_
  - paths: default
  - hydra: default
  - optional local: default

task_name: export
ckpt_path: ???
format: onnx                # onnx | torchscript
out: null                   # output file; null: <ckpt dir>/<ckpt stem>.onnx | .torchscript.pt
opset: 17                   # ONNX opset (>= 17; the dynamo exporter needs >= 18)
dynamo: false               # false: TorchScript-based ONNX exporter; true: torch.export-based
verify: true                # compare the export with eager PyTorch at batch 1 and 3
crop: null                  # recorded in the sidecar: null = checkpoint's eval_crop if label-free,
                            # else image_center | image_center | mask_center
# Recorded in the sidecar for the robot-side decoder; null keeps the checkpoint's value.
decode:
  quality_sigma: null
  angle_sigma: null
  opening_sigma: null
  min_distance: null
  threshold: null
  border: null
  angle_smoothing: null
  blur_edge: null
  blur_truncate: null
  top_k: null
  jaw_rule: null
  jaw_ratio: null
  jaw_px: null
