# @package _global_
# Sized for a 2-core CPU: half-width networks (16 base channels instead of 32) on 112 px inputs and
# 10 epochs: the default job finishes in a few minutes. A size preset never changes the data
# source: data=synthetic (the default) generates `synthetic_images` images, data=cornell /
# data=jacquard read the folder at data.root. scale=full keeps the papers' sizes (for a GPU).
width: 0.5
synthetic_images: 300          # generated training-side images (data=synthetic, synthetic_jacquard)
synthetic_test_images: 0       # > 0: a separate generated test set of that many images
data:
  input_size: 112
  batch_size: 8
trainer:
  max_epochs: 10
