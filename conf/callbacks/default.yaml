model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch_{epoch:03d}"
  monitor: val/grasp_acc
  mode: max
  save_last: false            # last.ckpt is last_checkpoint's (below): Lightning's lags behind
  save_top_k: 1
  auto_insert_metric_name: false
last_checkpoint:
  _target_: vergnet.runs.LastCheckpoint   # last.ckpt = the latest weights, every epoch end + final
  dirpath: ${paths.output_dir}/checkpoints
  every_n_train_steps: null   # also every N steps (long GPU epochs)
epoch_summary:
  _target_: vergnet.runs.EpochSummary     # one log line per epoch (files, CI: no progress bar)
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
progress_bar:
  _target_: lightning.pytorch.callbacks.RichProgressBar
panels:
  _target_: vergnet.callbacks.GraspPanelLogger   # Fig. 7/8 panels of fixed val samples (+ Fig. 4)
  every_n_epochs: 5
  num_samples: 4
  tile: 256                                      # px per tile (long side)
  iterations: true                               # Fig. 4: the image after each curve iteration
grid_table:
  _target_: vergnet.callbacks.GridTableLogger    # IoU x angle grid: wandb table + heatmap
