"""Evaluate a controller on the paper's validation protocol.

    python evaluate.py                                   # the shipped hierarchy against P2P
    python evaluate.py level=selection controller=p2p episodes=1000 seed=0
    python evaluate.py compare=[p2p,lama]
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from shepherd.experiment.hydra_setup import register_configs, run_job

register_configs(algorithms=False)  # an evaluation composes no algo/: TorchRL is not imported


@hydra.main(config_path="conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from shepherd.experiment.evaluate_job import run

    run_job(run, cfg)


if __name__ == "__main__":
    main()
