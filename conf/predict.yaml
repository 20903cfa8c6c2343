# `python src/predict.py ckpt_path=<run>/checkpoints/last.ckpt rgb=frame.png depth=frame.tiff`, or
# `... input_dir=<folder of Cornell / Jacquard files> format=cornell|jacquard`: per image <id>.json
# (grasps in the frame's pixels, image size, crop, settings) and <id>.png (grasps over the RGB next
# to the quality map) in the run directory, plus summary.json. Preprocessing is the checkpoint's own
# (modality, input size, crop size: exactly as evaluation); see src/vergnet/inference/detector.py.
defaults:
  - _self_
  - paths: default
  - hydra: default
  - optional local: default

task_name: predict
ckpt_path: ???
# One frame: RGB (png / jpg) and depth (tiff metres, .npy in depth_unit, or 16-bit .png millimetres).
rgb: null
depth: null
depth_unit: m               # m | cm | mm | auto (a 0.1-3 m tabletop in exactly one unit, else an
                            # error); folder mode reads metres
# A folder: the dataset readers find and load the images (the same loading as evaluation).
input_dir: null
format: cornell             # cornell | jacquard
depth_source: perfect       # Jacquard: perfect | stereo
limit: null                 # only the first N images of the folder
draw_labels: true           # folder mode: draw the folder's ground-truth rectangles in red
top_k: 1                    # grasps per image, best first
device: auto                # auto | cpu | cuda | cuda:1
backend: auto               # torch (the .ckpt) | onnx (ckpt_path=<file>.onnx, or the export beside
                            # the .ckpt: <stem>.onnx + .onnx.json) | auto (onnx for a .onnx path)
num_threads: null           # intra-op threads; null: 1 on <= 2 cores, else min(4, cores // 2)
crop: null                  # null: checkpoint's eval_crop if label-free, else image_center
                            # | image_center | mask_center | [x, y] (frame px)
return_enhanced: false      # also run VERGNet's enhancement head and show the enhanced image
# Decoding: null keeps the checkpoint's value (opening_scale always does: it is the encoder's).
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
  jaw_rule: null
  jaw_ratio: null
  jaw_px: null
