"""Training loggers: CSV (default, always on), wandb (``logger=wandb``; offline without a network).

With ``logger=wandb`` a run logs every ``progress.csv`` row as scalars (step = frames), each
validation as ``validation/<key>`` scalars, the whole ``validation.csv`` as the table
``validation_table`` when it closes, and one validation episode as the GIF video ``episode``
(rendered by :mod:`shepherd.viz` with Pillow: no ffmpeg needed).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from shepherd.policy_io import write_atomic


class CSVLogger:
    """Appends one row per log call to the CSV file ``path``; new keys widen the header.

    Rows are streamed to disk, not kept in memory (the paper presets log millions of iterations);
    the file is rewritten only when a new column appears.
    """

    wants_video = False  # whether log_video is worth rendering an episode for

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
            text = io.StringIO(newline="")
            w = csv.DictWriter(text, fieldnames=self.fields)
            w.writeheader()
            w.writerows(old)
            write_atomic(self.path, lambda f: f.write(text.getvalue().encode()))
        elif new:
            self.fields += new
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, fieldnames=self.fields).writeheader()
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields).writerow(row)

    def log_validation(self, row: dict[str, Any]) -> None:
        """One validation (a ``validation.csv`` row, written by the trainer); only wandb shows it too."""

    def log_video(self, path: Path, step: int) -> None:
        pass

    def close(self) -> None:
        pass


class WandbLogger(CSVLogger):
    """CSV plus wandb. ``mode`` defaults to ``WANDB_MODE`` or ``offline``, so no network is needed."""

    wants_video = True

    def __init__(self, run_dir: Path, config: dict, project: str = "shepherd", name: str | None = None,
                 mode: str | None = None, group: str | None = None):
        super().__init__(Path(run_dir) / "progress.csv")
        import wandb

        self._wandb = wandb
        self._step = 0  # wandb drops rows logged at a step below the last one
        self.run = wandb.init(project=project, name=name, group=group, config=config, dir=str(run_dir),
                              mode=mode or os.environ.get("WANDB_MODE", "offline"), reinit="finish_previous")

    def _log(self, data: dict[str, Any], step: int) -> None:
        self._step = max(self._step, int(step))
        self.run.log(data, step=self._step)

    def log(self, metrics: dict[str, Any]) -> None:
        super().log(metrics)
        self._log({k: v for k, v in metrics.items() if v is not None}, int(metrics.get("frames", 0)))

    def log_validation(self, row: dict[str, Any]) -> None:
        self._log({f"validation/{k}": v for k, v in row.items() if v is not None and k != "frames"},
                  int(row["frames"]))

    def log_video(self, path: Path, step: int) -> None:
        self._log({"episode": self._wandb.Video(str(path), format="gif")}, step)

    def log_validation_table(self) -> None:
        """``validation.csv`` (every validation of the run, resumed parts included) as one wandb table."""
        path = self.path.parent / "validation.csv"
        if not path.exists():
            return
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) > 1:
            data = [[_number(v) for v in r] for r in rows[1:]]
            self._log({"validation_table": self._wandb.Table(columns=rows[0], data=data)}, self._step)

    def log_episode(self, controller, scenario, seed: int, step: int) -> None:
        """Render one validation episode of ``controller`` to ``episode.gif`` and log it as a video."""
        from shepherd.experiment.evaluation import evaluate_controller
        from shepherd.viz.render import write_animation

        ex = evaluate_controller(controller, scenario, 1, seed, progress=False).example
        path = write_animation(self.path.parent / "episode.gif", ex["herders"], ex["targets"], ex["centers"],
                               scenario.goal_radius, dt=float(ex["dt"]))
        self.log_video(path, step)

    def close(self) -> None:
        self.log_validation_table()
        self.run.finish()


def _number(text: str) -> float | int | None:
    """A CSV cell back as a number (empty: None)."""
    if text == "":
        return None
    try:
        return int(text)
    except ValueError:
        return float(text)


def make_logger(cfg: DictConfig, run_dir: Path, name: str) -> CSVLogger:
    """The ``logger`` config group's logger for a run in ``run_dir`` (``progress.csv`` either way)."""
    if cfg.logger.name == "wandb":
        from shepherd.experiment.run_info import json_safe

        return WandbLogger(run_dir, json_safe(OmegaConf.to_container(cfg, resolve=True)), name=name,
                           mode=cfg.logger.get("mode"), project=cfg.logger.get("project", "shepherd"))
    return CSVLogger(Path(run_dir) / "progress.csv")
