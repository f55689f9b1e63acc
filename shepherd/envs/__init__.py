"""Environments over :mod:`shepherd.tasks`: the TorchRL ``EnvBase`` (any level's task, batched),
the level registry and a PettingZoo adapter."""

from shepherd.envs.levels import LEVELS, Level, get_level, register_level

# the env classes import TorchRL (seconds): loaded on first use, so evaluate.py never pays for them
_LAZY = {"ShepherdEnv": "shepherd_env", "SelectionEnv": "shepherd_env", "HerdDrivingEnv": "shepherd_env",
         "ShepherdParallelEnv": "pettingzoo_env"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"shepherd.envs.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'shepherd.envs' has no attribute {name!r}")

__all__ = ["ShepherdEnv", "SelectionEnv", "HerdDrivingEnv", "ShepherdParallelEnv", "LEVELS", "Level", "get_level",
           "register_level"]
