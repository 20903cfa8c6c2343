# Cornell grasping dataset (885 images, 640x480): point data.root at the folder holding 01/ ... 10/.
_target_: vergnet.data.datamodule.GraspDataModule
format: cornell
root: ${paths.data_dir}/cornell
synthetic: null
modality: rgbd            # set by the modality group: depth | rgb | rgbd (depth first, then R, G, B)
input_size: 224           # network input, px
crop_size: 224            # crop window in frame px (Cornell: native pixels, as GR-ConvNet)
lowlight: ${lowlight}      # the top-level lowlight node (lowlight=g1.8, lowlight.gamma=1.33)
split:
  mode: image             # image | object (object ids from object_ids.csv / data.id_map, else blocks)
  seed: 42
  train_fraction: 0.9     # paper: 90 % train / 10 % test
  val_fraction: 0.1       # of the training side, for checkpoint selection (0: validate on test)
  folds: 1                # k > 1: k-fold, test on fold `fold`
  fold: 0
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
skip_bad: false           # true: corrupt images are skipped and counted instead of stopping
verify: auto              # full: decode every image at set-up; quick: existence only; auto: full if <= 2000
cache: auto               # keep decoded images in memory (RGB as uint8); auto: if <= 2000 images
id_map: null              # CSV image_id,object_id for object-wise splits
depth_source: perfect     # Jacquard only
limit: null               # use only the first N images (debugging)
