# python evaluate.py            the project's main job: the shipped hierarchy (MAPPO selection over the
#                               learned driver) against the P2P heuristic, N=2, M=5, 1000 episodes
# python evaluate.py [level=driving|selection] [controller=p2p|lama|ppo|dqn|mappo|dqn_ps|...] [episodes=1000]
#                    [seed=0] [compare=[mappo,dqn_ps]] [save_trajectories=true] [video=false]
# baseline=null evaluates `controller` alone; controller=p2p (= the baseline) too.
# Controllers are registered in shepherd/controllers; their presets are conf/controller/<name>.yaml:
# controller.<key>=... and baseline.<key>=... override them, e.g. baseline.decision_interval=0.5;
# controller@baseline=lama (or baseline=lama, with defaults) changes the baseline.
defaults:
  - evaluate_schema
  - env: validation
  - level: selection       # after env: a level may set env.goal (level=tracking)
  - controller: mappo
  - controller@baseline: p2p
  - _self_

episodes: 1000
seed: 0
batch_size: null        # environments stepped together; null = all episodes, split over the workers
workers: null           # processes (one thread each) the batches run in; null = one per CPU core, 1 = in this process
compare: null           # e.g. [mappo,dqn_ps,p2p]: overrides controller/baseline; box plots + Mann-Whitney U
save_trajectories: false
diagnostics: false      # true: episodes.csv and the table also count jumps by contact kind (herder-herder or
                        # herder-target), the targets' exits from the goal disk and the kicks that fling a
                        # target, with and without a target contact (docs/model.md, "Metrics")
video: true             # GIF of episode 0
plots: true
progress: true
device: cpu

hydra:
  callbacks:
    output_dir:  # an uncreatable run or sweep dir: one line, exit 2
      _target_: shepherd.experiment.hydra_setup.OutputDirCheck
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
