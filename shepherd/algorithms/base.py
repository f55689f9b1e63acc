"""The written contract between the trainer and an algorithm, and the configs they share.

Every algorithm is a :class:`Learner` built as ``cls(cfg, scenario, device=..., generator=...,
goal=...)``, whatever it needs from them. It is one of two kinds:

- :class:`CollectorLearner`: TorchRL's ``Collector`` runs :attr:`~CollectorLearner.policy` on
  the level's env and :meth:`~CollectorLearner.update` consumes each batch ``[B, T]``;
- :class:`GradientLearner`: it rolls the differentiable physics forward itself, and
  :meth:`~GradientLearner.train_iteration` does one window and one optimiser step.

Both export a deterministic :meth:`~Learner.deployment_policy` with the :meth:`~Learner.policy_arch`
needed to rebuild it (:mod:`shepherd.policy_io`), and save everything needed to resume in
:meth:`~Learner.state_dict`. Selection learners also expose :meth:`~Learner.warm_start_net`.

:func:`register_algorithm` makes ``algo=<name>`` a Hydra option whose schema is the config
dataclass, so unknown keys are rejected when the config is composed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Optional

import torch
from tensordict import TensorDictBase
from torch import Tensor, nn

from shepherd.config import ConfigError
from shepherd.models.driving import FEATURES, VELOCITY_FEATURES
from shepherd.physics.simulator import ScenarioParams

GROUP = "herders"  # the TorchRL group every key of the envs lives under


@dataclass
class LearnerConfig:
    """What every algorithm has. Frames count env steps x envs (decisions x envs at the selection level)."""

    name: str = "learner"  # the registered algorithm (algo=<name>)
    preset: str = "fast"  # "fast" (the defaults) or "paper" (conf/algo/<name>_paper.yaml)
    num_envs: int = 256  # environments stepped together
    rollout_steps: int = 64  # env steps per env per iteration
    total_frames: int = 1_000_000  # training budget (env steps x envs)
    minibatch_size: int = 1024  # samples per gradient step
    lr: float = 1e-4  # Adam learning rate
    gamma: float = 0.99  # discount per env step
    validate_every_frames: int = 1_000_000  # the quick check's cadence when validation.every_frames is null
    # true: the run must have no heuristic anywhere in its loop (no warm start, no P2P chooser, a
    # starting or frozen policy whose own record says heuristic_free); checked before anything is built
    scratch: bool = False


@dataclass
class ClipPPOConfig(LearnerConfig):
    """What PPO (driving) and MAPPO (selection) share; defaults are the paper's (Table A2)."""

    epochs: int = 4
    gamma: float = 0.98
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    critic_coeff: float = 0.5
    entropy_coeff: float = 0.0
    normalize_advantage: bool = True
    max_grad_norm: Optional[float] = None
    critic_warmup_iterations: int = 0  # critic-only updates first, so that a warm-started actor meets sane advantages
    # the critic's network predicts standardised values: its output is loc + scale x net, with loc
    # and scale the mean and std of the first batch's value targets (kept in the checkpoint), and
    # its loss is taken in those units (critic_coeff / scale^2). A critic from scratch otherwise
    # starts at 0 against returns of tens to hundreds, which a fine-tune's lr does not reach
    value_norm: bool = False


@dataclass
class SelectionOptions:
    """What a selection-level algorithm needs beyond its own hyperparameters."""

    decision_steps: int = 5  # physics steps per decision during training (the paper's n_w; 0.25 s at dt = 0.05)
    driver: str = "driving_herd"  # the frozen driver: shipped name or a policy .pt path (paper: driving_ppo)
    warm_start: Optional[str] = None  # "p2p": behaviour-clone P2P's choices before RL; None = from scratch
    # hold a chosen target until it is inside the goal (tasks/commitment.py); the policy file
    # records it and the deployed hierarchy commits the same way
    commit: bool = False
    # no herder moves towards another nearer than this (m; 0 = off): the filter of
    # controller.herder_separation (tasks/separation.py), here in training and validation
    herder_separation: float = 0.0
    warm_start_episodes: int = 256
    warm_start_steps: int = 3000
    # more sizes for the warm start, each [N, M, rho_0 (m), rho_G (m)]: P2P's states at those sizes
    # join the level's own (arch=set only); fewer episodes and a sparser stride the larger
    # M is, and equal weight per size (shepherd/experiment/imitation.py)
    warm_start_sizes: list = field(default_factory=list)
    reward: dict = field(default_factory=lambda: {"k_t": 0.01, "k_u": 0.0, "k_dup": 0.0})


class Learner(ABC):
    """An algorithm as the trainer sees it. :func:`register_algorithm` sets :attr:`name`,
    :attr:`family` and :attr:`config_class`; subclasses take ``(cfg, scenario, *, device, generator, goal)``."""

    name: ClassVar[str]
    family: ClassVar[str]  # "driving": a velocity policy; "selection": a target choice over a frozen driver
    config_class: ClassVar[type]

    def __init__(self, cfg: Any, scenario: ScenarioParams, *, device: torch.device | str = "cpu",
                 generator: torch.Generator | None = None, goal: Callable[[Tensor], Tensor] | None = None):
        self.cfg, self.scenario = cfg, scenario
        self.device = torch.device(device)
        self.generator = generator  # None: torch's global RNG
        self.goal = goal

    @abstractmethod
    def deployment_policy(self) -> nn.Module:
        """The deterministic policy that is validated and exported (a ``DrivingPolicy`` or ``SelectionPolicy``)."""

    @abstractmethod
    def policy_arch(self) -> dict[str, Any]:
        """What :mod:`shepherd.policy_io` needs to rebuild :meth:`deployment_policy`'s network."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume (networks, optimisers, schedules), as plain types and tensors."""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def warm_start_net(self) -> nn.Module:
        """The network a behaviour-cloning warm start fits (its output is read as logits over targets)."""
        raise NotImplementedError(f"{self.name} has no warm start")

    def warm_start_labels(self, obs: Tensor, labels: Tensor) -> Tensor:
        """The behaviour-cloning labels ``[S, N]`` the warm start fits; a learner whose network cannot
        choose some of them (a target it does not sense) marks those ``-100``, cross-entropy's ignore index."""
        return labels

    def after_warm_start(self) -> None:
        """Called after the warm start has fitted :meth:`warm_start_net` (e.g. to sync a target network)."""


class CollectorLearner(Learner):
    """A learner fed by TorchRL's ``Collector`` over the level's env."""

    @property
    @abstractmethod
    def policy(self) -> nn.Module:
        """The exploring TensorDict policy the collector runs."""

    @abstractmethod
    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """Learn from one collected batch ``[B, T]``; returns scalars for ``progress.csv``."""


class GradientLearner(Learner):
    """A learner that differentiates through the physics itself: no env, no collector."""

    @abstractmethod
    def train_iteration(self) -> dict[str, float]:
        """One rollout window and one optimiser step. Returns scalars for ``progress.csv``, with
        ``frames`` (env steps x envs simulated) and ``episodes_ended``."""


# name -> learner class
ALGORITHMS: dict[str, type[Learner]] = {}


def register_algorithm(name: str, family: str, config: type) -> Callable[[type[Learner]], type[Learner]]:
    """Class decorator: the learner becomes ``algo=<name>``, trains levels of ``family``
    (``driving`` or ``selection``) and composes the dataclass ``config`` (docs/architecture.md)."""
    from hydra.core.config_store import ConfigStore

    if family not in ("driving", "selection"):
        raise ValueError(f"family={family!r} is unknown: allowed 'driving' or 'selection'")

    def register(cls: type[Learner]) -> type[Learner]:
        cls.name, cls.family, cls.config_class = name, family, config
        ALGORITHMS[name] = cls
        ConfigStore.instance().store(group="algo", name=name, node=config)
        return cls

    return register


def expand_done(batch: TensorDictBase) -> None:
    """Copy the env's root done flags into the herders group, as the group-level loss keys expect."""
    nxt = batch.get("next")
    n = nxt.get((GROUP, "reward")).shape[-2]
    for key in ("done", "terminated"):
        flag = nxt.get(key)
        nxt.set((GROUP, key), flag.unsqueeze(-1).expand(*flag.shape[:-1], n, 1))


def check_observed_features(mode: str, algo: str, init_actor: str | None = None) -> None:
    """Refuse, for a learner trained on the driving env's observation ``[H, T]``, a mode it cannot feed
    (``init_actor``: the file the mode came from, named instead of ``algo.features``)."""
    if mode in VELOCITY_FEATURES:
        key = f"algo.init_actor={init_actor!r} has features" if init_actor else "algo.features"
        raise ConfigError(f"{key}={mode!r}, which reads the chased target's velocity, which the observation "
                          f"algo={algo} trains on does not hold: allowed one of "
                          f"{[f for f in FEATURES if f not in VELOCITY_FEATURES]}, or algo=apg (it differentiates "
                          f"through the velocity)")
