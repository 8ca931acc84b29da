# @package hydra.launcher
# SLURM through hydra-submitit-launcher (pip install -e '.[cluster]'): one SLURM job per Hydra
# job; for DDP, one task per GPU (Lightning reads the SLURM environment, no subprocesses).
# Worked example in docs/platform.md:
#
#   mvgformer-train -m hydra/launcher=slurm experiment=paper trainer=ddp trainer.devices=8 \
#       hydra.launcher.partition=gpu data=panoptic data.shared.root=/data/panoptic
defaults:
  - submitit_slurm

submitit_folder: ${hydra.sweep.dir}/.submitit/%j
name: ${hydra.job.name}
timeout_min: 1440
nodes: ${trainer.num_nodes}
tasks_per_node: ${trainer.devices}        # one task per GPU (trainer.devices must be a number)
gpus_per_node: ${trainer.devices}
cpus_per_task: 8
mem_gb: null
partition: null
qos: null
account: null
constraint: null
comment: null
array_parallelism: 64
max_num_timeout: 3                        # requeue after a timeout / preemption (resume from last.ckpt)
additional_parameters: {}
setup: []                                 # shell lines run before the job (module load ..., source venv)
