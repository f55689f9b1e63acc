"""PettingZoo adapter: API compliance, seeding, parity with the TorchRL env, episode end."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test
from tensordict import TensorDict

from shepherd.config import ConfigError, build_goal, build_scenario
from shepherd.envs import LEVELS, SelectionEnv, ShepherdEnv, ShepherdParallelEnv
from shepherd.physics.dynamics import PhysicsParams
from shepherd.physics.simulator import ScenarioParams
from shepherd.tasks.rewards import RewardParams

# Messages parallel_api_test emits as warnings (not failures) when the API is misused.
API_WARNINGS = ("Live agent was not given", "but was dead last turn", "No agents present",
                "should override the")
LEVEL_FILES = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "conf" / "level").glob("*.yaml"))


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


def api_test(env: ShepherdParallelEnv, steps: int = 30) -> None:
    """PettingZoo's ``parallel_api_test``, with its warnings of API misuse as failures, then a random
    episode of ``steps`` steps to its end in which every observation and state lies in its space:
    ``parallel_api_test`` does not check that (a float64, a short or a NaN observation passes it)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=2 * steps)  # episodes end inside the test
    api_issues = [str(w.message) for w in caught if any(s in str(w.message) for s in API_WARNINGS)]
    assert not api_issues, api_issues

    def check(obs: dict) -> None:
        for agent, o in obs.items():
            space = env.observation_space(agent)
            assert o.dtype == space.dtype and space.contains(o) and np.isfinite(o).all(), (agent, o)
        assert env.state_space.contains(env.state())

    obs, _ = env.reset(seed=1)
    assert set(obs) == set(env.possible_agents)
    for agent in env.possible_agents:
        env.action_space(agent).seed(0)
    for step in range(1, 4 * steps):
        check(obs)
        live = list(env.agents)
        obs, rewards, *_ = env.step({a: env.action_space(a).sample() for a in live})
        assert set(obs) == set(rewards) == set(live) and all(np.isfinite(r) for r in rewards.values())
        if not env.agents:
            break
    check(obs)
    assert step == steps, f"the episode of {steps} steps ended after {step}"


@pytest.mark.parametrize("n,m,level", [(2, 5, None), (1, 1, None), (2, 3, "selection")])
def test_parallel_api(n: int, m: int, level: str | None, shipped_driver) -> None:
    if level is None:
        env = ShepherdParallelEnv(short_scenario(n, m), seed=0)
    else:  # Discrete(M) actions over the frozen driver, one physics step per decision
        env = ShepherdParallelEnv.from_level(level, short_scenario(n, m), driver=shipped_driver(), seed=0)
    api_test(env)  # horizon is 30 steps


@pytest.mark.parametrize("level_file", LEVEL_FILES)
def test_parallel_api_on_every_level(level_file: str, compose, shipped_driver) -> None:
    """PettingZoo's API test on every level of ``conf/level``, as that file composes it (N, M, radii,
    goal trajectory), its horizon cut to 0.3 s so that episodes end inside the test. A level that trains
    is built by ``from_level`` over its training task (a selection level over the shipped herd driver);
    the scaling levels evaluate only, so ``from_level`` refuses them and they are built over their
    evaluation task (topological sensing)."""
    cfg = compose("evaluate", [f"level={level_file}"])
    # cut after validation: level=tracking refuses a horizon shorter than its goal's path
    scenario = dataclasses.replace(build_scenario(cfg.level, cfg.env), horizon=0.3)
    goal, name = build_goal(cfg.env), cfg.level.name
    level = LEVELS[name]
    if level_file.startswith("scaling"):
        with pytest.raises(ConfigError, match="level=scaling"):
            ShepherdParallelEnv.from_level(name, scenario)
        env = ShepherdParallelEnv(scenario, task=level.eval_task(scenario), goal=goal, seed=0)
    else:
        options = {"driver": shipped_driver("driving_herd")} if level.family == "selection" else {}
        env = ShepherdParallelEnv.from_level(name, scenario, goal=goal, seed=0, **options)
    assert len(env.possible_agents) == cfg.level.n_herders and env.scenario.n_targets == cfg.level.n_targets
    api_test(env)  # 30 steps of dt = 0.01 s per episode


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


def paired_envs(level: str, objective: str | None, scenario: ScenarioParams, seed: int, driver
                ) -> tuple[ShepherdEnv, ShepherdParallelEnv]:
    """The TorchRL env (batch 1) and the PettingZoo env of the same task, seeded alike."""
    if level == "driving":  # the plain task, through the constructors
        reward = RewardParams(objective=objective)
        return (ShepherdEnv(scenario, batch_size=1, reward=reward, seed=seed),
                ShepherdParallelEnv(scenario, reward=reward, seed=seed))
    if level == "selection":
        return (SelectionEnv(scenario, 1, driver, decision_steps=3, seed=seed),
                ShepherdParallelEnv.from_level("selection", scenario, driver=driver, decision_steps=3, seed=seed))
    task = LEVELS[level].train_task(scenario, RewardParams(objective="driving"), {})
    return (ShepherdEnv(scenario, batch_size=1, task=task, seed=seed),
            ShepherdParallelEnv.from_level(level, scenario, seed=seed))


@pytest.mark.parametrize("level, objective", [("driving", "selection"), ("driving", "driving"),
                                              ("selection", None), ("herd_driving", None)])
def test_matches_torchrl_env(level: str, objective: str | None, shipped_driver) -> None:
    n, m, seed = 3, 4, 7
    scenario = ScenarioParams(n_herders=n, n_targets=m)
    gen = torch.Generator().manual_seed(0)
    h0 = (torch.rand(n, 2, generator=gen) - 0.5) * 30.0
    t0 = (torch.rand(m, 2, generator=gen) - 0.5) * 30.0

    trl, pz = paired_envs(level, objective, scenario, seed, shipped_driver())
    td = trl.reset(TensorDict({"init_herder_pos": h0.unsqueeze(0), "init_target_pos": t0.unsqueeze(0)},
                              batch_size=[1]))
    obs, _ = pz.reset(options={"init_herder_pos": h0.numpy(), "init_target_pos": t0.numpy()})

    def check(td_obs: TensorDict, pz_obs: dict[str, np.ndarray]) -> None:
        ref = td_obs.get(("herders", "observation"))[0].numpy()
        got = np.stack([pz_obs[a] for a in pz.possible_agents])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
        np.testing.assert_allclose(pz.state(), td_obs.get("state")[0].numpy(), rtol=0, atol=1e-6)

    check(td, obs)
    np.testing.assert_allclose(obs["herder_1"][:2], h0[1].numpy(), atol=1e-6)
    if level != "herd_driving":  # herder 0 first, then the others in order, then all targets, all goal-relative
        np.testing.assert_allclose(obs["herder_1"][2:4], h0[0].numpy(), atol=1e-6)
        np.testing.assert_allclose(obs["herder_1"][2 * n:], t0.reshape(-1).numpy(), atol=1e-6)

    for _ in range(3):  # same seed and start: the noise and hence every later step agree too
        if level == "selection":
            u = torch.randint(0, m, (1, n), generator=gen)
            actions = {a: int(u[0, j]) for j, a in enumerate(pz.possible_agents)}
        else:
            u = (torch.rand(1, n, 2, generator=gen) - 0.5) * 30.0  # beyond v_h on purpose: both clip
            actions = {a: u[0, j].numpy() for j, a in enumerate(pz.possible_agents)}
        td.set(("herders", "action"), u)
        td = trl.step(td).get("next")
        obs, rew, *_ = pz.step(actions)
        check(td, obs)
        ref_rew = td.get(("herders", "reward"))[0, :, 0].numpy()
        np.testing.assert_allclose([rew[a] for a in pz.possible_agents], ref_rew, rtol=1e-6, atol=1e-6)
        assert np.abs(ref_rew).max() > 0, "rewards that are all zero would compare nothing"
        td = td.exclude(("herders", "reward"))


def test_driving_reward_selection_none_is_nearest_target_and_minus_one_is_target_0() -> None:
    """``selected=None`` scores each herder against its nearest target, as the TorchRL env without
    a ``selected`` key does; ``-1`` (no target) is scored against target 0, in both envs."""
    scenario, reward = ScenarioParams(n_herders=2, n_targets=3), RewardParams(objective="driving")
    herders = np.array([[10.0, 0.0], [-10.0, 0.0]], dtype=np.float32)
    targets = np.array([[0.0, 20.0], [-12.0, 0.0], [11.0, 1.0]], dtype=np.float32)

    def petting_zoo(selected) -> list[float]:
        env = ShepherdParallelEnv(scenario, reward=reward, seed=0)
        env.reset(options={"init_herder_pos": herders, "init_target_pos": targets})
        env.selected = None if selected is None else np.array(selected)
        return list(env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})[1].values())

    def torchrl(selected) -> list[float]:
        env = ShepherdEnv(scenario, 1, reward=reward, seed=0)
        td = env.reset(TensorDict({"init_herder_pos": torch.from_numpy(herders)[None],
                                   "init_target_pos": torch.from_numpy(targets)[None]}, batch_size=[1]))
        td.set(("herders", "action"), torch.zeros(1, 2, 2))
        if selected is not None:
            td.set(("herders", "selected"), torch.tensor([selected]))
        return env.step(td)["next", "herders", "reward"][0, :, 0].tolist()

    nearest = [2, 1]  # herder 0 is nearest to target 2, herder 1 to target 1
    for selected, same_as in ((None, nearest), ([-1, -1], [0, 0])):
        assert petting_zoo(selected) == pytest.approx(torchrl(selected), abs=1e-6)
        assert torchrl(selected) == pytest.approx(torchrl(same_as), abs=1e-6)
    assert torchrl(None) != pytest.approx(torchrl([0, 0]), abs=1e-3)


def test_episode_terminates_when_targets_held_in_goal() -> None:
    # No noise and herders far away: targets started in the goal stay there.
    physics = dataclasses.replace(PhysicsParams(), sigma=0.0)
    scenario = ScenarioParams(n_herders=2, n_targets=3, containment_time=0.05, physics=physics)
    env = ShepherdParallelEnv(scenario, seed=0)
    targets = np.array([[0.5, 0.0], [-1.0, 1.0], [0.0, -2.0]], dtype=np.float32)
    herders = np.array([[20.0, 0.0], [-20.0, 0.0]], dtype=np.float32)
    _, infos = env.reset(options={"init_herder_pos": herders, "init_target_pos": targets})
    assert infos["herder_0"]["chi"] == 1.0
    zero = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    steps = 0
    while env.agents:
        _, rew, term, trunc, infos = env.step(zero)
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
        import shepherd.viz.render  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="shepherd.viz.render"):
            env.render()
        return
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[-1] == 3
