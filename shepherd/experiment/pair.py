"""One hierarchy file from a trained selector and another driver: the selection policy of one
file run over a driving policy of another, validated as ``train.py`` validates a selector.

    python -m shepherd.experiment.pair --selector NAME_OR_PT --driver NAME_OR_PT --out PATH
        [--episodes 1000] [--seed 1000] [--overwrite-shipped]

The selector's weights are copied unchanged; the driver file replaces the one stored with it. The
result is validated at N=2, M=5 (``level=selection``, the paper's protocol, a decision every
step) on validation physics and under ``env=robust``, each on ``--episodes`` episodes from
``--seed`` (train.py's held-out validation seed by default), and ``PATH.json`` records both with
the selector's own record (its training command first in ``made_by``), the driver's name and
this command. Writing under ``shepherd/pretrained`` needs ``--overwrite-shipped``. A file that is
not a hierarchy (``--selector``) or not a driver (``--driver``), a bad ``--episodes`` or a
refused ``--out`` is one line on stderr and exit status 2, before anything is computed or written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from shepherd.config import ConfigError
from shepherd.experiment.hydra_setup import OneLineParser, one_line_errors, unwritable_reason
from shepherd.experiment.run_info import json_safe, run_info
from shepherd.policy_io import (driving_from_blob, load_torch, refuse_shipped, resolve_policy, save_hierarchy,
                                selection_from_blob, write_json)

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
# what the record says of each validation: N=2, M=5 at the selection level, on these physics
SETTINGS = {"validation": "env=validation", "validation_robust": "env=robust"}


def _record(path: Path) -> dict[str, Any]:
    """The JSON beside a policy file ({} when there is none)."""
    sidecar = Path(path).with_suffix(".json")
    return json.loads(sidecar.read_text()) if sidecar.is_file() else {}


def _validate(selector, driver, env: str, episodes: int, seed: int) -> dict[str, Any]:
    """Metrics of the selector over ``driver`` on ``episodes`` seeded episodes of ``level=selection`` under ``env``."""
    import hydra
    from hydra.core.global_hydra import GlobalHydra

    from shepherd.config import build_goal, build_scenario
    from shepherd.controllers import HierarchicalController, SetHierarchicalController
    from shepherd.experiment.evaluation import cpu_cores, evaluate_controller
    from shepherd.experiment.hydra_setup import register_configs
    from shepherd.experiment.report import metrics_json

    register_configs()
    GlobalHydra.instance().clear()
    with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = hydra.compose("evaluate", overrides=["level=selection", env, "baseline=null"])
    scenario = build_scenario(cfg.level, cfg.env)
    cls = SetHierarchicalController if getattr(selector.net, "size_agnostic", False) else HierarchicalController
    controller = cls(scenario, selector, driver, decision_steps=1, name="pair")
    res = evaluate_controller(controller, scenario, episodes, seed, goal=build_goal(cfg.env), progress=False,
                              name="pair", workers=cpu_cores())
    return metrics_json(res)


def pair(selector: str, driver: str, out: Path, episodes: int = 1000, seed: int = 1000,
         overwrite_shipped: bool = False, command: str | None = None) -> dict[str, Any]:
    """Write ``out`` (and ``out.json``): the selector of hierarchy ``selector`` over the driver
    ``driver`` (shipped names or ``.pt`` paths), validated as the module docstring says.
    ``command``: the command line to record (default: this process's arguments)."""
    out = Path(out)
    refuse_shipped(out, overwrite_shipped)
    refuse_shipped(out.with_suffix(".json"), overwrite_shipped)
    reason = unwritable_reason(out.parent)
    if reason is not None:
        raise ConfigError(f"--out={str(out)!r} cannot be written ({reason}): allowed a path in a writable directory")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"--episodes={episodes!r} is out of range: allowed an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 2**32 - 1:
        raise ConfigError(f"--seed={seed!r} is out of range: allowed an integer in [0, {2**32 - 1}]")
    try:
        sel_path = resolve_policy(selector, key="--selector", prefix="selection_")
        drv_path = resolve_policy(driver, key="--driver", prefix="driving_")
    except FileNotFoundError as err:
        raise ConfigError(str(err)) from None
    sel_blob, drv_blob = load_torch(sel_path, key="--selector"), load_torch(drv_path, key="--driver")
    policy, _ = selection_from_blob(sel_blob, f"--selector={str(sel_path)!r}")
    driving = driving_from_blob(drv_blob, f"--driver={str(drv_path)!r}")
    if not getattr(policy.net, "size_agnostic", False) and (policy.n_herders, policy.n_targets) != (2, 5):
        raise ConfigError(f"--selector={str(sel_path)!r} holds a fixed-size selector for N={policy.n_herders}, "
                          f"M={policy.n_targets}, and pair validates at N=2, M=5: allowed a set-based selector or "
                          f"one trained for N=2, M=5")
    info = run_info(OmegaConf.create({}))  # the commit before this writes anything (a write would mark it dirty)
    validations = {key: _validate(policy, driving, env, episodes, seed) for key, env in SETTINGS.items()}
    save_hierarchy(policy, sel_blob["arch"], drv_blob, out, overwrite_shipped=overwrite_shipped)
    source, driver_record = _record(sel_path), _record(drv_path)
    command = command or _command_line(sys.argv[1:])
    # the selector's own training, as its record has it (over the driver it trained with)
    if "selector_training" in source:  # a paired file: its selector's own record
        training = source["selector_training"]
    else:
        training = {k: v for k, v in source.items() if k in ("frames", "wall_time_s", "seed", "warm_start", "driver")}
    meta = {k: v for k, v in source.items() if k in ("algo", "preset", "arch")}
    selector_name = sel_path.stem if sel_path.parent.name == "pretrained" else str(sel_path)
    made_by = source.get("made_by") or []
    if "selector_training" in source:  # a paired file re-paired: name the selector it holds (not the
        # file itself), and drop the pair command this one replaces from its recipe
        selector_name = source.get("selector", selector_name)
        made_by = [c for c in made_by if not c.startswith("python -m shepherd.experiment.pair ")]
    meta.update({
        "driver": drv_path.stem if drv_path.parent.name == "pretrained" else str(drv_path),
        "selector": selector_name,
        "selector_training": training,
        # heuristic-free only if no heuristic went into either part
        "heuristic_free": source.get("heuristic_free") is True and driver_record.get("heuristic_free") is True,
        "made_by": [*made_by, command],
        "driver_made_by": driver_record.get("made_by") or [],  # how the driver file itself was trained
        "git_commit": info["git_commit"], "started_utc": info["started_utc"], "versions": info["versions"],
        **validations,
        "validation_note": f"level=selection (N=2, M=5), seed {seed}, the paper's protocol: a decision every step, "
                           f"no herder separation and no preset's keys ('validation' on validation physics, "
                           f"'validation_robust' under env=robust); a preset deploying the file may differ",
    })
    write_json(out.with_suffix(".json"), json_safe(meta), overwrite_shipped=overwrite_shipped)
    return meta


def parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="python -m shepherd.experiment.pair",
                       description="Write a hierarchy file: one file's selector over another driver, validated.")
    ap.add_argument("--selector", required=True, help="a hierarchy .pt (train.py level=selection) or a shipped name")
    ap.add_argument("--driver", required=True, help="a driving .pt or a shipped name")
    ap.add_argument("--out", type=Path, required=True, help="the .pt to write (its .json goes beside it)")
    ap.add_argument("--episodes", type=int, default=1000, help="validation episodes per setting")
    ap.add_argument("--seed", type=int, default=1000, help="validation seed")
    ap.add_argument("--overwrite-shipped", action="store_true", help="allow writing under shepherd/pretrained")
    return ap


def _command_line(argv: list[str]) -> str:
    """The command that ran pair with arguments ``argv``, as its record names it."""
    return "python -m shepherd.experiment.pair " + " ".join(argv)


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    with one_line_errors(f"--out={str(args.out)!r}"):
        meta = pair(args.selector, args.driver, args.out, args.episodes, args.seed, args.overwrite_shipped,
                    command=_command_line(sys.argv[1:] if argv is None else argv))
    for key in SETTINGS:
        v = meta[key]
        print(f"{key}: {100 * v['success_rate']:.1f}% of {v['episodes']} episodes, "
              f"t* median {v['settling_time']['median']:.2f} s, d_f median {v['path_length_final']['median']:.1f} m")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
