# Sweeps on a Slurm cluster through hydra-submitit-launcher:
#   python -m studies --multirun hydra/launcher=slurm study=driving,sm2_joint
# Adjust partition and resources to your cluster (hydra.launcher.partition=...).
defaults:
  - submitit_slurm

timeout_min: 180
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
