# The embedded synthetic dataset (the default): a procedural tabletop generator writes a
# Cornell-format dataset under ${paths.data_dir}/synthetic on first use (cached, keyed by its
# parameters) and the Cornell reader serves it. Its size comes from the scale preset
# (synthetic_images, synthetic_test_images); data.root only ever holds generated caches.
# See README "Data".
defaults:
  - cornell
  - _self_

root: ${paths.data_dir}/synthetic
synthetic:
  generator: tabletop                       # tabletop | sim (vergnet/data/sources.py)
  num_images: ${synthetic_images}
  test_images: ${synthetic_test_images}     # > 0: a separate generated test set (other seed, other objects)
  seed: 0
split:
  mode: image
