# python reproduce.py                          every experiment of the paper, tier=quick (a reviewer's run, <= 15 min)
# python reproduce.py tier=paper               the paper's 1000-episode protocol: resumable, results/paper/*.json
# python reproduce.py controller=<name|policy.pt>   any controller against P2P on the same suite
# python reproduce.py experiment=hierarchy,robust  some experiments only (conf/suite/experiment/<name>.yaml)
# python reproduce.py render                   README.md and docs/ from results/paper
# python reproduce.py hydra/launcher=slurm tier=paper   one SLURM job per experiment (docs/cluster.md)
defaults:
  - experiment: hierarchy        # swept over every file of conf/suite/experiment (hydra.sweeper.params)
  - override hydra/launcher: local   # joblib, 2 experiments at a time (conf/hydra/launcher/local.yaml)
  - override hydra/job_logging: stderr
  - _self_

tier: quick            # quick: fewer episodes, the same experiments; paper: the paper's protocol
controller: null       # null: each experiment's own controllers; a name or a policy .pt: it against P2P everywhere
rerun: false           # true: evaluate every controller again; false: a finished experiment is skipped, and only the controllers whose preset or policy files changed are evaluated again
workers: 1             # evaluate.py workers per run (1: the launcher runs experiments side by side); null: one per core
results_dir: null      # null: results/paper (tier=paper), else outputs/reproduce/<tier>[-<controller>]

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: glob(*)
  sweep:
    dir: outputs/reproduce/sweeps/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    report:  # checks the sweep dir is writable (one line, exit 2), and writes report.md after the sweep
      _target_: shepherd.suite.job.ReportCallback
