# Output dirs carry a timestamp AND a random suffix: two jobs started in the same second never
# share a directory (a GR-ConvNet-era bug). One dir per multirun job.
run:
  dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}_${run_suffix:}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}_${run_suffix:}
  subdir: ${hydra.job.num}
job:
  chdir: false
callbacks:
  run_dir_guard:
    _target_: vergnet.runs.RunDirGuard   # a non-empty run dir is refused (resume or overwrite=true)
