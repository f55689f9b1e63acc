"""Everything Hydra must know before ``train.py`` or ``evaluate.py`` composes a config: the
top-level schemas, every registered algorithm (``algo/<name>``) and controller schema
(``controller_schema/<schema>``, under the presets of conf/controller/); and the one-line answer to a bad input that those scripts and every
``python -m`` entry point give (:func:`one_line_errors`, :class:`OneLineParser`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from hydra.core.config_store import ConfigStore
from hydra.experimental.callback import Callback
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

import shepherd.controllers  # noqa: F401  (registers controller_schema/<schema>)
from shepherd.config import ConfigError, EvaluateConfig, TrainConfig
from shepherd.policy_io import PolicyFileError, ShippedWriteError, WriteError, in_pretrained, unwritable_reason


def register_configs(algorithms: bool = True) -> None:
    """Store the schemas of ``conf/``. ``algorithms``: also every algorithm's ``algo/<name>``, which
    imports TorchRL (seconds); ``evaluate.py`` composes none and passes False."""
    if algorithms:
        import shepherd.algorithms  # noqa: F401  (registers algo/<name>)
    cs = ConfigStore.instance()
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(name="train_schema", node=TrainConfig)


def run_job(job: Callable[[DictConfig, Path], Any], cfg: DictConfig, run_dir: Path | None = None) -> None:
    """Run ``job(cfg, run_dir)`` (default: Hydra's output directory). A bad input is one line on
    stderr and exit status 2 (a bad value, not a crash); anything else keeps its traceback.

    Bad inputs are the types :func:`one_line_errors` answers.
    """
    dir_key = "hydra.run.dir"
    if run_dir is None:
        hydra_cfg = HydraConfig.get()
        run_dir = Path(hydra_cfg.runtime.output_dir)
        if hydra_cfg.mode.name == "MULTIRUN":
            dir_key = "hydra.sweep.dir"
    with one_line_errors(f"{dir_key}={str(run_dir)!r}"):
        job(cfg, Path(run_dir))


@contextmanager
def one_line_errors(output: str) -> Iterator[None]:
    """A bad input raised in the block is one line on stderr and exit status 2 (a bad value, not a
    crash); anything else keeps its traceback. ``output`` names where the command writes, as
    ``key='value'`` (``hydra.run.dir='outputs/...'``, ``--out='x.pt'``).

    Bad inputs are exactly these types, each raised where the message can name the key:
    :class:`ConfigError` (a config value or argument), :class:`PolicyFileError` (a file a key
    names, raised at load by :mod:`shepherd.policy_io`), :class:`ShippedWriteError` (a write under
    ``shepherd/pretrained`` without ``--overwrite-shipped``, refused before anything is written) and
    :class:`WriteError` (an output file the OS refused to write; the file that was there is untouched).
    """
    try:
        yield
    except (ConfigError, PolicyFileError) as err:
        fail(f"config error: {err}")
    except ShippedWriteError as err:
        fail(f"output error: {output}: {err}")
    except WriteError as err:
        fail(f"output error: {output}: {err}: allowed a writable directory with free space")


def fail(message: str) -> NoReturn:
    """``message`` on stderr as one line, then exit status 2."""
    # one line, whatever the message quotes (a file name with a newline, an exception's text)
    print(" ".join(message.split("\n")), file=sys.stderr)
    sys.exit(2)


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors (a missing argument, a value of the wrong type, an unknown choice) are
    one line and exit status 2, like every bad input of the project: argparse's message, then the
    usage as what is allowed."""

    def error(self, message: str) -> NoReturn:
        usage = " ".join(self.format_usage().split()).removeprefix("usage: ")
        fail(f"argument error: {message}: allowed {usage}")


class OutputDirCheck(Callback):
    """Hydra callback (``hydra.callbacks.output_dir`` in conf/train.yaml and conf/evaluate.yaml): an
    output directory that cannot be created, or one under ``shepherd/pretrained`` (where no run may
    write), is one line and exit status 2 before Hydra writes anything there, not the traceback
    Hydra gives when its own ``mkdir`` fails."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check("hydra.run.dir", config.hydra.run.dir)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._check("hydra.sweep.dir", config.hydra.sweep.dir)

    @staticmethod
    def _check(key: str, directory: str) -> None:
        reason = unwritable_reason(Path(directory))
        if in_pretrained(Path(directory)):
            reason = "it is under shepherd/pretrained, which holds the shipped policies"
        if reason is not None:
            fail(f"output error: {key}={str(directory)!r} cannot be created ({reason}): allowed a writable directory")
