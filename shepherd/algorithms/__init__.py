"""One file per algorithm, each a :class:`~shepherd.algorithms.base.Learner` registered under its
``algo.name`` (:data:`ALGORITHMS`). Its ``family`` says which levels it trains: ``driving`` (a
velocity policy: ppo, dqn, apg) or ``selection`` (a target choice over a frozen driver: mappo, dqn_ps)."""

from shepherd.algorithms.base import (ALGORITHMS, CollectorLearner, GradientLearner, Learner, LearnerConfig,
                                      register_algorithm)
from shepherd.algorithms.apg import APG, APGConfig
from shepherd.algorithms.dqn import DQN, DQNConfig
from shepherd.algorithms.dqn_ps import DQNPS, DQNPSConfig
from shepherd.algorithms.mappo import MAPPO, MAPPOConfig
from shepherd.algorithms.ppo import PPO, PPOConfig

__all__ = ["ALGORITHMS", "Learner", "CollectorLearner", "GradientLearner", "LearnerConfig", "register_algorithm",
           "APG", "APGConfig", "PPO", "PPOConfig", "DQN", "DQNConfig", "DQNPS", "DQNPSConfig", "MAPPO", "MAPPOConfig"]
