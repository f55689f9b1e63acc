"""One file per algorithm; :data:`ALGORITHMS` maps ``algo.name`` to ``(class, config dataclass)``."""

from shepherd.algorithms.dqn import DQN, DQNConfig
from shepherd.algorithms.ppo import PPO, PPOConfig

ALGORITHMS = {"ppo": (PPO, PPOConfig), "dqn": (DQN, DQNConfig)}

__all__ = ["ALGORITHMS", "PPO", "PPOConfig", "DQN", "DQNConfig"]
