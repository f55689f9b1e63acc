# python train.py level=driving algo=ppo|ppo_paper|dqn|dqn_paper [seed=0] [logger=wandb]
# python train.py resume=<run dir>
# python train.py -m level=driving algo=ppo,dqn seed=0,1,2      (parallel local jobs via joblib)
# python train.py -m hydra/launcher=slurm resume=auto algo=ppo,dqn seed=0,1,2   (SLURM array; docs/cluster.md)
# python train.py level=selection algo=mappo|mappo_paper|dqn_ps|dqn_ps_paper
# python train.py level=herd_driving algo=apg env=training_herd
# algo=<name> composes the algorithm's config dataclass (shepherd/algorithms/<name>.py): its
# defaults are the fast preset, conf/algo/<name>_paper.yaml the paper's; unknown keys are errors.
defaults:
  - train_schema
  - env: training              # paper training protocol: dt = 0.05, alpha = 0
  - env@eval_env: validation   # validation physics: dt = 0.01, alpha = 40
  - level: driving             # after env: a level may set env.goal
  - algo: ppo
  - logger: csv
  - override hydra/launcher: local   # joblib, 2 jobs (conf/hydra/launcher/local.yaml)
  - override hydra/job_logging: stderr   # log records on stderr, stdout one line per validation
  - _self_

seed: 0
device: cpu
resume: null                   # a run directory to continue, or auto: this run's own directory if it holds checkpoint.pt
progress: true
checkpoint_every_s: 60         # seconds between checkpoints (also written at the end)
time_budget_s: null            # stop after this much training time (s); null = algo.total_frames only
validation:
  episodes: 200                # quick check every `every_frames`
  final_episodes: 1000         # the paper's protocol, run when the quick check passes
  every_frames: null           # null = algo.validate_every_frames (PPO 262144, the others 1000000)
  target_success: ${level.target_success}
  stop_on_target: ${level.stop_on_target}   # stop once final_episodes reach target_success
  seed: 1000                   # held out from evaluate.py's default seed 0, which reports results
  batch_size: null
  workers: null                # forked single-thread processes; null = one per CPU core, 1 = in the training process
  at_start: false              # also validate the starting policy (always done after a warm start)

hydra:
  callbacks:
    output_dir:  # an uncreatable run or sweep dir: one line, exit 2
      _target_: shepherd.experiment.hydra_setup.OutputDirCheck
  run:
    dir: outputs/train/${level.name}_${algo.name}_${algo.preset}/${now:%Y-%m-%d_%H-%M-%S}_s${seed}
  sweep:
    dir: multirun/train/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${level.name}_${algo.name}_${algo.preset}_s${seed}
  job:
    chdir: false
