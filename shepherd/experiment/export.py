"""Policy files from a training run: what ``train.py`` writes as ``policy.pt``, and the command
that re-creates a shipped policy from its run directory.

    python -m shepherd.experiment.export RUN_DIR --out PATH [--which final|best] [--episodes N]

``--which final`` (default) rebuilds the learner from ``RUN_DIR/checkpoint.pt`` (the state at the
end of training), validates it on the run's own validation protocol (``validation.seed``,
``--episodes``, default ``validation.final_episodes``) and writes ``PATH`` and ``PATH.json``;
``--which best`` copies the run's ``policy.pt`` (the best validated policy) with its JSON.
Writing under ``shepherd/pretrained`` needs ``--overwrite-shipped``. A ``RUN_DIR`` that is not a
training run, a bad ``--episodes`` or a refused ``--out`` is one line on stderr and exit status 2,
before anything is computed or written (docs/errors.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.experiment.builders import TrainingSetup, build_training, heuristic_in_loop, validation_controller
from shepherd.experiment.hydra_setup import OneLineParser, one_line_errors, unwritable_reason
from shepherd.experiment.run_info import json_safe, run_info
from shepherd.policy_io import (driving_from_blob, load_torch, refuse_shipped, save_driving_policy, save_hierarchy,
                                save_torch, write_json)


def export_policy(setup: TrainingSetup, cfg: DictConfig, path: Path, counters: dict[str, Any],
                  metrics: dict[str, Any] | None, *, overwrite_shipped: bool = False, **extra: Any) -> Path:
    """Write the learner's deployment policy to ``path`` and its record to ``path.json``."""
    learner, a = setup.learner, setup.algo_cfg
    meta: dict[str, Any] = {"algo": a.name, "preset": a.preset, "arch": learner.policy_arch(),
                            "heuristic_free": heuristic_in_loop(a, setup.scenario.n_targets) is None}
    if setup.family == "selection":
        blob = load_torch(setup.driver_path)
        driving_from_blob(blob)  # fails loudly now rather than at evaluation time
        save_hierarchy(learner.deployment_policy(), learner.policy_arch(), blob, path,
                       overwrite_shipped=overwrite_shipped)
        meta["driver"] = str(a.driver)
    else:
        save_driving_policy(learner.deployment_policy(), learner.policy_arch(), path,
                            overwrite_shipped=overwrite_shipped)
    meta.update({"frames": counters["frames"], "wall_time_s": counters["wall_time_s"], "seed": int(cfg.seed),
                 "validation": metrics, **{k: v for k, v in run_info(cfg).items() if k != "config"}, **extra})
    write_json(Path(path).with_suffix(".json"), json_safe(meta), overwrite_shipped=overwrite_shipped)
    return Path(path)


def export_run(run_dir: Path, out: Path, which: str = "final", episodes: int | None = None,
               overwrite_shipped: bool = False) -> dict[str, Any]:
    """Re-create a policy file from a training run directory (see the module docstring)."""
    from shepherd.experiment import checkpoint
    from shepherd.experiment.validation import Validator
    from shepherd.config import build_goal

    run_dir = Path(run_dir)
    check_export(run_dir, Path(out), which, episodes, overwrite_shipped)
    training_command = json.loads((run_dir / "run_info.json").read_text()).get("command")
    if which == "best":
        blob = load_torch(run_dir / "policy.pt", key="RUN_DIR")
        save_torch(blob, out, overwrite_shipped=overwrite_shipped)
        meta = json.loads((run_dir / "policy.json").read_text())
        meta.update(export_command=run_info(OmegaConf.create({}))["command"], training_command=training_command)
        write_json(Path(out).with_suffix(".json"), meta, overwrite_shipped=overwrite_shipped)
        return meta
    cfg = checkpoint.resume_config(str(run_dir), OmegaConf.create({}))
    state = checkpoint.load(run_dir / checkpoint.NAME)
    setup = build_training(cfg)
    setup.learner.load_state_dict(state["algo"])
    v = cfg.validation
    validator = Validator(v, setup.val_scenario, build_goal(cfg.eval_env), str(cfg.device), bool(cfg.eval_env.compile))
    metrics = validator.run(validation_controller(setup), int(episodes or v.final_episodes), setup.algo_cfg.name)
    export_policy(setup, cfg, out, state["counters"], metrics, overwrite_shipped=overwrite_shipped,
                  training_command=training_command)
    return json.loads(Path(out).with_suffix(".json").read_text())


def check_export(run_dir: Path, out: Path, which: str, episodes: int | None, overwrite_shipped: bool) -> None:
    """Raise :class:`ConfigError` (or the guard's ``ShippedWriteError``) for arguments that
    :func:`export_run` cannot use, before it computes or writes anything."""
    refuse_shipped(out, overwrite_shipped)
    refuse_shipped(out.with_suffix(".json"), overwrite_shipped)
    reason = unwritable_reason(out.parent)
    if reason is not None:
        raise ConfigError(f"--out={str(out)!r} cannot be written ({reason}): allowed a path in a writable directory")
    if which not in ("final", "best"):
        raise ConfigError(f"--which={which!r} is unknown: allowed 'final' or 'best'")
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ConfigError(f"--episodes={episodes!r} is out of range: allowed an integer >= 1")
    need = "policy.pt" if which == "best" else "checkpoint.pt"
    missing = [name for name in ("run_info.json", need) if not (run_dir / name).is_file()]
    if missing:
        raise ConfigError(f"RUN_DIR={str(run_dir)!r} holds no {' or '.join(missing)}: allowed the directory of a "
                          f"train.py run (its hydra.run.dir)")


def parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="python -m shepherd.experiment.export",
                       description="Re-create a policy file from a train.py run directory.")
    ap.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    ap.add_argument("--out", type=Path, required=True, help="the .pt to write (its .json goes beside it)")
    ap.add_argument("--which", choices=("final", "best"), default="final")
    ap.add_argument("--episodes", type=int, default=None, help="validation episodes (final only)")
    ap.add_argument("--overwrite-shipped", action="store_true", help="allow writing under shepherd/pretrained")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    with one_line_errors(f"--out={str(args.out)!r}"):
        meta = export_run(args.run_dir, args.out, args.which, args.episodes, args.overwrite_shipped)
    val = meta.get("validation") or {}
    print(f"wrote {args.out}: {meta['algo']} ({meta['preset']}), {meta['frames']:,} frames; validation "
          f"{100 * val.get('success_rate', float('nan')):.1f}% of {val.get('episodes')} episodes")


if __name__ == "__main__":
    main()
