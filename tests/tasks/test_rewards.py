"""The shared per-herder reward dispatch used by the TorchRL and PettingZoo envs."""

import pytest
import torch

from shepherd.physics import ScenarioParams, ShepherdSim
from shepherd.tasks.rewards import OBJECTIVES, RewardParams, driving_reward, herder_rewards


def test_driving_reward_without_selection_scores_each_herder_against_its_nearest_target() -> None:
    sim = ShepherdSim(ScenarioParams(n_herders=2, n_targets=3), 1)
    sim.reset(herders=torch.tensor([[[10.0, 0.0], [-10.0, 0.0]]]),
              targets=torch.tensor([[[0.0, 20.0], [-12.0, 0.0], [11.0, 1.0]]]))
    r = RewardParams(objective="driving")
    got = herder_rewards(sim, r, None)
    driven = sim.targets[:, [2, 1]]  # herder 0 is nearest to target 2, herder 1 to target 1
    expected = driving_reward(sim.herders, driven, sim.last_u, sim.goal_center(), 5.0, r)
    torch.testing.assert_close(got, expected)
    # an explicit selection wins over the nearest-target default
    chosen = herder_rewards(sim, r, torch.tensor([[0, 0]]))
    torch.testing.assert_close(chosen, driving_reward(sim.herders, sim.targets[:, [0, 0]], sim.last_u,
                                                      sim.goal_center(), 5.0, r))
    assert not torch.allclose(chosen, got)


def test_unknown_objective_is_rejected_at_construction() -> None:
    assert OBJECTIVES == ("driving", "selection")
    assert RewardParams().objective == "selection"
    with pytest.raises(ValueError, match="objective='foo'"):
        RewardParams(objective="foo")
