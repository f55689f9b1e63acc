"""Environments over :mod:`shepherd.physics`: TorchRL ``EnvBase`` and a PettingZoo adapter."""

from shepherd.envs.pettingzoo_env import ShepherdParallelEnv
from shepherd.envs.shepherd_env import ShepherdEnv

__all__ = ["ShepherdEnv", "ShepherdParallelEnv"]
