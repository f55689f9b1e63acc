"""Training loggers: CSV (default, always on), wandb (``logger=wandb``; offline without a network)."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any


class CSVLogger:
    """Appends one row per log call to the CSV file ``path``; new keys widen the header.

    Rows are streamed to disk, not kept in memory (the paper presets log millions of iterations);
    the file is rewritten only when a new column appears.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.fields: list[str] = []
        if self.path.exists():  # resuming: keep the rows already written
            with open(self.path) as f:
                self.fields = list(csv.DictReader(f).fieldnames or [])

    def log(self, metrics: dict[str, Any]) -> None:
        row = {k: ("" if v is None else v) for k, v in metrics.items()}
        new = [k for k in metrics if k not in self.fields]
        if new and self.path.exists():  # widen the header: rewrite once with the extra columns
            with open(self.path) as f:
                old = list(csv.DictReader(f))
            self.fields += new
            tmp = self.path.with_suffix(".tmp")
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields)
                w.writeheader()
                w.writerows(old)
            os.replace(tmp, self.path)
        elif new:
            self.fields += new
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, fieldnames=self.fields).writeheader()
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
