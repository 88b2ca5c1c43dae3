# A Slurm cluster through submitit: one array job per sweep, one task per run.
# python -m pipeline -m hydra/launcher=slurm hydra.launcher.partition=YOUR_PARTITION run.radius_m=30,40,50,60
defaults:
  - submitit_slurm

timeout_min: 30          # a 40 deg turn takes seconds; this leaves room for long sweeps of slow ground
cpus_per_task: 1         # the simulation is single-threaded
mem_gb: 2
tasks_per_node: 1
array_parallelism: 256
partition: null
