"""The benchmark suite: every experiment of the paper in one command, with a generated report.

    python reproduce.py                            # tier=quick: every experiment, fewer episodes (<= 15 min)
    python reproduce.py tier=paper                 # the paper's protocol, resumable; results/paper/*.json
    python reproduce.py controller=p2p             # any controller (a name or a policy .pt) against P2P
    python reproduce.py render                     # README.md and docs/ from results/paper

Each experiment is one file of conf/suite/experiment/ (docs/reproduce.md says how to add one).
"""

from __future__ import annotations

import sys

if __name__ == "__main__" and sys.argv[1:2] == ["render"]:
    from shepherd.suite.render import main as render

    raise SystemExit(render(sys.argv[2:]))

import hydra
from omegaconf import DictConfig

# Nothing here imports shepherd.controllers or shepherd.experiment.hydra_setup before the sweep is
# composed: they register the config group `controller`, and `controller=` is this app's own key.


@hydra.main(config_path="conf/suite", config_name="reproduce", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from shepherd.experiment.hydra_setup import run_job
    from shepherd.suite.job import run

    run_job(run, cfg)


if __name__ == "__main__":
    main()
