"""Training loggers: CSV (default, always on), wandb (``logger=wandb``; offline without a network)."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any


class CSVLogger:
    """Appends one row per log call to the CSV file ``path``; new keys widen the header."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.fields: list[str] = []
        self.rows: list[dict[str, Any]] = []
        if self.path.exists():  # resuming: keep the rows already written
            with open(self.path) as f:
                reader = csv.DictReader(f)
                self.fields, self.rows = list(reader.fieldnames or []), list(reader)

    def log(self, metrics: dict[str, Any]) -> None:
        new = [k for k in metrics if k not in self.fields]
        row = {k: ("" if v is None else v) for k, v in metrics.items()}
        self.rows.append(row)
        if new:  # rewrite with the widened header
            self.fields += new
            tmp = self.path.with_suffix(".tmp")
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields)
                w.writeheader()
                w.writerows(self.rows)
            os.replace(tmp, self.path)
        else:
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=self.fields).writerow(row)

    def log_video(self, path: Path, step: int) -> None:
        pass

    def close(self) -> None:
        pass


class WandbLogger(CSVLogger):
    """CSV plus wandb. ``mode`` defaults to ``WANDB_MODE`` or ``offline``, so no network is needed."""

    def __init__(self, run_dir: Path, config: dict, project: str = "shepherd", name: str | None = None,
                 mode: str | None = None, group: str | None = None):
        super().__init__(Path(run_dir) / "progress.csv")
        import wandb

        self._wandb = wandb
        self.run = wandb.init(project=project, name=name, group=group, config=config, dir=str(run_dir),
                              mode=mode or os.environ.get("WANDB_MODE", "offline"), reinit="finish_previous")

    def log(self, metrics: dict[str, Any]) -> None:
        super().log(metrics)
        self.run.log({k: v for k, v in metrics.items() if v is not None}, step=int(metrics.get("frames", 0)))

    def log_video(self, path: Path, step: int) -> None:
        self.run.log({"episode": self._wandb.Video(str(path), format="gif")}, step=step)

    def close(self) -> None:
        self.run.finish()
