"""``reproduce.py``'s Hydra job (one experiment of the sweep) and the callback that writes the report.

``python reproduce.py`` is a Hydra multirun over ``experiment=glob(*)``: each experiment is one
job of the launcher (joblib here, two at a time; submitit on a SLURM cluster), and when the sweep
ends :class:`ReportCallback` writes ``report.md`` beside the results and prints the summary.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.policy_io import in_pretrained, unwritable_reason, write_text
from shepherd.suite.render import load_results, report
from shepherd.suite.runner import finished, run_experiment, write_failure
from shepherd.suite.spec import TIERS, Experiment, parse

REPO = Path(__file__).resolve().parents[2]
EXPERIMENTS = REPO / "conf" / "suite" / "experiment"


def load_specs(names: list[str] | None = None) -> dict[str, Experiment]:
    """The experiments of ``conf/suite/experiment/`` (all, or ``names``), in their ``order``."""
    paths = sorted(EXPERIMENTS.glob("*.yaml"))
    specs = {p.stem: parse(p.stem, OmegaConf.load(p)) for p in paths}
    specs = dict(sorted(specs.items(), key=lambda kv: (kv[1].order, kv[0])))
    return specs if names is None else {n: s for n, s in specs.items() if n in names}


def _slug(controller: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(controller).removesuffix(".pt"))[-60:]


def results_dir(cfg: DictConfig) -> Path:
    """Where this tier's JSON goes: ``results/paper`` (committed) for the paper tier of the
    project's own controllers, else under ``outputs/reproduce``; ``results_dir=`` overrides."""
    if cfg.get("results_dir"):
        return Path(cfg.results_dir).resolve()
    if cfg.controller is None:
        return REPO / "results" / "paper" if cfg.tier == "paper" else REPO / "outputs" / "reproduce" / cfg.tier
    return REPO / "outputs" / "reproduce" / f"{cfg.tier}-{_slug(str(cfg.controller))}"


def check(cfg: DictConfig) -> None:
    if cfg.tier not in TIERS:
        raise ConfigError(f"tier={cfg.tier!r} is out of range: allowed one of {list(TIERS)}")
    workers = cfg.get("workers")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"workers={workers!r} is out of range: allowed an integer >= 1 or null")


def command(cfg: DictConfig, name: str) -> str:
    parts = ["python reproduce.py", f"tier={cfg.tier}", f"experiment={name}"]
    if cfg.controller is not None:
        parts.append(f"controller={cfg.controller}")
    return " ".join(parts)


def run(cfg: DictConfig, out_dir: Path) -> None:
    """One experiment: skipped when its optional extra is missing, not rerun when its result exists;
    where only some controllers changed, only those are evaluated again (``rerun=true``: all)."""
    check(cfg)
    name = HydraConfig.get().runtime.choices["experiment"]
    spec = parse(name, cfg.experiment)
    result = results_dir(cfg) / f"{name}.json"
    say = lambda msg: print(f"[{name}] {msg}", flush=True)
    missing = spec.missing_requirement()
    if missing:
        say(f"skipped: needs an optional extra ({missing})")
        return
    if cfg.controller is not None and not spec.replaceable:
        say(f"skipped: it measures the project's own presets, not controller={cfg.controller}")
        return
    if not cfg.rerun and finished(result, spec, cfg.tier, cfg.controller):
        say(f"finished already: {result.relative_to(REPO) if result.is_relative_to(REPO) else result}")
        return
    start = time.perf_counter()
    say(f"started ({spec.kind}, {spec.episodes[cfg.tier]} episodes x {len(spec.seeds)} seed(s))")
    work = Path(out_dir) / "runs"
    try:
        data = run_experiment(spec, cfg.tier, work, result, controller=cfg.controller, workers=cfg.workers,
                              command=command(cfg, name), progress=say, reuse=not cfg.rerun)
    except RuntimeError as err:  # one failed program: recorded for the report, and the sweep goes on
        say(f"FAILED after {time.perf_counter() - start:.0f} s: {err}")
        write_failure(spec, cfg.tier, result, cfg.controller, str(err), command(cfg, name))
        return
    say(f"done in {time.perf_counter() - start:.0f} s: {data['status']}")


def _unwritable(directory: Path) -> str | None:
    """Why ``directory`` cannot be created and written, or None."""
    if in_pretrained(directory):
        return "it is under shepherd/pretrained, which holds the shipped policies"
    return unwritable_reason(directory)


class ReportCallback(Callback):
    """Before the sweep: the sweep and results directories must be writable (one line, exit 2).
    After it: ``report.md`` in the results directory, and its summary on stdout."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        for key, directory in (("hydra.sweep.dir", Path(config.hydra.sweep.dir)),
                               ("results_dir", results_dir(config))):
            reason = _unwritable(directory)
            if reason is not None:
                print(f"output error: {key}={str(directory)!r} cannot be created ({reason}): "
                      "allowed a writable directory", file=sys.stderr)
                raise SystemExit(2)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            check(config)
        except ConfigError:
            return  # the jobs said so already
        directory = results_dir(config)
        results = load_results(directory)
        choice = config.hydra.overrides.task
        picked = [o.split("=", 1)[1] for o in choice if o.startswith("experiment=")]
        names = None if not picked or "glob" in picked[0] else picked[0].split(",")
        specs = load_specs(names)
        results = {n: d for n, d in results.items() if n in specs}
        text = report(results, specs, str(config.tier), config.controller)
        directory.mkdir(parents=True, exist_ok=True)
        write_text(directory / "report.md", text + "\n")
        summary = text.split("\n## ", 1)[0]
        print(f"\n{summary}\nreport: {directory / 'report.md'}", flush=True)
