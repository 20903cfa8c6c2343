# wandb, offline unless you opt in (vergnet/wandb_logging.py: WandbLogger).
#   WANDB_MODE=online python src/train.py ...      (after `wandb login`); or logger.wandb.mode=online
#   WANDB_MODE=disabled                            no wandb files at all
#   logger.wandb.offline=false                     the older switch: forces online (true: offline)
# Offline runs upload later: `wandb sync <run>/wandb/offline-run-*`.
# Resuming training (ckpt_path=<run>/checkpoints/last.ckpt) continues the same wandb run: its id
# is stored in <run>/wandb_run_id.txt and read back from the checkpoint's run directory. eval.py
# (task_name eval) always starts its own run; its config names the evaluated run's id.
wandb:
  _target_: vergnet.wandb_logging.WandbLogger
  save_dir: ${paths.output_dir}
  mode: ${oc.env:WANDB_MODE,offline}   # online | offline | disabled
  offline: null                        # true | false: wins over mode (kept for older commands)
  resume_from: ${training_resume:${task_name},${oc.select:ckpt_path,null}}   # train only
  id: null                             # a fixed run id (else stored / new; WANDB_RUN_ID is read)
  project: ${oc.env:WANDB_PROJECT,vergnet}
  entity: ${oc.env:WANDB_ENTITY,null}
  name: ${run_name}
  group: ${experiment_name}
  tags: ${tags}
  job_type: ${task_name}
  log_model: false                     # true / all upload checkpoints (online only)
  summaries:                           # define_metric: the runs table shows the best epoch
    val/grasp_acc: max
    val/loss: min
    train/loss_epoch: min
