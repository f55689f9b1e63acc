# SLURM through Hydra's submitit launcher (pip install -e ".[slurm]"); docs/cluster.md.
#   python train.py -m hydra/launcher=slurm hydra.launcher.partition=<partition> resume=auto algo=ppo,dqn seed=0,1,2
# Each job of the sweep is one task of a SLURM job array. A preempted or timed-out job is
# requeued by submitit with its original arguments, so it comes back in its own run directory;
# resume=auto then continues it from that directory's checkpoint.pt (a fresh job just starts).
defaults:
  - submitit_slurm
  - _self_

timeout_min: 240             # wall-clock limit of one job (minutes); a job that hits it is requeued
array_parallelism: 16        # at most this many jobs of the sweep run at once
cpus_per_task: 4
mem_gb: 8
max_num_timeout: 20          # requeues after hitting timeout_min (preemptions are requeued regardless)
signal_delay_s: 120          # the warning signal (USR2) comes this long before the kill
additional_parameters:
  requeue: true              # sbatch --requeue: SLURM itself may also requeue on preemption or node failure
