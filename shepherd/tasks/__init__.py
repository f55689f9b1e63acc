"""Task definitions, one per level (VMAS-style): observations, actions, reward and the step.
Pure torch over :mod:`shepherd.physics`; the envs, the PettingZoo adapter and the controllers run them."""

from shepherd.tasks.base import HerdingTask, Task, goal_frame, herder_observations, observation_permutation
from shepherd.tasks.decisions import DecisionSchedule
from shepherd.tasks.herd_driving import HerdDrivingTask
from shepherd.tasks.rewards import RewardParams, driving_reward, herder_rewards, selection_reward
from shepherd.tasks.selection import SelectionTask, drive_selected
from shepherd.tasks.topological import TopologicalTask, nearest_neighbours

__all__ = ["Task", "HerdingTask", "HerdDrivingTask", "SelectionTask", "DecisionSchedule", "RewardParams",
           "driving_reward", "herder_rewards", "selection_reward", "drive_selected", "goal_frame",
           "herder_observations", "observation_permutation", "TopologicalTask", "nearest_neighbours"]
