"""Task definitions (shepherd/tasks): the decision schedule, the observation layout helpers,
the batched driver call of the selection task and the reward each task accepts."""

from __future__ import annotations

import pytest
import torch

from shepherd.envs.levels import p2p_chooser
from shepherd.physics import ScenarioParams
from shepherd.tasks import (DecisionSchedule, HerdDrivingTask, RewardParams, SelectionTask, drive_selected,
                            herder_observations, observation_permutation)


def test_decision_schedule_holds_choices_and_restarts_on_decide() -> None:
    s = DecisionSchedule(3)
    assert s.decision_steps == 3 and DecisionSchedule(0).decision_steps == 1
    assert s.due(2, 1, torch.device("cpu")).tolist() == [True, True]  # nothing decided yet
    first = torch.tensor([[1], [2]])
    assert torch.equal(s.update(torch.tensor([True, True]), first), first)
    for _ in range(2):  # held for the next two steps
        due = s.due(2, 1, torch.device("cpu"))
        assert not due.any()
        assert torch.equal(s.update(due, torch.tensor([[7], [7]])), first)
    assert s.due(2, 1, torch.device("cpu")).all()
    # a reset of env 1 decides afresh there only, and restarts its period
    assert s.decide(torch.tensor([False, True]), torch.tensor([[5], [6]])).tolist() == [[1], [6]]
    assert s.age.tolist() == [3, 1]
    s.reset(torch.tensor([False, True]))
    assert s.due(2, 1, torch.device("cpu")).tolist() == [True, True]
    s.reset(None)
    assert s.selected is None and s.age is None


def test_lazy_update_computes_fresh_choices_only_when_some_environment_is_due() -> None:
    lazy, eager = DecisionSchedule(2), DecisionSchedule(2)
    calls = []

    def fresh(value):
        def make():
            calls.append(value)
            return torch.tensor([[value], [value + 1]])
        return make

    for step in range(5):
        due = lazy.due(2, 1, torch.device("cpu"))
        assert torch.equal(due, eager.due(2, 1, torch.device("cpu")))
        got = lazy.update_lazily(due, fresh(10 * step))
        assert torch.equal(got, eager.update(due, torch.tensor([[10 * step], [10 * step + 1]])))
        assert torch.equal(lazy.age, eager.age)
    assert calls == [0, 20, 40]  # steps 1 and 3 decided nothing
    lazy.update_lazily(lazy.due(2, 1, torch.device("cpu")), fresh(-1))  # nobody due: ages 2, 2
    lazy.decide(torch.tensor([False, True]), torch.tensor([[8], [9]]))  # env 1 restarts: envs now differ
    due = lazy.due(2, 1, torch.device("cpu"))
    assert due.tolist() == [True, False]
    assert lazy.update_lazily(due, fresh(50)).tolist() == [[50], [9]] and calls[-1] == 50


def test_observation_layout_helpers() -> None:
    assert observation_permutation(3).tolist() == [[0, 1, 2], [1, 0, 2], [2, 0, 1]]
    h = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
    t = torch.tensor([[[5.0, 6.0]]])
    obs = herder_observations(h, t, observation_permutation(2))
    assert obs.tolist() == [[[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [3.0, 4.0, 1.0, 2.0, 5.0, 6.0]]]


def test_batched_driving_matches_per_herder_calls(shipped_driver) -> None:
    driver = shipped_driver("driving_ppo")
    g = torch.Generator().manual_seed(0)
    herders, targets = torch.randn(6, 3, 2, generator=g) * 10, torch.randn(6, 5, 2, generator=g) * 10
    selected = torch.randint(0, 5, (6, 3), generator=g)
    batched = drive_selected(driver, herders, targets, selected)
    for b in range(6):
        for j in range(3):
            single = driver(herders[b, j].unsqueeze(0), targets[b, selected[b, j]].unsqueeze(0))[0]
            torch.testing.assert_close(batched[b, j], single)


def test_tasks_check_their_reward_objective(shipped_driver) -> None:
    scenario = ScenarioParams()
    chooser, steps = p2p_chooser(scenario)
    assert SelectionTask(scenario, shipped_driver()).reward_params.objective == "selection"
    assert HerdDrivingTask(scenario, chooser, steps).reward_params.objective == "driving"
    with pytest.raises(ValueError, match="reward.objective='driving'"):
        SelectionTask(scenario, shipped_driver(), reward=RewardParams(objective="driving"))
    with pytest.raises(ValueError, match="reward.objective='selection'"):
        HerdDrivingTask(scenario, chooser, steps, RewardParams(objective="selection"))


def test_duplicate_choices_counts_the_other_herders_on_the_same_target() -> None:
    from shepherd.tasks.rewards import duplicate_choices

    selected = torch.tensor([[0, 0, 1], [2, 2, 2], [0, 1, 2]])
    assert duplicate_choices(selected).tolist() == [[1.0, 1.0, 0.0], [2.0, 2.0, 2.0], [0.0, 0.0, 0.0]]


def test_duplicate_penalty_is_k_dup_per_running_step_and_per_duplicate(shipped_driver) -> None:
    """Two copies of one state stepped with the same choices and noise: the rewards differ by
    exactly k_dup x (other herders on the same target) x (physics steps of the decision)."""
    from shepherd.physics import ShepherdSim

    scenario = ScenarioParams(n_herders=3, n_targets=5)
    rewards = []
    for k_dup in (0.0, 0.25):
        task = SelectionTask(scenario, shipped_driver(), decision_steps=3,
                             reward=RewardParams(objective="selection", k_dup=k_dup))
        sim = ShepherdSim(scenario, 2, seed=4)
        sim.reset()
        rewards.append(task.step(sim, torch.tensor([[1, 1, 4], [0, 2, 3]]))[0])
    extra = torch.tensor([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]) * 0.25 * 3
    torch.testing.assert_close(rewards[0] - rewards[1], extra)
    assert (rewards[0] < 0).all()  # the shared excess-distance term is there in both
    with pytest.raises(ValueError, match="reward.k_dup=-1"):
        RewardParams(objective="selection", k_dup=-1)
    with pytest.raises(ValueError, match="k_dup > 0 needs the herders' choices"):
        from shepherd.tasks.rewards import herder_rewards
        herder_rewards(sim, RewardParams(objective="selection", k_dup=0.1), None)


def test_selection_task_steps_through_the_herder_separation(shipped_driver) -> None:
    """``separation`` (algo.herder_separation) filters the driver's velocities exactly as the deployed
    hierarchy does: the same state stepped by hand through ``separate`` gives the same positions, and
    two herders 1 m apart chasing one target end up farther apart than without the filter."""
    from shepherd.physics import ShepherdSim
    from shepherd.tasks import drive_selected
    from shepherd.tasks.base import goal_frame
    from shepherd.tasks.separation import separate

    scenario = ScenarioParams(n_herders=2, n_targets=5)
    herders = torch.tensor([[[8.0, 0.0], [8.0, 1.0]]])
    targets = torch.tensor([[[12.0, 0.5], [0.0, 9.0], [-9.0, 0.0], [0.0, -9.0], [3.0, 3.0]]])
    choice = torch.tensor([[0, 0]])  # both on the target behind them: each heads for the other's push point

    def fresh() -> ShepherdSim:
        sim = ShepherdSim(scenario, 1, seed=3)
        sim.reset(herders=herders.clone(), targets=targets.clone())
        return sim

    apart = {}
    for distance in (0.0, 2.0):
        sim = fresh()
        SelectionTask(scenario, shipped_driver(), decision_steps=4, separation=distance).step(sim, choice)
        by_hand = fresh()
        for _ in range(4):
            h, t = goal_frame(by_hand)
            by_hand.step(separate(h, drive_selected(shipped_driver(), h, t, choice, scenario.goal_radius), distance,
                                  scenario.physics.v_h))
        torch.testing.assert_close(sim.herders, by_hand.herders, rtol=0, atol=0)
        apart[distance] = float((sim.herders[0, 0] - sim.herders[0, 1]).norm())
    assert apart[2.0] > apart[0.0]
    with pytest.raises(ValueError, match="separation=-1"):
        SelectionTask(scenario, shipped_driver(), separation=-1.0)
