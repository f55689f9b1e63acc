"""From a composed ``train.py`` config to the things a run is made of: the algorithm's config,
the level's training env, the learner, and the controller that validates it.

Nothing here branches on an algorithm's name: a learner's :class:`~shepherd.algorithms.Learner`
kind says whether it needs an env, and the level's :class:`~shepherd.envs.Level` builds the task.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import EnvBase, RewardSum, TransformedEnv

from shepherd.algorithms import ALGORITHMS, CollectorLearner, Learner
from shepherd.algorithms.base import GROUP, SelectionOptions
from shepherd.config import ConfigError, build_goal, build_scenario, validate_training
from shepherd.controllers import Controller, DrivingController, HierarchicalController
from shepherd.envs import ShepherdEnv, get_level
from shepherd.experiment.imitation import warm_start_scenarios
from shepherd.models.driving import DrivingPolicy
from shepherd.models.selection import CRITIC_INPUTS
from shepherd.models.set_selection import TARGET_KEYS, SetCritic
from shepherd.physics.simulator import ScenarioParams
from shepherd.policy_io import PolicyFileError, load_driving_policy, resolve_policy
from shepherd.tasks import RewardParams
from shepherd.tasks.commitment import CHOOSERS, COMMIT_SENSING
from shepherd.tasks.separation import check_separation

SELECTION_REWARD_KEYS = ("k_t", "k_u", "k_dup")  # the gains of the selection reward (tasks/rewards.py)
EPISODE_RETURN = (GROUP, "episode_reward")  # RewardSum's running return, per herder


def algo_config(cfg: DictConfig) -> tuple[type[Learner], Any]:
    """The learner class and its config dataclass from ``cfg.algo``, checked against the level."""
    name, level = cfg.algo.name, get_level(cfg.level.name)
    if name not in ALGORITHMS:
        raise ConfigError(f"algo.name={name!r} is unknown: allowed one of {sorted(ALGORITHMS)}")
    cls = ALGORITHMS[name]
    if cls.family != level.family:
        allowed = sorted(n for n, c in ALGORITHMS.items() if c.family == level.family)
        raise ConfigError(f"algo.name={name!r} is not available at level={cfg.level.name!r} "
                          f"({name} trains {cls.family} levels): allowed one of {allowed}")
    values = OmegaConf.to_container(cfg.algo, resolve=True)
    allowed_keys = {f.name for f in dataclasses.fields(cls.config_class)}
    unknown = sorted(set(values) - allowed_keys)
    if unknown:
        raise ConfigError(f"algo.{unknown[0]} is not a parameter of {name!r}: allowed {sorted(allowed_keys)}")
    a = cls.config_class(**values)
    for key in ("num_envs", "rollout_steps", "total_frames", "minibatch_size", "validate_every_frames"):
        if getattr(a, key) < 1:
            raise ConfigError(f"algo.{key}={getattr(a, key)} is out of range: allowed an integer >= 1")
    scale = getattr(a, "feature_scale", None)
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise ConfigError(f"algo.feature_scale={scale} is out of range: allowed a finite number > 0 (m)"
                          + (" or null (rho_0)" if isinstance(a, SelectionOptions) else ""))
    if a.lr <= 0:
        raise ConfigError(f"algo.lr={a.lr} is out of range: allowed > 0")
    if not 0 < a.gamma <= 1:
        raise ConfigError(f"algo.gamma={a.gamma} is out of range: allowed in (0, 1]")
    if isinstance(a, SelectionOptions):
        if a.decision_steps < 1:
            raise ConfigError(f"algo.decision_steps={a.decision_steps} is out of range: allowed an integer >= 1 "
                              f"(physics steps per decision)")
        try:
            check_separation(a.herder_separation, "algo.herder_separation")
        except ValueError as err:
            raise ConfigError(str(err)) from None
        if a.warm_start not in (None, "p2p"):
            raise ConfigError(f"algo.warm_start={a.warm_start!r} is unknown: allowed 'p2p' or null")
        _check_warm_start_sizes(a, int(cfg.level.get("n_targets", 0) or 0))
        if a.commit and name != "mappo":
            raise ConfigError(f"algo.commit=true is implemented for mappo only (algo.name={name!r}): allowed false")
    if hasattr(a, "arch"):  # MAPPO's network: the fixed-size MLPs or the set-based ones
        _check_set_arch(a)
    if hasattr(a, "critic_input") and a.critic_input not in CRITIC_INPUTS:
        raise ConfigError(f"algo.critic_input={a.critic_input!r} is unknown: allowed one of {list(CRITIC_INPUTS)}")
    if hasattr(a, "chooser") and a.chooser not in CHOOSERS:
        raise ConfigError(f"algo.chooser={a.chooser!r} is unknown: allowed one of {list(CHOOSERS)}")
    if a.scratch:
        problem = heuristic_in_loop(a, int(cfg.level.n_targets))
        if problem:
            raise ConfigError(f"algo.scratch=true refuses {problem}")
    return cls, a


def policy_heuristic_free(name: str, key: str, prefix: str = "driving_") -> bool:
    """Whether the policy ``name`` (shipped name or ``.pt``) was trained with no heuristic in its loop,
    as its record (the ``.json`` beside it) says with ``"heuristic_free": true``."""
    try:
        path = resolve_policy(name, key=key, prefix=prefix)
    except FileNotFoundError as err:
        raise ConfigError(str(err)) from None
    record = path.with_suffix(".json")
    try:
        return bool(json.loads(record.read_text()).get("heuristic_free", False))
    except (OSError, ValueError):
        return False


def heuristic_in_loop(a: Any, n_targets: int) -> str | None:
    """What of a heuristic (P2P, Lama) a run of config ``a`` would use, or None if nothing does:
    a warm start from P2P's choices, P2P as the herd driver's chooser (with ``n_targets`` > 1: with
    one target there is nothing to choose), or a starting (``init_actor``) or frozen (``driver``)
    policy that was not itself trained heuristic-free."""
    if getattr(a, "warm_start", None):
        return f"algo.warm_start={a.warm_start!r}: a scratch run learns from its own experience only (allowed: null)"
    if n_targets > 1 and getattr(a, "chooser", "random") != "random":
        return f"algo.chooser={a.chooser!r}: P2P would pick the herd driver's targets (allowed: random)"
    # MAPPO's init_actor is a selection hierarchy; every other starting or frozen policy is a driver
    for key in ("init_actor", "driver", "scaling_driver"):
        name = getattr(a, key, None)
        prefix = "selection_" if key == "init_actor" and getattr(a, "name", "") == "mappo" else "driving_"
        if name and not policy_heuristic_free(name, f"algo.{key}", prefix):
            return (f"algo.{key}={name!r}: its record does not say heuristic_free (allowed: driving_ppo "
                    f"or a .pt whose .json was written by a heuristic-free run)")
    return None


SELECTION_ARCHS = ("mlp", "set")


def _check_sizes(key: str, sizes: list) -> None:
    """Every entry of ``algo.<key>`` is ``[N, M, rho_0, rho_G]``: integers N, M >= 1 and 0 < rho_G < rho_0 (m)."""
    for entry in sizes:
        e = list(entry) if not isinstance(entry, (str, int, float)) else [entry]
        ok = len(e) == 4 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in e)
        ok = ok and all(isinstance(v, int) and v >= 1 for v in e[:2]) and math.isfinite(e[2]) and 0 < e[3] < e[2]
        if not ok:
            raise ConfigError(f"algo.{key} entry {e} is out of range: allowed [N, M, rho_0, rho_G] with "
                              f"integers N, M >= 1 and 0 < rho_G < rho_0 (m)")


def _check_warm_start_sizes(a: Any, level_targets: int) -> None:
    """``algo.warm_start_sizes``: a list of ``[N, M, rho_0, rho_G]``, for a set-based P2P warm start only;
    ``algo.train_sizes`` (MAPPO): the same, for a set-based network. With ``algo.commit``, the k nearest
    targets (``algo.sensed_targets``) must be all of them at the level (``level_targets`` = its M) and at
    every ``algo.train_sizes`` entry."""
    sizes = list(a.warm_start_sizes or [])
    if sizes and (a.warm_start != "p2p" or getattr(a, "arch", "mlp") != "set"):
        raise ConfigError(f"algo.warm_start_sizes={[list(x) for x in sizes]} needs algo.warm_start=p2p and "
                          f"algo.arch=set (a fixed-size network reads one size): allowed [] otherwise")
    _check_sizes("warm_start_sizes", sizes)
    train = list(getattr(a, "train_sizes", None) or [])
    if getattr(a, "scaling_driver", None) and not train:
        raise ConfigError(f"algo.scaling_driver={a.scaling_driver!r} drives at the algo.train_sizes entries, and "
                          f"there are none: allowed null, or a list of sizes in algo.train_sizes")
    if train and getattr(a, "arch", "mlp") != "set":
        raise ConfigError(f"algo.train_sizes={[list(x) for x in train]} needs algo.arch=set (a fixed-size network "
                          f"reads one size): allowed [] otherwise")
    _check_sizes("train_sizes", train)
    k = int(getattr(a, "sensed_targets", 0) or 0)
    if not (getattr(a, "commit", False) and k):
        return
    sizes = [("level.n_targets", level_targets)] + [(f"algo.train_sizes entry {list(e)}", e[1]) for e in train]
    beyond = [(where, m) for where, m in sizes if k < m]
    if beyond:
        where, m = beyond[0]
        raise ConfigError(f"algo.sensed_targets={k} with algo.commit=true senses fewer than the M={m} targets of "
                          f"{where} ({COMMIT_SENSING}), so it is out of range: allowed 0 (every target), or the "
                          f"level's M and that of every algo.train_sizes entry or more, with algo.commit=true")


def _check_set_arch(a: Any) -> None:
    """``algo.arch`` and, for ``set``, its widths and sensing, each failing with a one-line ConfigError."""
    if a.arch not in SELECTION_ARCHS:
        raise ConfigError(f"algo.arch={a.arch!r} is unknown: allowed one of {list(SELECTION_ARCHS)}")
    if a.arch != "set":
        if getattr(a, "set_velocities", False):
            raise ConfigError(f"algo.set_velocities=true needs algo.arch=set (got algo.arch={a.arch!r}): "
                              f"allowed false with arch=mlp")
        return
    if getattr(a, "set_velocities", False) and a.commit:
        raise ConfigError("algo.set_velocities=true with algo.commit=true is not implemented: allowed one of them")
    for key in ("set_dim", "set_heads", "set_layers"):
        if not isinstance(getattr(a, key), int) or getattr(a, key) < 1:
            raise ConfigError(f"algo.{key}={getattr(a, key)!r} is out of range: allowed an integer >= 1")
    if a.set_dim % a.set_heads:
        raise ConfigError(f"algo.set_heads={a.set_heads} does not divide algo.set_dim={a.set_dim}: "
                          f"allowed a divisor of set_dim")
    if a.set_target_keys not in TARGET_KEYS:
        raise ConfigError(f"algo.set_target_keys={a.set_target_keys!r} is unknown: allowed one of {list(TARGET_KEYS)}")
    if a.set_critic_pool not in SetCritic.POOLS:
        raise ConfigError(f"algo.set_critic_pool={a.set_critic_pool!r} is unknown: allowed one of "
                          f"{list(SetCritic.POOLS)}")
    for key in ("set_hidden", "set_critic_hidden"):
        hidden = list(getattr(a, key))
        if not hidden or not all(isinstance(h, int) and h >= 1 for h in hidden):
            raise ConfigError(f"algo.{key}={hidden!r} is out of range: allowed a non-empty list of integers >= 1")
    for key in ("sensed_targets", "sensed_herders"):
        if getattr(a, key) < 0:
            raise ConfigError(f"algo.{key}={getattr(a, key)} is out of range: allowed an integer >= 0 (0: all)")
    if not (math.isfinite(a.sensing_radius) and a.sensing_radius >= 0):
        raise ConfigError(f"algo.sensing_radius={a.sensing_radius} is out of range: allowed a finite number >= 0 "
                          f"(m; 0: no limit)")


def resolve_driver(name: str, key: str = "algo.driver") -> tuple[DrivingPolicy, Path]:
    """A frozen driving policy: a shipped name (``driving_ppo``, ``driving_herd``...) or a ``.pt`` path;
    a missing, corrupt or non-driving file is a :class:`ConfigError` naming ``key``."""
    try:
        path = resolve_policy(name, key=key, prefix="driving_")
        return load_driving_policy(path), path
    except (FileNotFoundError, PolicyFileError) as err:
        raise ConfigError(str(err)) from None


@dataclass
class TrainingSetup:
    """What :class:`~shepherd.experiment.train_job.Trainer` runs."""

    algo_cfg: Any
    learner: Learner
    env: EnvBase | None  # None for a gradient learner
    scenario: ScenarioParams  # training physics
    val_scenario: ScenarioParams  # validation physics
    driver: DrivingPolicy | None  # the frozen driver of a selection level
    driver_path: Path | None
    generator: torch.Generator  # minibatch shuffling
    # algo.train_sizes: one more env per size; the iterations cycle through env and these
    extra_envs: tuple = ()

    @property
    def family(self) -> str:
        return self.learner.family

    @property
    def base_env(self) -> ShepherdEnv | None:
        return None if self.env is None else self.env.base_env


def _reward_params(objective: str, gains: dict) -> RewardParams:
    """``RewardParams`` from ``algo.reward``; a key the objective does not read, or a bad gain, is a
    one-line ``ConfigError`` naming it. The driving objective takes every gain (``level=herd_driving``
    adds the selection term to it); the selection one only :data:`SELECTION_REWARD_KEYS`."""
    allowed = SELECTION_REWARD_KEYS if objective == "selection" else \
        tuple(f.name for f in dataclasses.fields(RewardParams) if f.name != "objective")
    unknown = sorted(set(gains) - set(allowed))
    if unknown:
        raise ConfigError(f"algo.reward.{unknown[0]} is not a {objective} reward gain: allowed {list(allowed)} "
                          f"(shepherd/tasks/rewards.py)")
    try:
        return RewardParams(objective=objective, **gains)
    except ValueError as e:
        raise ConfigError(str(e).replace("reward.", "algo.reward.", 1)) from None


def build_training(cfg: DictConfig) -> TrainingSetup:
    """Seed torch, then build the level's env (with ``RewardSum`` for episode returns) and the learner."""
    cls, a = algo_config(cfg)
    level = get_level(cfg.level.name)
    scenario, val_scenario = build_scenario(cfg.level, cfg.env), build_scenario(cfg.level, cfg.eval_env, "eval_env")
    validate_training(cfg)  # seed, device, validation, budgets: before anything is built on them
    seed, device = int(cfg.seed), torch.device(cfg.device)
    torch.manual_seed(seed)
    generator = torch.Generator(device=device).manual_seed(seed)
    goal = build_goal(cfg.env)
    driver = driver_path = None
    env = None
    if issubclass(cls, CollectorLearner):
        options: dict[str, Any] = {}
        if level.family == "selection":
            driver, driver_path = resolve_driver(a.driver)
            options = {"driver": driver, "decision_steps": a.decision_steps, "commit": a.commit,
                       "separation": float(a.herder_separation)}
            reward = _reward_params("selection", a.reward)
        else:
            reward = _reward_params("driving", a.reward)
            options = {"chooser": getattr(a, "chooser", "p2p"), "seed": seed}
        sizes = list(getattr(a, "train_sizes", None) or [])
        # the other sizes' driver: algo.scaling_driver, as the deployed preset's scaling_driver
        other = options
        if getattr(a, "scaling_driver", None):
            other = dict(options, driver=resolve_driver(a.scaling_driver, "algo.scaling_driver")[0])
        # the level's size first, then one per algo.train_sizes entry (its own seed: other starts),
        # each with its reward per target at the level's scale: the selection reward sums over the
        # M targets, and a critic that pools over targets cannot tell M, so unscaled returns at
        # M = 50 (about 50 x those at M = 5) would leave it no value to fit for both
        envs = [_training_env(level.train_task(sc, _per_target(reward, scenario, sc) if i else reward,
                                               other if i else options), sc, a.num_envs, goal,
                              seed + 1000 * i, device, bool(cfg.env.compile))
                for i, sc in enumerate(warm_start_scenarios(scenario, sizes) if sizes else [scenario])]
        env, extra_envs = envs[0], tuple(envs[1:])
    else:
        extra_envs = ()
    learner = cls(a, scenario, device=device, generator=generator, goal=goal)
    return TrainingSetup(a, learner, env, scenario, val_scenario, driver, driver_path, generator, extra_envs)


def _per_target(reward: RewardParams, level: ScenarioParams, size: ScenarioParams) -> RewardParams:
    """``reward`` at another herd ``size``: the selection term's ``k_t`` times ``M_level / M``."""
    if reward.objective != "selection":
        return reward
    return dataclasses.replace(reward, k_t=reward.k_t * level.n_targets / size.n_targets)


def _training_env(task, scenario: ScenarioParams, num_envs: int, goal, seed: int, device: torch.device,
                  compile_physics: bool) -> EnvBase:
    """A training env: the task on ``num_envs`` environments, with ``RewardSum`` for episode returns."""
    base = ShepherdEnv(scenario, num_envs, task=task, goal=goal, seed=seed, device=device,
                       compile_physics=compile_physics)
    return TransformedEnv(base, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[EPISODE_RETURN],
                                          reset_keys=["_reset"]))


def validation_controller(setup: TrainingSetup) -> Controller:
    """The learner's deterministic policy as the controller ``evaluate.py`` would run."""
    policy, name = setup.learner.deployment_policy(), setup.algo_cfg.name
    if setup.family == "selection":
        return HierarchicalController(setup.val_scenario, policy, setup.driver, decision_steps=1, name=name,
                                      separation=setup.algo_cfg.herder_separation)
    return DrivingController(setup.val_scenario, policy, name=name, chooser=getattr(setup.algo_cfg, "chooser", "p2p"))
