# @package _global_
# The papers' sizes, for a GPU and the real datasets: full-width networks (32 base channels) and the
# data config's own input size (224 Cornell, 300 Jacquard). It never changes the data source.
width: 1.0
synthetic_images: 300          # generated training-side images (data=synthetic, synthetic_jacquard)
synthetic_test_images: 0       # > 0: a separate generated test set of that many images
trainer:
  max_epochs: 50
