"""Environments over :mod:`shepherd.tasks`: the TorchRL ``EnvBase`` (any level's task, batched),
the level registry and a PettingZoo adapter."""

from shepherd.envs.levels import LEVELS, Level, get_level, register_level
from shepherd.envs.pettingzoo_env import ShepherdParallelEnv
from shepherd.envs.shepherd_env import HerdDrivingEnv, SelectionEnv, ShepherdEnv

__all__ = ["ShepherdEnv", "SelectionEnv", "HerdDrivingEnv", "ShepherdParallelEnv", "LEVELS", "Level", "get_level",
           "register_level"]
