"""Everything Hydra must know before ``train.py`` or ``evaluate.py`` composes a config: the
top-level schemas, every registered algorithm (``algo/<name>``) and controller
(``controller/<name>``)."""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

import shepherd.algorithms  # noqa: F401  (registers algo/<name>)
import shepherd.controllers  # noqa: F401  (registers controller/<name>)
from shepherd.config import EvaluateConfig, TrainConfig


def register_configs() -> None:
    cs = ConfigStore.instance()
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(name="train_schema", node=TrainConfig)


def run_job(job, cfg) -> None:
    """Run ``job(cfg, run_dir)`` in Hydra's output directory; a :class:`ConfigError` is one line on
    stderr and exit status 2 (a bad value, not a crash)."""
    import sys
    from pathlib import Path

    from hydra.core.hydra_config import HydraConfig

    from shepherd.config import ConfigError

    try:
        job(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ConfigError as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)
