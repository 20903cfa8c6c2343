# The embedded synthetic dataset in Jacquard's layout (object folders, 1024x1024 frames, dense
# labels, no negatives) read by the Jacquard reader, with Jacquard's 300 px whole-frame input.
# Size from the scale preset (synthetic_images, synthetic_test_images). See README "Data".
defaults:
  - jacquard
  - _self_

root: ${paths.data_dir}/synthetic
synthetic:
  generator: tabletop
  num_images: ${synthetic_images}
  test_images: ${synthetic_test_images}
  seed: 0
