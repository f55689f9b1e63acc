"""Pure-torch batched shepherding physics (no TorchRL)."""

from shepherd.physics.dynamics import PERTURBABLE, EnvPhysics, PhysicsParams, dynamics_step
from shepherd.physics.goal import GOAL_TRAJECTORIES, LinearGoal, SigmoidGoal, StaticGoal, TrackingGoal, fraction_inside
from shepherd.physics.initial import episode_initial_conditions, uniform_disk
from shepherd.physics.perturbation import Perturbation, draw_physics, episode_physics
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

__all__ = ["PERTURBABLE", "EnvPhysics", "Perturbation", "draw_physics", "episode_physics", "PhysicsParams",
           "dynamics_step", "GOAL_TRAJECTORIES", "LinearGoal", "SigmoidGoal", "StaticGoal", "TrackingGoal",
           "fraction_inside", "episode_initial_conditions", "uniform_disk", "ScenarioParams", "ShepherdSim"]
