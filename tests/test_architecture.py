"""The layout docs/architecture.md promises: rooms that import only downwards, extension points
that work as documented (a toy controller and a toy level through evaluate.py and train.py),
and shipped policies whose recorded commands exist and compose today."""

from __future__ import annotations

import ast
import dataclasses
import json
import shlex
from pathlib import Path

import pytest
import torch

import shepherd
from shepherd.physics.simulator import ScenarioParams

PACKAGE = Path(shepherd.__file__).resolve().parent
REPO = PACKAGE.parent

# docs/architecture.md, "The rooms": a module may import its own room and rooms of lower rank only
RANKS = {"physics": 0, "viz": 0, "metrics": 1, "models": 1, "config": 1, "policy_io": 2, "tasks": 2,
         "controllers": 3, "envs": 4, "algorithms": 5, "experiment": 6, "robotarium": 7, "suite": 8}


def room_of(module: str) -> str | None:
    """``shepherd.envs.levels`` -> ``envs``; None for modules outside the package."""
    parts = module.split(".")
    return parts[1] if parts[0] == "shepherd" and len(parts) > 1 else None


def shepherd_imports(path: Path) -> list[tuple[int, str]]:
    """Every ``shepherd.*`` module imported anywhere in ``path`` (function-local imports too)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("shepherd")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("shepherd"):
            out.append((node.lineno, node.module))
    return out


def test_every_room_has_a_rank():
    rooms = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
             if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())) and p.name != "__init__.py"}
    assert rooms - {"pretrained"} == set(RANKS), "a new room needs a rank here and in docs/architecture.md"


def test_no_import_goes_from_a_lower_room_to_a_higher_one():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = room_of("shepherd." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts))
        if here not in RANKS:
            continue
        for line, module in shepherd_imports(path):
            there = room_of(module)
            if there is not None and there != here and RANKS[there] >= RANKS[here]:
                upward.append(f"{path.relative_to(REPO)}:{line} ({here}, rank {RANKS[here]}) imports {module} "
                              f"({there}, rank {RANKS[there]})")
    assert not upward, "\n".join(upward)


def test_the_import_check_catches_an_upward_import(tmp_path):
    """The checker itself: a physics module importing the envs would be reported."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from shepherd.envs import ShepherdEnv\n")
    assert [room_of(m) for _, m in shepherd_imports(bad)] == ["envs"]


def test_physics_and_tasks_import_no_rl_library():
    for room in ("physics", "tasks"):
        for path in (PACKAGE / room).rglob("*.py"):
            tree = ast.parse(path.read_text())
            names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
            assert not [m for m in names if m.split(".")[0] in ("torchrl", "tensordict", "pettingzoo", "hydra")], path


# ---------------------------------------------------------------------------- extension recipes
@dataclasses.dataclass(frozen=True)
class ToyParams:
    """docs/architecture.md "Add a controller": the parameters (and their only defaults)."""

    speed: float = 6.0  # m/s


def test_recipe_add_a_controller_runs_through_evaluate(compose, tmp_path):
    from hydra.core.config_store import ConfigStore
    from hydra.errors import ConfigCompositionException

    from shepherd.controllers import CONTROLLERS, Controller, register_controller
    from shepherd.experiment.evaluate_job import run

    class ToyController(Controller):
        """Every herder runs straight at the farthest target (a velocity of ``speed``)."""

        name = "toy"

        def __init__(self, scenario: ScenarioParams, params: ToyParams):
            self.scenario, self.params = scenario, params

        def act(self, herders, targets, center, td):
            far = targets.norm(dim=-1).argmax(dim=-1, keepdim=True).expand(-1, herders.shape[1])  # [B, N]
            chased = targets.gather(1, far.unsqueeze(-1).expand(*far.shape, 2))
            step = chased - herders
            return self.params.speed * step / step.norm(dim=-1, keepdim=True).clamp_min(1e-9), far

    register_controller("toy", ToyController, ToyParams)
    try:
        cfg = compose("evaluate", ["controller=toy", "controller.speed=3.0", "baseline.decision_interval=0.5",
                                   "episodes=4", "level.horizon=2.0", "video=false", "plots=false", "progress=false"])
        assert cfg.baseline.name == "p2p" and cfg.baseline.decision_interval == 0.5  # composed through Hydra
        results = run(cfg, tmp_path)
        assert [r.name for r in results] == ["toy", "p2p"]
        assert (tmp_path / "toy" / "episodes.csv").read_text().count("\n") == 5  # header + 4 episodes
        with pytest.raises(ConfigCompositionException, match=r"controller\.sped") as bad:
            compose("evaluate", ["controller=toy", "controller.sped=3.0"])
        assert "not in 'ToyParamsConfig'" in str(bad.value.__cause__)  # Hydra checks the registered schema
    finally:
        from shepherd.controllers import SCHEMAS

        CONTROLLERS.pop("toy")
        SCHEMAS.pop("toy")
        ConfigStore.instance().repo["controller"].pop("toy.yaml")
        ConfigStore.instance().repo["controller_schema"].pop("toy.yaml")
    assert "toy.yaml" not in ConfigStore.instance().repo["controller"]
    assert "toy.yaml" not in ConfigStore.instance().repo["controller_schema"]


def test_recipe_add_a_level_trains_and_evaluates(compose, tmp_path):
    from hydra.core.config_store import ConfigStore

    from shepherd.config import LevelConfig
    from shepherd.envs import LEVELS, Level, ShepherdEnv, register_level
    from shepherd.experiment.evaluate_job import run as evaluate
    from shepherd.experiment.train_job import run as train
    from shepherd.tasks import HerdingTask, goal_frame

    class NearestTargetTask(HerdingTask):
        """One herder, several targets; the herder observes ``[H, T_nearest]`` (the driver's input)."""

        name = "nearest"

        def __init__(self, scenario, reward=None):
            super().__init__(scenario, reward)
            self.observation_dim = 4

        def observe(self, sim):
            h, t = goal_frame(sim)
            nearest = (t - h).norm(dim=-1).argmin(dim=-1)
            return torch.cat([h, t[torch.arange(t.shape[0]), nearest].unsqueeze(1)], dim=-1)

    register_level(Level("nearest", "driving", lambda scenario, reward, options: NearestTargetTask(scenario, reward),
                         eval_task=NearestTargetTask))
    ConfigStore.instance().store(group="level", name="nearest",
                                 node=LevelConfig(name="nearest", n_herders=1, n_targets=3, horizon=2.0))
    try:
        env = ShepherdEnv(ScenarioParams(n_herders=1, n_targets=3), 2, task=NearestTargetTask(ScenarioParams(1, 3)))
        assert env.reset()["herders", "observation"].shape == (2, 1, 4)
        small = ["algo.num_envs=8", "algo.rollout_steps=8", "algo.total_frames=128", "algo.minibatch_size=64",
                 "validation.episodes=2", "validation.final_episodes=2", "progress=false"]
        summary = train(compose("train", ["level=nearest", "algo=ppo", *small]), tmp_path / "train")
        assert summary["frames"] == 128 and (tmp_path / "train" / "policy.pt").exists()
        cfg = compose("evaluate", ["level=nearest", "controller=ppo",
                                   f"controller.checkpoint={tmp_path / 'train' / 'policy.pt'}", "episodes=3",
                                   "video=false", "plots=false", "progress=false"])
        assert [r.summary["episodes"] for r in evaluate(cfg, tmp_path / "eval")] == [3, 3]
    finally:
        LEVELS.pop("nearest")
        ConfigStore.instance().repo["level"].pop("nearest.yaml")


# ---------------------------------------------------------------------------- shipped policies
SHIPPED = sorted((PACKAGE / "pretrained").glob("*.json"))


@pytest.mark.parametrize("meta_path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_policy_names_commands_that_exist_and_compose(meta_path, compose):
    from shepherd.experiment import export, imitation, pair
    from shepherd.experiment.builders import algo_config

    meta = json.loads(meta_path.read_text())
    assert meta_path.with_suffix(".pt").exists()
    commands = meta["made_by"]
    assert commands and isinstance(commands, list)
    for command in commands:
        argv = shlex.split(command)
        assert argv[0] == "python", command
        if argv[1] == "train.py" and argv[2].startswith("resume="):  # continues an earlier command's run dir
            assert any(f"hydra.run.dir={argv[2].removeprefix('resume=')}" in c for c in commands), command
        elif argv[1] == "train.py":
            overrides = [a for a in argv[2:] if not a.startswith("hydra.")]
            cfg = compose("train", overrides)
            algo_config(cfg)  # the algorithm accepts every key
            assert cfg.algo.name == meta["algo"] and cfg.algo.preset == meta["preset"], command
            if "hidden" in meta.get("arch", {}) and "hidden" in cfg.algo:  # defaults move on; the command pins
                key = "set_hidden" if meta["arch"].get("network") == "set" else "hidden"  # a set selector's score MLP
                assert list(cfg.algo[key]) == meta["arch"]["hidden"], command
        elif argv[1:3] == ["-m", "shepherd.experiment.export"]:
            args = export.parser().parse_args(argv[3:])
            # this file, or, in a recipe that pairs it with another driver, the selector file pair reads
            pairs = [pair.parser().parse_args(shlex.split(c)[3:]) for c in commands if "shepherd.experiment.pair" in c]
            wanted = {Path("shepherd/pretrained") / meta_path.with_suffix(".pt").name,
                      *(Path("shepherd/pretrained") / f"{p.selector}.pt" for p in pairs)}
            assert args.out in wanted, command
        elif argv[1:3] == ["-m", "shepherd.experiment.imitation"]:
            assert imitation.parser().parse_args(argv[3:]).out == str(meta_path.with_suffix(".pt").relative_to(REPO))
        elif argv[1:3] == ["-m", "shepherd.experiment.pair"]:
            _check_pair_command(pair.parser().parse_args(argv[3:]), meta_path, meta, commands, command)
        else:
            pytest.fail(f"{meta_path.name}: unknown command {command!r}")
    assert "scratch/" not in meta_path.read_text()


def _check_pair_command(args, meta_path: Path, meta: dict, commands: list[str], command: str) -> None:
    """``python -m shepherd.experiment.pair``: it writes this shipped file (on purpose), from shipped
    files the record names, and the file holds that selector's weights over that driver; the
    selector's own training command comes before it."""
    from shepherd.policy_io import load_driving_policy, load_hierarchy, resolve_policy

    here = meta_path.with_suffix(".pt")
    assert args.out == Path("shepherd/pretrained") / here.name and args.overwrite_shipped, command
    assert args.episodes >= 1, command
    trained = [c for c in commands[:-1] if c.startswith("python train.py")]
    run_policy = f"{trained[-1].split('hydra.run.dir=')[1].split()[0]}/policy.pt" if trained else None
    # re-paired in place (--selector names this very file): the record names the selector it held
    repaired = args.selector == here.stem and meta["selector"] == run_policy
    if trained and (args.selector == run_policy or repaired):
        # a recipe that pairs the selector its own training run wrote (not a shipped file): that run's
        # command comes right before the pair, and the file holds the shipped driver it names
        assert commands.index(command) == len(commands) - 1 and commands[-2] == trained[-1], command
        assert meta["selector"] == run_policy and meta["driver"] == args.driver, command
        driver = load_driving_policy(resolve_policy(args.driver, key="--driver", prefix="driving_")).state_dict()
        paired_driver = load_hierarchy(here)[1].state_dict()
        assert all(torch.equal(paired_driver[k], v) for k, v in driver.items()), command
        return
    selector_path = resolve_policy(args.selector, key="--selector", prefix="selection_")
    driver_path = resolve_policy(args.driver, key="--driver", prefix="driving_")
    assert selector_path.parent == driver_path.parent == here.parent, command  # shipped names, not run dirs
    assert (selector_path.stem, driver_path.stem) == (meta["selector"], meta["driver"]), command
    assert selector_path != here, command
    source_meta = json.loads(selector_path.with_suffix(".json").read_text())
    assert commands.index(command) == len(commands) - 1 and commands[:-1] == source_meta["made_by"], command
    assert meta["selector_training"]["frames"] == source_meta["frames"], command
    assert meta["selector_training"]["driver"] == source_meta["driver"], command
    paired, paired_driver = load_hierarchy(here)
    source = load_hierarchy(selector_path)[0].state_dict()
    assert paired.state_dict().keys() == source.keys(), command
    assert all(torch.equal(paired.state_dict()[k], v) for k, v in source.items()), command
    driver = load_driving_policy(driver_path).state_dict()
    assert paired_driver.state_dict().keys() == driver.keys(), command
    assert all(torch.equal(paired_driver.state_dict()[k], v) for k, v in driver.items()), command


def test_nothing_writes_under_pretrained_unless_asked(tmp_path, shipped_copy):
    """The guard, on a copy of shepherd/pretrained (``shipped_copy``): a shipped file and a new JSON are
    refused and left as they were; ``overwrite_shipped=True`` writes; elsewhere needs nothing."""
    from shepherd.policy_io import ShippedWriteError, save_torch, write_json

    shipped = shipped_copy / "driving_ppo.pt"
    before = shipped.read_bytes()
    with pytest.raises(ShippedWriteError, match=r"driving_ppo\.pt' is under shepherd/pretrained.*allowed"):
        save_torch({"x": 1}, shipped)
    with pytest.raises(ShippedWriteError, match=r"new_policy\.json' is under shepherd/pretrained.*allowed"):
        write_json(shipped_copy / "new_policy.json", {})
    assert shipped.read_bytes() == before
    assert not (shipped_copy / "new_policy.json").exists()
    assert save_torch({"x": 1}, shipped, overwrite_shipped=True).read_bytes() != before  # on purpose: written
    assert save_torch({"x": 1}, tmp_path / "p.pt").exists()
