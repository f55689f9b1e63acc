"""Every command in README.md's fenced ``bash`` blocks is one the project accepts.

The blocks are parsed here, so a command added to the README is covered without editing this file:
backslash continuations are joined, comments dropped, ``a && b`` split, placeholders such as
``<run dir>`` replaced by a path-like word. Then:

- ``python train.py ...`` and ``python evaluate.py ...``: the overrides compose with Hydra, as the
  script composes them (its own ``hydra.*`` config included: launchers, run directories); a ``-m``
  sweep composes every one of its jobs (``algo=ppo,dqn seed=0,1,2`` is six). Each composed config then
  passes the checks the job makes before it starts: the scenario of ``level`` and ``env`` (and
  ``eval_env``), the algorithm against the level's family (``train.py``), the evaluation counts and
  every controller name (``evaluate.py``).
- any other ``python`` command names a script that exists or a module that can be imported.
"""

from __future__ import annotations

import importlib.util
import itertools
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
SCRIPTS = {"train.py": "train", "evaluate.py": "evaluate"}


def fenced_commands(markdown: str) -> list[list[str]]:
    """The commands of every fenced bash block of ``markdown``, each as its argv."""
    commands = []
    for block in re.findall(r"^```(?:bash|sh|shell|console)[ \t]*\n(.*?)^```", markdown, flags=re.DOTALL | re.MULTILINE):
        for line in block.replace("\\\n", " ").splitlines():
            line = re.sub(r"<[^<>\n]*>", "placeholder", line)  # <run dir>, <partition>
            argv: list[str] = []
            for token in [*shlex.split(line, comments=True), "&&"]:
                if token in ("&&", "||", ";"):
                    if argv:
                        commands.append(argv)
                    argv = []
                else:
                    argv.append(token)
    return commands


def python_commands() -> list[list[str]]:
    return [argv[1:] for argv in fenced_commands((ROOT / "README.md").read_text())
            if argv[0] in ("python", "python3")]


def _id(args: list[str]) -> str:
    return " ".join(args)[:80]


def sweep_jobs(overrides: list[str]) -> list[list[str]]:
    """Hydra's own parse of a ``-m`` command line: one override list per job of the sweep."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    choices = [[f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()] if o.is_sweep_override()
               else [o.input_line] for o in parsed]
    return [list(job) for job in itertools.product(*choices)]


def compose_as_the_script(config: str, overrides: list[str]):
    import hydra
    from hydra.core.global_hydra import GlobalHydra

    from shepherd.experiment.hydra_setup import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    try:
        with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return hydra.compose(config, overrides=overrides, return_hydra_config=True)
    finally:
        GlobalHydra.instance().clear()


def check_job(script: str, cfg) -> None:
    """What ``train.py``/``evaluate.py`` check before running, short of loading policy files."""
    from shepherd.config import build_goal, build_scenario, validate_evaluation
    from shepherd.controllers import CONTROLLERS
    from shepherd.envs import get_level
    from shepherd.experiment.builders import algo_config
    from shepherd.experiment.evaluate_job import controller_configs

    get_level(cfg.level.name)
    build_scenario(cfg.level, cfg.env)
    build_goal(cfg.env)
    if script == "train.py":
        build_scenario(cfg.level, cfg.eval_env, "eval_env")
        algo_config(cfg)
    else:
        validate_evaluation(cfg)
        names = [values["name"] for _, values in controller_configs(cfg).values()]
        assert names and set(names) <= set(CONTROLLERS), names


def test_the_readme_has_the_commands_this_file_checks() -> None:
    commands = python_commands()
    scripts = [args[0] for args in commands]
    assert ["evaluate.py"] in commands, "the main job, python evaluate.py, is gone from the README's blocks"
    assert scripts.count("train.py") >= 5 and scripts.count("evaluate.py") >= 10, scripts
    assert any(args[:2] == ["train.py", "-m"] for args in commands), "no sweep left to expand"


def test_the_parser_reads_continuations_chains_comments_and_placeholders() -> None:
    text = ("intro\n```bash\n# a comment\npip install x && python evaluate.py a=1   # why\n"
            "python train.py -m hydra/launcher=slurm p=<partition> \\\n    algo=ppo,dqn seed=0,1\n```\n"
            "```python\npython evaluate.py not=this\n```\n")
    assert fenced_commands(text) == [["pip", "install", "x"], ["python", "evaluate.py", "a=1"],
                                     ["python", "train.py", "-m", "hydra/launcher=slurm", "p=placeholder",
                                      "algo=ppo,dqn", "seed=0,1"]]
    assert sweep_jobs(["algo=ppo,dqn", "seed=0,1", "compare=[a,b]"]) == [
        ["algo=ppo", "seed=0", "compare=[a,b]"], ["algo=ppo", "seed=1", "compare=[a,b]"],
        ["algo=dqn", "seed=0", "compare=[a,b]"], ["algo=dqn", "seed=1", "compare=[a,b]"]]


@pytest.mark.parametrize("args", [a for a in python_commands() if a[0] in SCRIPTS], ids=_id)
def test_every_readme_command_composes(args: list[str]) -> None:
    script, overrides = args[0], args[1:]
    sweep = "-m" in overrides or "--multirun" in overrides
    overrides = [o for o in overrides if o not in ("-m", "--multirun")]
    assert all(not o.startswith("-") for o in overrides), f"an option Hydra's compose cannot check: {overrides}"
    jobs = sweep_jobs(overrides) if sweep else [overrides]
    for job in jobs:
        check_job(script, compose_as_the_script(SCRIPTS[script], job))


@pytest.mark.parametrize("args", [a for a in python_commands() if a[0] not in SCRIPTS], ids=_id)
def test_every_other_readme_python_command_names_something_that_exists(args: list[str]) -> None:
    if args[0] == "-m":
        assert importlib.util.find_spec(args[1]) is not None, f"python -m {args[1]}: no such module"
    else:
        assert (ROOT / args[0]).is_file(), f"python {args[0]}: no such script"
