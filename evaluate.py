"""Evaluate a controller on the paper's validation protocol.

    python evaluate.py level=selection controller=p2p episodes=1000 seed=0
    python evaluate.py compare=[p2p,lama]
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from shepherd.config import ConfigError, register_configs

register_configs()


@hydra.main(config_path="conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from shepherd.experiment.evaluate_job import run

    try:
        run(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ConfigError as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
