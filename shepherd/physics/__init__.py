"""Pure-torch batched shepherding physics (no TorchRL)."""

from shepherd.physics.dynamics import PhysicsParams, dynamics_step
from shepherd.physics.goal import GOAL_TRAJECTORIES, LinearGoal, SigmoidGoal, StaticGoal, fraction_inside
from shepherd.physics.initial import episode_initial_conditions, uniform_disk
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

__all__ = ["PhysicsParams", "dynamics_step", "GOAL_TRAJECTORIES", "LinearGoal", "SigmoidGoal", "StaticGoal",
           "fraction_inside", "episode_initial_conditions", "uniform_disk", "ScenarioParams", "ShepherdSim"]
