# Cornell grasping dataset (885 images, 640x480): point data.root at the folder holding 01/ ... 10/.
# A real dataset folder: it must exist, nothing is ever generated into it (synthetic stays null,
# and no scale preset can change that). See README "Data".
_target_: vergnet.data.datamodule.GraspDataModule
format: cornell           # the reader (vergnet/data/formats.py): cornell | jacquard
root: ${paths.data_dir}/cornell
synthetic: null
test_root: null           # a folder of its own for the test set (every image in it); train/val from root
test_format: null         # test_root's format when it differs from format
modality: rgbd            # set by the modality group: depth | rgb | rgbd | rgd (R, G, depth)
input_size: 224           # network input, px
crop_size: 224            # crop window in frame px (Cornell: native pixels, as GR-ConvNet); null = whole shorter side
lowlight: ${lowlight}      # the top-level lowlight node (lowlight=g1.8, lowlight.gamma=1.33)
darken_dark_copy: false   # true: darken a make_lowlight.py copy (lowlight_manifest.json) once more on purpose
split:
  mode: image             # image | object (object ids from object_ids.csv / data.id_map, else blocks) | lists
  seed: 42
  train_fraction: 0.9     # paper: 90 % train / 10 % test
  val_fraction: 0.1       # of the training side, for checkpoint selection (0: validate on test, flagged)
  folds: 1                # k > 1: k-fold, test on fold `fold`
  fold: 0
  train_ids: null         # mode=lists: text files, one image id per line (pcd0100 / 0_<object>)
  val_ids: null           #   optional: else val_fraction of train_ids
  test_ids: null          #   not with test_root
augment:                  # training only; validation and test are never augmented
  rotate90: true
  zoom: [0.5, 1.0]
  rotate_any: false
  center_jitter: 0.0
train_crop: gt_center
eval_crop: gt_center      # gt_center (GR-ConvNet, comparable) | image_center | mask_center (label-free)
opening_scale: ${decode.opening_scale}
batch_size: 8
eval_batch_size: null
num_workers: 0
seed: ${oc.select:seed,0}  # the run's seed: shuffling, augmentation and noise of epoch e are f(seed, e, image)
skip_bad: false           # true: bad images (corrupt, no positive rectangle, labels off the frame) are skipped and counted
verify: auto              # full: decode every image at set-up; quick: val/test only, training images at load time; auto: full if <= 2000
cache: auto               # keep decoded images in memory (RGB as uint8); auto: if <= 2000 images
id_map: null              # CSV image_id,object_id for object-wise splits
depth_source: perfect     # Jacquard only
limit: null               # use only the first N images (debugging)
