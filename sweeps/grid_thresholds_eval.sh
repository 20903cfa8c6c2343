#!/usr/bin/env bash
# Evaluate ONE checkpoint under every low-light condition and crop mode, without retraining:
#   sweeps/grid_thresholds_eval.sh logs/train/runs/<run>/checkpoints/<best>.ckpt
set -euo pipefail
cd "$(dirname "$0")/.."
ckpt="$1"; shift
exec .venv/bin/python src/eval.py -m ckpt_path="$ckpt" \
  experiment_name=eval_conditions \
  lowlight.gamma=1.2,1.5,1.8 \
  data.eval_crop=gt_center,image_center,mask_center \
  "$@"
