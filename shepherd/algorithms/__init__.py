"""One file per algorithm. :data:`ALGORITHMS` maps ``algo.name`` to ``(class, config dataclass)``
per level: the driving level trains one herder on one target, the selection level a target
choice per herder over a frozen driver."""

from shepherd.algorithms.apg import APG, APGConfig
from shepherd.algorithms.dqn import DQN, DQNConfig, SelectionDQN
from shepherd.algorithms.mappo import MAPPO, MAPPOConfig
from shepherd.algorithms.ppo import PPO, PPOConfig

ALGORITHMS = {
    "driving": {"ppo": (PPO, PPOConfig), "dqn": (DQN, DQNConfig), "apg": (APG, APGConfig)},
    "selection": {"mappo": (MAPPO, MAPPOConfig), "dqn": (SelectionDQN, DQNConfig)},
}

__all__ = ["ALGORITHMS", "APG", "APGConfig", "PPO", "PPOConfig", "DQN", "DQNConfig", "SelectionDQN", "MAPPO", "MAPPOConfig"]
