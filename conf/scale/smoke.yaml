# @package _global_
# A smoke-test size: every run of every experiment in well under a minute on a 2-core CPU, to check
# that a whole experiment composes and runs end to end (its numbers mean little). scale=cpu is the
# size with meaningful (synthetic) numbers; scale=full the papers'. It never changes the data
# source: data=synthetic generates `synthetic_images` images.
width: 0.25
synthetic_images: 96
synthetic_test_images: 0
data:
  input_size: 64
  batch_size: 8
decode:
  min_distance: 5
trainer:
  max_epochs: 3
