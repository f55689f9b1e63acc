"""The levels ``train.py`` and ``evaluate.py`` know, and how each builds its task.

A :class:`Level` names its ``family`` (which algorithms train it: ``driving`` for a velocity
policy, ``selection`` for a target choice per herder over a frozen driver), the task it trains
on and the task controllers are evaluated on. ``conf/level/<name>.yaml`` holds its N, M,
horizon and success bar; :func:`register_level` adds one (docs/architecture.md, "Add a level").
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable

from shepherd.controllers import P2PController, P2PParams, p2p_targets
from shepherd.physics.simulator import ScenarioParams
from shepherd.tasks import HerdDrivingTask, HerdingTask, RewardParams, SelectionTask, Task, TopologicalTask
from shepherd.tasks.commitment import RandomCommitChooser

# (scenario, reward, options) -> Task; ``options`` carries what the level needs from the
# algorithm's config (the driver of a selection level, its decision period...)
TaskBuilder = Callable[[ScenarioParams, RewardParams, dict[str, Any]], Task]


@dataclass(frozen=True)
class Level:
    name: str
    family: str  # "driving" | "selection"
    train_task: TaskBuilder
    eval_task: Callable[[ScenarioParams], Task] = HerdingTask
    tracking: bool = False  # evaluate.py also reports the tracking metrics (a moving goal)
    scaling: bool = False  # evaluate.py also reports the large-herd metrics (chi after the first minute...)


def p2p_chooser(scenario: ScenarioParams, params: P2PParams | None = None) -> tuple[Callable, int]:
    """P2P's target choice as a task's chooser, and its decision period in steps (0.3 s)."""
    params = params or P2PParams()
    steps = round(params.decision_interval / scenario.physics.dt)
    return functools.partial(p2p_targets, P2PController(scenario, params)), steps


def _driving(scenario: ScenarioParams, reward: RewardParams, options: dict[str, Any]) -> Task:
    return HerdingTask(scenario, reward)


def _herd_driving(scenario: ScenarioParams, reward: RewardParams, options: dict[str, Any]) -> Task:
    if options.get("chooser", "p2p") == "random":  # no heuristic: uniform draws held under commitment
        return HerdDrivingTask(scenario, RandomCommitChooser(scenario.goal_radius, int(options.get("seed", 0))), 1,
                               reward)
    chooser, steps = p2p_chooser(scenario)
    return HerdDrivingTask(scenario, chooser, steps, reward)


def _selection(scenario: ScenarioParams, reward: RewardParams, options: dict[str, Any]) -> Task:
    return SelectionTask(scenario, options["driver"], int(options.get("decision_steps", 1)), reward,
                         commit=bool(options.get("commit", False)), separation=float(options.get("separation", 0.0)))


def _evaluate_only(scenario: ScenarioParams, reward: RewardParams, options: dict[str, Any]) -> Task:
    from shepherd.config import ConfigError

    raise ConfigError("level=scaling evaluates the N=2, M=5 policies through topological sensing without "
                      "retraining: allowed to train at level=selection")


def _topological(scenario: ScenarioParams) -> Task:
    return TopologicalTask(scenario, k=scenario.sensed_targets)


LEVELS: dict[str, Level] = {}


def register_level(level: Level) -> None:
    """Make ``level.name`` a level of ``train.py`` and ``evaluate.py`` (with a ``conf/level`` file)."""
    if level.family not in ("driving", "selection"):
        raise ValueError(f"Level.family={level.family!r} is unknown: allowed 'driving' or 'selection'")
    LEVELS[level.name] = level


for _level in (Level("driving", "driving", _driving), Level("herd_driving", "driving", _herd_driving),
               Level("selection", "selection", _selection),
               Level("tracking", "selection", _selection, tracking=True),
               Level("scaling", "selection", _evaluate_only, eval_task=_topological, scaling=True)):
    register_level(_level)


def get_level(name: str) -> Level:
    from shepherd.config import ConfigError

    if name not in LEVELS:
        raise ConfigError(f"level.name={name!r} is unknown: allowed one of {sorted(LEVELS)}")
    return LEVELS[name]
