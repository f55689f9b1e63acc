"""PettingZoo adapter: API compliance, seeding, parity with the TorchRL env, episode end."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test
from tensordict import TensorDict

from shepherd.envs.pettingzoo_env import ShepherdParallelEnv
from shepherd.envs.rewards import RewardParams
from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.physics.dynamics import PhysicsParams
from shepherd.physics.simulator import ScenarioParams

# Messages parallel_api_test emits as warnings (not failures) when the API is misused.
API_WARNINGS = ("Live agent was not given", "but was dead last turn", "No agents present",
                "should override the")


def short_scenario(n: int, m: int, horizon: float = 0.3) -> ScenarioParams:
    """A scenario whose episodes truncate after ``horizon`` s, so the API test sees agents leave."""
    return ScenarioParams(n_herders=n, n_targets=m, horizon=horizon)


def rollout(env: ShepherdParallelEnv, seed: int | None, actions: list[np.ndarray]) -> list[dict[str, np.ndarray]]:
    """Observations after reset and after each joint action ``[N, 2]`` (m/s)."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for u in actions:
        obs, *_ = env.step({a: u[j] for j, a in enumerate(env.possible_agents)})
        out.append(obs)
    return out


@pytest.mark.parametrize("n,m", [(2, 5), (1, 1)])
def test_parallel_api(n: int, m: int) -> None:
    env = ShepherdParallelEnv(short_scenario(n, m), seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=60)  # horizon is 30 steps: episodes end inside the test
    api_issues = [str(w.message) for w in caught if any(s in str(w.message) for s in API_WARNINGS)]
    assert not api_issues, api_issues


@pytest.mark.parametrize("n,m", [(2, 5), (1, 1)])
def test_spaces_and_observations(n: int, m: int) -> None:
    env = ShepherdParallelEnv(ScenarioParams(n_herders=n, n_targets=m), seed=1)
    assert env.possible_agents == [f"herder_{j}" for j in range(n)]
    assert env.agents == []
    obs, infos = env.reset()
    assert env.agents == env.possible_agents
    v_h = env.scenario.physics.v_h
    for a in env.agents:
        space = env.observation_space(a)
        assert space.shape == (2 * (n + m),) and space.dtype == np.float32
        assert obs[a].dtype == np.float32 and space.contains(obs[a])
        act = env.action_space(a)
        assert act.shape == (2,) and act.dtype == np.float32
        assert np.all(act.low == -v_h) and np.all(act.high == v_h)
        assert 0.0 <= infos[a]["chi"] <= 1.0 and infos[a]["time"] == 0.0
    assert env.state().shape == (2 * (n + m),)


def test_seeding_is_deterministic() -> None:
    scenario = ScenarioParams(n_herders=2, n_targets=5)
    gen = np.random.default_rng(0)
    actions = [gen.uniform(-12, 12, size=(2, 2)).astype(np.float32) for _ in range(5)]
    # Different constructor seeds: reset(seed=...) alone must fix the episode.
    a = rollout(ShepherdParallelEnv(scenario, seed=1), 123, actions)
    b = rollout(ShepherdParallelEnv(scenario, seed=2), 123, actions)
    for oa, ob in zip(a, b):
        for agent in oa:
            np.testing.assert_array_equal(oa[agent], ob[agent])
    # Reseeding the same env replays the episode; another seed gives another one.
    env = ShepherdParallelEnv(scenario)
    c = rollout(env, 123, actions)
    d = rollout(env, 123, actions)
    e = rollout(env, 124, actions)
    np.testing.assert_array_equal(c[-1]["herder_1"], d[-1]["herder_1"])
    np.testing.assert_array_equal(a[-1]["herder_1"], c[-1]["herder_1"])
    assert not np.array_equal(c[0]["herder_0"], e[0]["herder_0"])


@pytest.mark.parametrize("kind", ["selection", "driving"])
def test_matches_torchrl_env(kind: str) -> None:
    n, m, seed = 3, 4, 7
    scenario = ScenarioParams(n_herders=n, n_targets=m)
    reward = RewardParams(kind=kind)
    gen = torch.Generator().manual_seed(0)
    h0 = (torch.rand(n, 2, generator=gen) - 0.5) * 30.0
    t0 = (torch.rand(m, 2, generator=gen) - 0.5) * 30.0

    trl = ShepherdEnv(scenario, batch_size=1, reward=reward, seed=seed)
    td = trl.reset(TensorDict({"init_herder_pos": h0.unsqueeze(0), "init_target_pos": t0.unsqueeze(0)},
                              batch_size=[1]))
    pz = ShepherdParallelEnv(scenario, reward=reward, seed=seed)
    obs, _ = pz.reset(options={"init_herder_pos": h0.numpy(), "init_target_pos": t0.numpy()})

    def check(td_obs: TensorDict, pz_obs: dict[str, np.ndarray]) -> None:
        ref = td_obs.get(("herders", "observation"))[0].numpy()
        got = np.stack([pz_obs[a] for a in pz.possible_agents])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
        np.testing.assert_allclose(pz.state(), td_obs.get("state")[0].numpy(), rtol=0, atol=1e-6)

    check(td, obs)
    # Herder 0 first, then the others in order, then all targets, all goal-relative.
    np.testing.assert_allclose(obs["herder_1"][:2], h0[1].numpy(), atol=1e-6)
    np.testing.assert_allclose(obs["herder_1"][2:4], h0[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(obs["herder_1"][2 * n:], t0.reshape(-1).numpy(), atol=1e-6)

    for _ in range(3):  # same seed and start: the noise and hence every later step agree too
        u = (torch.rand(1, n, 2, generator=gen) - 0.5) * 30.0  # beyond v_h on purpose: both clip
        td.set(("herders", "action"), u)
        td = trl.step(td).get("next")
        obs, rew, *_ = pz.step({a: u[0, j].numpy() for j, a in enumerate(pz.possible_agents)})
        check(td, obs)
        ref_rew = td.get(("herders", "reward"))[0, :, 0].numpy()
        np.testing.assert_allclose([rew[a] for a in pz.possible_agents], ref_rew, rtol=1e-6, atol=1e-6)
        td = td.exclude(("herders", "reward"))


def test_episode_terminates_when_targets_held_in_goal() -> None:
    # No noise and herders far away: targets started in the goal stay there.
    physics = dataclasses.replace(PhysicsParams(), sigma=0.0)
    scenario = ScenarioParams(n_herders=2, n_targets=3, containment_time=0.05, physics=physics)
    env = ShepherdParallelEnv(scenario, seed=0)
    targets = np.array([[0.5, 0.0], [-1.0, 1.0], [0.0, -2.0]], dtype=np.float32)
    herders = np.array([[20.0, 0.0], [-20.0, 0.0]], dtype=np.float32)
    obs, infos = env.reset(options={"init_herder_pos": herders, "init_target_pos": targets})
    assert infos["herder_0"]["chi"] == 1.0
    zero = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    steps = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step(zero)
        steps += 1
        assert not any(trunc.values())
        assert steps <= scenario.containment_steps
    assert steps == scenario.containment_steps
    assert set(term) == set(env.possible_agents) and all(term.values())
    assert all(info["chi"] == 1.0 for info in infos.values())
    assert all(r == 0.0 for r in rew.values())  # selection reward: nothing outside the goal
    with pytest.raises(RuntimeError):
        env.step(zero)


def test_truncation_at_horizon() -> None:
    env = ShepherdParallelEnv(short_scenario(1, 2, horizon=0.05), seed=3)
    env.reset()
    for _ in range(5):
        _, _, term, trunc, _ = env.step({"herder_0": np.zeros(2, np.float32)})
    assert trunc == {"herder_0": True} and term == {"herder_0": False}
    assert env.agents == []


def test_bad_inputs() -> None:
    with pytest.raises(ValueError):
        ShepherdParallelEnv(render_mode="human")
    env = ShepherdParallelEnv(ScenarioParams(n_herders=2, n_targets=1))
    with pytest.raises(RuntimeError):  # never reset
        env.step({})
    with pytest.raises(ValueError):
        env.reset(options={"init_herder_pos": np.zeros((3, 2))})
    env.reset()
    with pytest.raises(ValueError):
        env.step({"herder_0": np.zeros(3)})
    with pytest.raises(ValueError):
        env.step({"herder_9": np.zeros(2)})


def test_render() -> None:
    with pytest.warns(UserWarning, match="render_mode"):
        assert ShepherdParallelEnv().render() is None
    env = ShepherdParallelEnv(ScenarioParams(n_herders=2, n_targets=3), render_mode="rgb_array")
    env.reset(seed=0)
    try:
        import shepherd.envs.render  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="shepherd.envs.render"):
            env.render()
        return
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[-1] == 3
