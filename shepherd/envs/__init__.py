"""Environments over :mod:`shepherd.physics`: TorchRL ``EnvBase`` (low level and the hierarchical
selection env) and a PettingZoo adapter."""

from shepherd.envs.pettingzoo_env import ShepherdParallelEnv
from shepherd.envs.selection_env import SelectionEnv
from shepherd.envs.shepherd_env import ShepherdEnv

__all__ = ["ShepherdEnv", "SelectionEnv", "ShepherdParallelEnv"]
