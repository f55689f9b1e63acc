"""Topological sensing (level=scaling): the k-nearest observation against a brute-force
per-herder computation, and the selector's choice mapped back to the global target."""

from __future__ import annotations

import pytest
import torch

from shepherd.controllers import HierarchicalController
from shepherd.envs import ShepherdEnv
from shepherd.physics import ScenarioParams
from shepherd.policy_io import load_hierarchy, shipped_policy_path
from shepherd.tasks import TopologicalTask, nearest_neighbours


def test_nearest_neighbours_match_a_brute_force_loop():
    g = torch.Generator().manual_seed(0)
    herders, targets = torch.randn(3, 5, 2, generator=g) * 20, torch.randn(3, 50, 2, generator=g) * 20
    other, seen = nearest_neighbours(herders, targets, 5)
    for b in range(3):
        for j in range(5):
            d_h = [((herders[b, i] - herders[b, j]).norm().item(), i) for i in range(5) if i != j]
            assert other[b, j].item() == min(d_h)[1]
            d_t = sorted(((targets[b, i] - herders[b, j]).norm().item(), i) for i in range(50))
            assert seen[b, j].tolist() == [i for _, i in d_t[:5]]


def test_observation_is_the_two_by_five_layout_of_the_nearest_agents():
    sc = ScenarioParams(n_herders=5, n_targets=50, sensed_targets=5)
    env = ShepherdEnv(sc, 2, task=TopologicalTask(sc, k=5), seed=0)
    td = env.reset()
    obs, idx = td["herders", "observation"], td["herders", "target_index"]
    assert obs.shape == (2, 5, 14) and idx.shape == (2, 5, 5)
    from torchrl.envs.utils import check_env_specs

    check_env_specs(env)  # extra_keys() declares what observations() returns
    h, t = td["herder_pos"] - td["goal_center"].unsqueeze(1), td["target_pos"] - td["goal_center"].unsqueeze(1)
    for b in range(2):
        for j in range(5):
            row = obs[b, j].reshape(7, 2)
            assert torch.equal(row[0], h[b, j])
            assert torch.equal(row[2:], t[b, idx[b, j]])  # the 5 sensed targets, nearest first
            dist = (row[2:] - h[b, j]).norm(dim=-1)
            assert torch.all(dist[1:] >= dist[:-1])


@pytest.mark.parametrize("shipped", ["selection_mappo_paper", "selection_dqn_ps"])
def test_the_shipped_selector_chooses_among_the_sensed_targets(shipped: str):
    """A shipped 2x5 MLP selector (the set selector builds its own view instead) under topological
    sensing picks a slot among the env's sensed targets, which the controller maps to the global one."""
    sc = ScenarioParams(n_herders=5, n_targets=50, sensed_targets=5)
    env = ShepherdEnv(sc, 3, task=TopologicalTask(sc, k=5), seed=1)
    selector, driver = load_hierarchy(shipped_policy_path(shipped))
    assert not getattr(selector.net, "size_agnostic", False)
    assert (selector.n_herders, selector.n_targets) == (2, 5)
    ctrl = HierarchicalController(sc, selector, driver, sensed_targets=5)
    td = ctrl(env.reset())
    chosen, sensed = td["herders", "selected"], td["herders", "target_index"]
    local = selector(td["herders", "observation"])
    assert torch.equal(chosen, sensed.gather(-1, local.unsqueeze(-1)).squeeze(-1))
    # a herder's choice depends on its own row only: the 5-herder call equals per-herder calls
    rows = td["herders", "observation"]
    single = torch.stack([selector(rows[:, j:j + 1].expand(-1, 2, -1))[:, 0] for j in range(5)], dim=-1)
    assert torch.equal(local, single)


def test_sensing_needs_enough_agents():
    with pytest.raises(ValueError, match="n_targets"):
        TopologicalTask(ScenarioParams(n_herders=5, n_targets=4), k=5)
    with pytest.raises(ValueError, match="n_herders"):
        TopologicalTask(ScenarioParams(n_herders=1, n_targets=9), k=5)
