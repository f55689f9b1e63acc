"""Train a policy with TorchRL on the batched shepherding env.

    python train.py level=driving algo=ppo          # fast preset (default)
    python train.py level=driving algo=dqn_paper    # the paper's hyperparameters
    python train.py level=selection algo=mappo      # the hierarchy's selector over a frozen driver
    python train.py resume=outputs/train/<run dir>
    python train.py -m level=driving algo=ppo,dqn seed=0,1,2
    python train.py -m hydra/launcher=slurm resume=auto algo=ppo,dqn seed=0,1,2   # docs/cluster.md
"""

from __future__ import annotations

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from shepherd.experiment.hydra_setup import register_configs, run_job

register_configs()


@hydra.main(config_path="conf", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    import os

    import torch

    from shepherd.experiment.train_job import run

    if HydraConfig.get().mode.name == "MULTIRUN":  # parallel local jobs share the cores; a SLURM job has its own
        torch.set_num_threads(int(os.environ.get("SLURM_CPUS_PER_TASK", "1")))
    run_job(run, cfg)


if __name__ == "__main__":
    main()
