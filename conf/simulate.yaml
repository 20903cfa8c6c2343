# `python src/simulate.py ckpt_path=<ckpt>`: the paper's robot experiment (Sec. IV-E) in pybullet.
# A trained checkpoint grasps objects through vergnet.inference.GraspDetector, the robot path,
# from frames rendered under low light:
#   python src/simulate.py ckpt_path=<ckpt> sim.scene=single sim.objects=test sim.num_objects=20 \
#       sim.trials_per_object=10 lowlight=g1.5 sim.workers=2
#   python src/simulate.py ckpt_path=<ckpt> sim.scene=clutter sim.clutter_scenes=10
#   python src/simulate.py ckpt_path=<ckpt> lowlight=physical sim/lighting=dim_scene  # dim scene
#   python src/simulate.py detector=depth_blob                # network-free reference, no ckpt
# Writes results.jsonl (one line per trial), summary.json (last, atomically, "complete": true) and
# failures/*.png into the run folder. See README "Robot experiment in simulation".
defaults:
  - _self_
  - sim: default
  - lowlight: g1.5          # the top-level lowlight node: lowlight=g1.8, lowlight.gamma=1.2
  - paths: default
  - hydra: default
  - experiment: null
  - optional local: default

task_name: simulate
ckpt_path: null           # the checkpoint to run (GraspDetector.from_checkpoint, on the CPU)
detector: checkpoint      # checkpoint | depth_blob (a network-free grasp across the depth blob)
seed: 0                   # scenes depend only on (seed, trial key): the same seed pairs models
out_dir: ${paths.output_dir}
overwrite: false          # true: replace an earlier run's results in out_dir
resume: false             # true: continue an interrupted run in out_dir (same settings)
progress: true
experiment_name: default
ckpts: {}                 # experiment=robot_sim: one checkpoint per model (ckpts.vergnet=...)
