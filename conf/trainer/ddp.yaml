# Multi-GPU / multi-node DDP. On SLURM set trainer.num_nodes and launch with srun (or the
# submitit launcher, conf/hydra/launcher/slurm.yaml); Lightning reads the SLURM env.
# Plain ddp re-launches the script once per extra rank (same run directory); every rank takes
# part in the post-fit test, and rank 0 writes metrics.json. Run DDP jobs one at a time, not
# inside a local Hydra multirun (use the SLURM launcher for sweeps of DDP jobs).
defaults:
  - default
accelerator: gpu
devices: 4
num_nodes: 1
strategy: ddp
sync_batchnorm: true
use_distributed_sampler: true
