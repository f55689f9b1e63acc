"""TorchRL's ``check_env_specs`` on every environment the project builds.

- **The env ``train.py`` builds** (``build_training``: the level's training task in ``ShepherdEnv``
  under TorchRL's ``RewardSum``), for every level file in ``conf/level`` with the default algorithm of
  its family, plus the variants a training config selects: DQN, DQN-PS and the paper's MAPPO, the
  random committed chooser of the heuristic-free herd driver, commitment (``algo.commit``), the set
  selector, the robust, cohesive and herd-training physics. The scaling levels train nothing: their
  ``build_training`` is a ``ConfigError``.
- **The env of each level's evaluation task** (``Level.eval_task``, what ``evaluate.py`` steps), for
  every level file, and with ``env=robust``, cohesive targets and the tracking goal.

Each variant is also checked to be what its overrides say (perturbed per-episode physics, the flock
term, a moving goal, an action mask), so that a check on a silently plain env cannot pass for it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from shepherd.config import ConfigError, build_goal, build_scenario
from shepherd.envs import ShepherdEnv, get_level
from shepherd.experiment.builders import build_training
from shepherd.tasks import SelectionTask, TopologicalTask

CONF_LEVELS = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "conf" / "level").glob("*.yaml"))
DEFAULT_ALGO = {"driving": "ppo", "selection": "mappo"}
SMALL = ["algo.num_envs=3"]


def level_name(compose, level_file: str) -> str:
    return compose("train", [f"level={level_file}"]).level.name


def train_env(compose, *overrides: str):
    setup = build_training(compose("train", [*overrides, *SMALL]))
    return setup, setup.env


def eval_env(compose, *overrides: str, batch: int = 3) -> ShepherdEnv:
    cfg = compose("evaluate", list(overrides))
    scenario = build_scenario(cfg.level, cfg.env)
    return ShepherdEnv(scenario, batch, task=get_level(cfg.level.name).eval_task(scenario), goal=build_goal(cfg.env),
                       seed=0)


def test_every_level_file_is_covered() -> None:
    """The level files are found (else the parametrized tests below would silently be none)."""
    assert {"driving", "herd_driving", "selection", "tracking", "scaling", "scaling_10x100"} <= set(CONF_LEVELS)


# --------------------------------------------------------------------------- what train.py builds
@pytest.mark.parametrize("level_file", CONF_LEVELS)
def test_the_training_env_of_every_level(level_file: str, compose) -> None:
    family = get_level(level_name(compose, level_file)).family
    overrides = [f"level={level_file}", f"algo={DEFAULT_ALGO[family]}"]
    if level_file.startswith("scaling"):  # evaluated through topological sensing, never trained
        with pytest.raises(ConfigError, match=r"level=scaling .*allowed to train at level=selection"):
            train_env(compose, *overrides)
        return
    setup, env = train_env(compose, *overrides)
    assert env.batch_size == torch.Size([3])
    check_env_specs(env, seed=0)
    rollout = env.rollout(4, break_when_any_done=False)
    assert rollout[("next", "herders", "episode_reward")].shape == (3, 4, setup.scenario.n_herders, 1)


@pytest.mark.parametrize("overrides", [
    pytest.param(["level=driving", "algo=dqn"], id="driving-dqn"),
    pytest.param(["level=driving", "algo=ppo_paper"], id="driving-ppo_paper"),
    pytest.param(["level=herd_driving", "algo=ppo", "env=training_herd"], id="herd_driving-training_herd"),
    pytest.param(["level=herd_driving", "algo=ppo", "algo.chooser=random"], id="herd_driving-random_chooser"),
    pytest.param(["level=selection", "algo=dqn_ps"], id="selection-dqn_ps"),
    pytest.param(["level=selection", "algo=mappo_paper"], id="selection-mappo_paper"),
    pytest.param(["level=selection", "algo=mappo", "algo.arch=set"], id="selection-set"),
    pytest.param(["level=selection", "algo=mappo", "env=robust"], id="selection-robust"),
    pytest.param(["level=selection", "algo=mappo", "env.targets.model=cohesive"], id="selection-cohesive"),
])
def test_the_training_env_of_each_variant(overrides: list[str], compose) -> None:
    _, env = train_env(compose, *overrides)
    check_env_specs(env, seed=0)


def test_the_commitment_training_env(compose) -> None:
    """``algo.commit=true`` (tasks/commitment.py): the env emits the action mask of each committed herder."""
    _, env = train_env(compose, "level=selection", "algo=mappo_scratch")
    task = env.base_env.task
    assert isinstance(task, SelectionTask) and task.commitment is not None
    assert ("herders", "action_mask") in env.observation_spec.keys(True)
    check_env_specs(env, seed=0)
    td = env.reset()
    mask = td["herders", "action_mask"]
    assert mask.shape == (3, 2, 5) and mask.dtype == torch.bool and mask.any(-1).all()


# --------------------------------------------------------------------------- what evaluate.py steps
@pytest.mark.parametrize("level_file", CONF_LEVELS)
def test_the_evaluation_env_of_every_level(level_file: str, compose) -> None:
    env = eval_env(compose, f"level={level_file}", batch=2)
    check_env_specs(env, seed=0)
    if level_file.startswith("scaling"):  # topological sensing: each herder's sensed targets' global indices
        assert isinstance(env.task, TopologicalTask)
        index = env.reset()["herders", "target_index"]
        assert index.shape == (2, env.scenario.n_herders, env.scenario.sensed_targets)
        assert int(index.min()) >= 0 and int(index.max()) < env.scenario.n_targets


def test_the_robust_env_draws_its_physics_per_episode(compose) -> None:
    env = eval_env(compose, "env=robust", batch=8)
    assert env.scenario.perturbation.active
    check_env_specs(env, seed=0)
    env.reset()
    sigma = env.sim.env_physics.sigma
    assert sigma.shape == (8,) and sigma.unique().numel() == 8  # one draw per episode, around the nominal 3
    assert 0.5 < float(sigma.mean() / env.scenario.physics.sigma) < 1.5


def test_the_cohesive_env_has_the_flock_term(compose) -> None:
    env = eval_env(compose, "env.targets.model=cohesive", batch=4)
    assert env.scenario.cohesive and env.scenario.physics.cohesion is not None
    check_env_specs(env, seed=0)
    targets = env.reset()["target_pos"]
    spread = (targets - targets.mean(dim=1, keepdim=True)).norm(dim=-1)
    assert float(spread.max()) <= env.scenario.group_radius + 1e-5  # cohesive targets start as a group


def test_the_tracking_env_moves_its_goal(compose) -> None:
    env = eval_env(compose, "level=tracking", batch=2)
    check_env_specs(env, seed=0)
    rollout = env.rollout(50, break_when_any_done=False)
    centre = rollout["next", "goal_center"]
    assert float((centre[:, -1] - rollout["goal_center"][:, 0]).norm(dim=-1).min()) > 1e-3
    assert not env.scenario.terminate_on_containment
