# Low-light copy of a dataset, same format (src/make_lowlight.py, vergnet/data/lowlight_copy.py):
#   python src/make_lowlight.py data=cornell data.root=/data/cornell lowlight.gamma=1.8 out=/data/cornell-g1.8
# The lowlight group lands at the top-level `lowlight` node here, so lowlight=g1.8 picks a preset
# and lowlight.gamma=1.7 / lowlight.noise_std=0.05 change one value.
defaults:
  - data: cornell
  - lowlight@lowlight: g1.5
  - paths: default          # data.root defaults to ${paths.data_dir}/<dataset>
  - _self_
  - optional local: default # conf/local/default.yaml, git-ignored machine-specific overrides

task_name: make_lowlight
out: ???                    # destination folder; must not exist unless overwrite=true
overwrite: false            # replace an existing out (only once the new copy is complete)
progress: true              # tqdm progress bar

hydra:
  run:
    # timestamp + random suffix: two runs started in the same second never share a log dir
    dir: ${paths.log_dir}/make_lowlight/${now:%Y-%m-%d_%H-%M-%S}_${run_suffix:}
  job:
    chdir: false
# Use the copy with lowlight=none (data=cornell data.root=<out> lowlight=none): the DataModule reads
# <out>/lowlight_manifest.json and refuses to darken it again unless data.darken_dark_copy=true.
# A killed run leaves .<out>.tmp-<pid>@<host>.* beside <out>; the next run removes it (logged).
