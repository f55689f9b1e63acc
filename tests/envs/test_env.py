"""Tests of the TorchRL environment and the simulator's episode bookkeeping.

Checked against the paper: termination after all targets stayed in the goal for
``containment_time``, truncation at the horizon, the driving reward (eq. reward_1H1T), the
global target-selection reward (eq. reward_L2) and the observation layout of the
target-selection policy (own position, the other herders, all targets; goal-relative).
"""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import check_env_specs, step_mdp

from shepherd.envs import ShepherdEnv
from shepherd.tasks.rewards import RewardParams
from shepherd.physics.dynamics import PhysicsParams
from shepherd.physics.goal import LinearGoal
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

FAR = 1000.0  # m: a herder this far away accelerates targets by beta/r^2 = 4e-5 m/s^2


def make_env(n=2, m=5, batch=4, *, seed=0, reward=None, goal=None, **scenario_kw) -> ShepherdEnv:
    physics = scenario_kw.pop("physics", PhysicsParams())
    sc = ScenarioParams(n_herders=n, n_targets=m, physics=physics, **scenario_kw)
    return ShepherdEnv(sc, batch_size=batch, seed=seed, reward=reward, goal=goal)


def reset_at(env: ShepherdEnv, herders: torch.Tensor, targets: torch.Tensor) -> TensorDict:
    """Reset every env to explicit start positions ``[B, N, 2]``, ``[B, M, 2]``."""
    b = env.batch_size[0]
    td = TensorDict({"init_herder_pos": herders.expand(b, *herders.shape[-2:]).clone(),
                     "init_target_pos": targets.expand(b, *targets.shape[-2:]).clone()}, batch_size=[b])
    return env.reset(td)


def action(env: ShepherdEnv, u: torch.Tensor, td: TensorDict | None = None, selected: torch.Tensor | None = None):
    b = env.batch_size[0]
    n = env.scenario.n_herders
    herders = {"action": u.expand(b, n, 2).clone()}
    if selected is not None:
        herders["selected"] = selected.expand(b, n).clone()
    out = TensorDict({"herders": TensorDict(herders, batch_size=[b, n])}, batch_size=[b])
    if td is not None:
        out = td.clone().update(out)
    return out


def zero_action(env: ShepherdEnv, td: TensorDict | None = None):
    return action(env, torch.zeros(env.scenario.n_herders, 2), td)


# --------------------------------------------------------------------------- specs
@pytest.mark.parametrize(
    "n, m, objective",
    [(2, 5, "selection"), (1, 1, "selection"), (1, 1, "driving"), (2, 5, "driving")],
)
def test_check_env_specs(n, m, objective):
    env = make_env(n, m, batch=3, reward=RewardParams(objective=objective))
    check_env_specs(env, seed=0)


def test_check_env_specs_moving_goal():
    env = make_env(2, 5, batch=2, goal=LinearGoal(start=(1.0, -2.0), velocity=(0.1, 0.2)))
    check_env_specs(env, seed=0)


def test_output_shapes():
    env = make_env(2, 5, batch=3)
    td = env.reset()
    assert td["herders", "observation"].shape == (3, 2, 14)
    assert td["state"].shape == (3, 14)
    out = env.step(env.rand_action(td))
    assert out["next", "herders", "reward"].shape == (3, 2, 1)
    for key in ("done", "terminated", "truncated"):
        assert out["next", key].shape == (3, 1) and out["next", key].dtype == torch.bool


# --------------------------------------------------------------------------- partial reset
def test_partial_reset_only_changes_flagged_envs():
    env = make_env(2, 5, batch=4, seed=11)
    td = env.reset()
    for _ in range(3):
        td = step_mdp(env.step(env.rand_action(td)))
    assert torch.allclose(td["time"].flatten(), torch.full((4,), 0.03))
    before = {k: td[k].clone() for k in ("herder_pos", "target_pos", "target_vel", "time", "state")}
    before_obs = td["herders", "observation"].clone()
    sim_before = (env.sim.herders.clone(), env.sim.targets.clone(), env.sim.velocities.clone())

    flags = torch.tensor([True, False, True, False])
    td["_reset"] = flags.unsqueeze(-1)
    td = env.reset(td)
    keep = ~flags
    # the simulator state: untouched where not flagged ...
    assert torch.equal(env.sim.herders[keep], sim_before[0][keep])
    assert torch.equal(env.sim.targets[keep], sim_before[1][keep])
    assert torch.equal(env.sim.velocities[keep], sim_before[2][keep])
    assert torch.equal(env.sim.step_count, torch.tensor([0, 3, 0, 3]))
    # ... and fresh where flagged: new start positions inside the start disk, targets at rest
    assert not torch.allclose(env.sim.herders[flags], sim_before[0][flags])
    assert not torch.allclose(env.sim.targets[flags], sim_before[1][flags])
    assert torch.equal(env.sim.velocities[flags], torch.zeros_like(env.sim.velocities[flags]))
    start = torch.cat([env.sim.herders[flags], env.sim.targets[flags]], dim=1)
    assert (start.norm(dim=-1) <= env.scenario.start_radius * (1 + 1e-6)).all()
    # the returned tensordict agrees with the simulator everywhere
    assert torch.equal(td["herder_pos"], env.sim.herders)
    assert torch.equal(td["target_pos"], env.sim.targets)
    assert torch.allclose(td["time"].flatten(), torch.tensor([0.0, 0.03, 0.0, 0.03]))
    for k, v in before.items():
        assert torch.equal(td[k][keep], v[keep]), k
    assert torch.equal(td["herders", "observation"][keep], before_obs[keep])
    assert not td["done"][flags].any()
    # the step counters restart for the flagged envs only
    td = step_mdp(env.step(env.rand_action(td)))
    assert torch.allclose(td["time"].flatten(), torch.tensor([0.01, 0.04, 0.01, 0.04]))
    assert torch.equal(env.sim.step_count, torch.tensor([1, 4, 1, 4]))


def test_partial_reset_restarts_truncation_clock():
    env = make_env(1, 1, batch=2, horizon=0.05, physics=PhysicsParams(dt=0.01))
    td = reset_at(env, torch.tensor([[FAR, 0.0]]), torch.tensor([[20.0, 0.0]]))
    for _ in range(2):
        td = step_mdp(env.step(zero_action(env, td)))
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    truncated_at = [None, None]
    for k in range(1, 8):
        td = step_mdp(env.step(zero_action(env, td)))
        for i in range(2):
            if truncated_at[i] is None and td["truncated"][i].item():
                truncated_at[i] = k
    assert truncated_at == [5, 3]  # env 0 restarted its 5-step horizon, env 1 had 3 steps left


# --------------------------------------------------------------------------- seeding
def rollout_with(env: ShepherdEnv, actions: torch.Tensor) -> list[TensorDict]:
    td = env.reset()
    out = [td.clone()]
    for u in actions:
        td = step_mdp(env.step(action(env, u, td)))
        out.append(td.clone())
    return out


def test_same_seed_same_rollout_different_seed_differs():
    g = torch.Generator().manual_seed(0)
    actions = (torch.rand(25, 4, 2, 2, generator=g) - 0.5) * 30.0  # [T, B, N, 2], some beyond v_h
    a = rollout_with(make_env(2, 5, batch=4, seed=7), actions)
    b = rollout_with(make_env(2, 5, batch=4, seed=7), actions)
    c = rollout_with(make_env(2, 5, batch=4, seed=8), actions)
    env_d = make_env(2, 5, batch=4, seed=0)
    env_d.set_seed(7)  # seeding after construction is the same as seeding at construction
    d = rollout_with(env_d, actions)
    keys = ["herder_pos", "target_pos", "target_vel", "state", ("herders", "observation")]
    for x, y, w in zip(a, b, d):
        for k in keys:
            assert torch.equal(x[k], y[k]), k
            assert torch.equal(x[k], w[k]), k
    assert not torch.allclose(a[0]["target_pos"], c[0]["target_pos"])  # initial conditions differ
    # with identical start positions, a different seed still gives different noise
    e1, e2 = make_env(1, 3, batch=2, seed=1), make_env(1, 3, batch=2, seed=2)
    h0, t0 = torch.tensor([[FAR, 0.0]]), torch.tensor([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    td1, td2 = reset_at(e1, h0, t0), reset_at(e2, h0, t0)
    assert torch.equal(td1["target_pos"], td2["target_pos"])
    for _ in range(3):
        td1, td2 = step_mdp(e1.step(zero_action(e1, td1))), step_mdp(e2.step(zero_action(e2, td2)))
    assert not torch.allclose(td1["target_vel"], td2["target_vel"])


# --------------------------------------------------------------------------- termination / truncation
QUIET = PhysicsParams(sigma=0.0)
CENTRE_TARGETS = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])  # well inside, > r_c apart


def run_flags(env: ShepherdEnv, td: TensorDict, steps: int) -> dict[str, list[bool]]:
    flags = {"terminated": [], "truncated": [], "done": []}
    for _ in range(steps):
        out = env.step(zero_action(env, td))
        for k in flags:
            flags[k].append(bool(out["next", k].all()))
            assert torch.equal(out["next", "done"], out["next", "terminated"] | out["next", "truncated"])
        td = step_mdp(out)
    return flags


@pytest.mark.parametrize("dt, containment_time", [(0.01, 0.5), (0.05, 0.3), (0.01, 1.0)])
def test_termination_exactly_after_containment_time(dt, containment_time):
    env = make_env(1, 3, batch=2, containment_time=containment_time, horizon=100.0,
                   physics=PhysicsParams(sigma=0.0, dt=dt))
    td = reset_at(env, torch.tensor([[FAR, 0.0]]), CENTRE_TARGETS)
    assert (td["chi"] == 1.0).all()
    assert not td["terminated"].any() and not td["done"].any()
    k_c = int(round(containment_time / dt))
    flags = run_flags(env, td, k_c + 3)
    # inside for k * dt seconds after step k: terminated first at k = containment_time / dt
    assert flags["terminated"].index(True) + 1 == k_c
    assert flags["terminated"][k_c - 1:] == [True] * 4
    assert not any(flags["truncated"])
    assert flags["done"] == flags["terminated"]
    assert torch.allclose(env.sim.targets[0], CENTRE_TARGETS, atol=1e-3)  # nothing moved them


def test_termination_needs_consecutive_containment():
    """'All targets remain within the goal region for Delta t_c': leaving the goal restarts the clock."""
    sc = ScenarioParams(n_herders=1, n_targets=3, containment_time=0.5, horizon=100.0, physics=QUIET)
    sim = ShepherdSim(sc, batch_size=1, seed=0)
    sim.reset(herders=torch.tensor([[[FAR, 0.0]]]), targets=CENTRE_TARGETS.unsqueeze(0).clone())
    u = torch.zeros(1, 1, 2)
    for _ in range(30):
        sim.step(u)
    assert not sim.terminated.any()
    saved = sim.targets.clone()
    sim.targets[0, 1] = torch.tensor([8.0, 0.0])  # one target escapes ...
    sim.step(u)
    assert not sim.terminated.any()
    sim.targets = saved.clone()  # ... and is back: state 32 is the first inside state again
    first = None
    for step in range(32, 120):
        sim.step(u)
        if first is None and bool(sim.terminated[0]):
            first = step
    assert first == 32 + 50  # 0.5 s of uninterrupted containment after re-entering


def test_chi_star_allows_no_escaped_target_for_m5():
    # chi* = 0.99 with M = 5: four targets inside out of five is not "all inside"
    env = make_env(1, 5, batch=1, containment_time=0.05, horizon=100.0, physics=QUIET)
    targets = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [15.0, 0.0]])
    td = reset_at(env, torch.tensor([[FAR, 0.0]]), targets)
    assert td["chi"].item() == pytest.approx(0.8)
    flags = run_flags(env, td, 20)
    assert not any(flags["terminated"])


def test_truncation_at_horizon_when_targets_outside():
    env = make_env(1, 3, batch=2, containment_time=0.1, horizon=0.5, physics=QUIET)
    targets = torch.tensor([[20.0, 0.0], [0.0, 20.0], [-20.0, 0.0]])
    td = reset_at(env, torch.tensor([[FAR, 0.0]]), targets)
    flags = run_flags(env, td, 53)
    assert flags["truncated"].index(True) + 1 == 50  # horizon / dt steps
    assert flags["truncated"][49:] == [True] * 4
    assert not any(flags["terminated"])
    assert flags["done"] == flags["truncated"]


def test_default_scenario_step_counts():
    sc = ScenarioParams()
    assert sc.containment_steps == 1000 and sc.horizon_steps == 15000
    sc = ScenarioParams(containment_time=0.3, horizon=60.0, physics=PhysicsParams(dt=0.05))
    assert sc.containment_steps == 6 and sc.horizon_steps == 1200


def test_rollout_stops_when_done():
    env = make_env(1, 1, batch=2, containment_time=0.2, horizon=10.0, physics=QUIET)
    td = reset_at(env, torch.tensor([[FAR, 0.0]]), torch.tensor([[0.5, 0.5]]))
    policy = TensorDictModule(lambda obs: torch.zeros(*obs.shape[:-1], 2), in_keys=[("herders", "observation")],
                              out_keys=[("herders", "action")])
    traj = env.rollout(100, policy=policy, auto_reset=False, tensordict=td, break_when_any_done=True)
    assert traj.shape == (2, 20)
    assert traj["next", "done"][:, -1].all() and not traj["next", "done"][:, :-1].any()


# --------------------------------------------------------------------------- rewards
def test_selection_reward_is_global_excess_distance():
    r = RewardParams(objective="selection", k_t=0.37)
    env = make_env(2, 5, batch=2, reward=r, physics=QUIET)
    targets = torch.tensor([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0], [-12.0, 0.0], [0.0, -5.5]])
    herders = torch.tensor([[FAR, 0.0], [-FAR, 0.0]])
    td = reset_at(env, herders, targets)
    out = env.step(zero_action(env, td))
    rew = out["next", "herders", "reward"]
    # targets start at rest and positions move with the old velocity: they are still here
    assert torch.equal(out["next", "target_pos"], targets.expand(2, 5, 2))
    expected = -0.37 * (0.0 + 0.0 + 5.0 + 7.0 + 0.5)
    assert torch.allclose(rew, torch.full((2, 2, 1), expected), atol=1e-5)
    # shared by all herders
    assert torch.equal(rew[:, 0], rew[:, 1])
    # zero once every target is inside
    inside = torch.tensor([[0.0, 0.0], [1.5, 0.0], [0.0, -1.5], [-3.0, 3.0], [2.0, 4.5]])
    td = reset_at(env, herders, inside)
    out = env.step(zero_action(env, td))
    assert torch.equal(out["next", "herders", "reward"], torch.zeros(2, 2, 1))


def test_selection_reward_uses_goal_centre_at_time_of_the_next_state():
    goal = LinearGoal(start=(2.0, 1.0), velocity=(10.0, 0.0))
    env = make_env(2, 3, batch=1, reward=RewardParams(objective="selection", k_t=1.0), goal=goal, physics=QUIET)
    targets = torch.tensor([[2.0, 1.0], [12.0, 1.0], [2.0, -9.0]])
    td = reset_at(env, torch.tensor([[FAR, 0.0], [-FAR, 0.0]]), targets)
    out = env.step(zero_action(env, td))
    c = out["next", "goal_center"][0]
    assert torch.allclose(c, torch.tensor([2.1, 1.0]), atol=1e-5)
    excess = ((targets - c).norm(dim=-1) - 5.0).clamp_min(0.0).sum()
    assert torch.allclose(out["next", "herders", "reward"], torch.full((1, 2, 1), -excess.item()), atol=1e-5)


def driving_formula(h, t, u, c, rho, r: RewardParams) -> float:
    """Eq. (reward_1H1T), with |T| and 1[.] measured from the goal centre c."""
    tc, hc = (t - c).norm().item(), (h - c).norm().item()
    return (-r.k_a * (t - h).norm().item()
            - r.k_s * (tc - rho) * (tc > rho)
            - r.k_c * u.norm().item()
            - r.k_h * (hc <= rho))


@pytest.mark.parametrize(
    "h0, t0, u",
    [
        ((2.0, 0.0), (8.0, 6.0), (30.0, -50.0)),  # herder inside, target outside, saturated action
        ((-10.0, 0.0), (1.0, 1.0), (3.0, 4.0)),  # herder outside, target inside, in-bounds action
        ((-9.0, 9.0), (12.0, -7.0), (-100.0, 5.0)),  # both outside, one component saturated
    ],
)
def test_driving_reward_matches_paper(h0, t0, u):
    r = RewardParams(objective="driving", k_a=0.5, k_s=1.0, k_c=0.1, k_h=5.0)  # the DQN gains
    env = make_env(1, 1, batch=1, reward=r, physics=QUIET)
    td = reset_at(env, torch.tensor([h0]), torch.tensor([t0]))
    u = torch.tensor([u])
    out = env.step(action(env, u, td))
    h1, t1 = out["next", "herder_pos"][0, 0], out["next", "target_pos"][0, 0]
    u_clip = u.clamp(-12.0, 12.0)[0]
    assert torch.allclose(h1, torch.tensor(h0) + u_clip * 0.01, atol=1e-5)
    assert torch.allclose(t1, torch.tensor(t0))
    expected = driving_formula(h1, t1, u_clip, torch.zeros(2), 5.0, r)
    got = out["next", "herders", "reward"].item()
    assert got == pytest.approx(expected, abs=1e-4)
    # the control-effort term sees the clipped action, not the request
    if (u.abs() > 12.0).any():
        unclipped = driving_formula(h1, t1, u[0], torch.zeros(2), 5.0, r)
        assert abs(got - unclipped) > 1e-2
    assert torch.equal(env.sim.last_u, u.clamp(-12.0, 12.0).unsqueeze(0))


def test_driving_reward_hand_computed_value():
    r = RewardParams(objective="driving")  # PPO gains: k_a 0.05, k_s 0.1, k_c 0.001, k_h 5
    env = make_env(1, 1, batch=1, reward=r, physics=QUIET)
    td = reset_at(env, torch.tensor([[0.0, 0.0]]), torch.tensor([[6.0, 8.0]]))
    out = env.step(action(env, torch.tensor([[1200.0, 0.0]]), td))
    # H = (0.12, 0), inside; T = (6, 8), |T| = 10; u = (12, 0)
    d = math.hypot(6.0 - 0.12, 8.0)
    expected = -0.05 * d - 0.1 * 5.0 - 0.001 * 12.0 - 5.0
    assert out["next", "herders", "reward"].item() == pytest.approx(expected, abs=1e-5)


def test_driving_reward_uses_each_herders_selected_target():
    r = RewardParams(objective="driving", k_a=0.5, k_s=1.0, k_c=0.1, k_h=5.0)
    env = make_env(2, 5, batch=1, reward=r, physics=QUIET)
    targets = torch.tensor([[20.0, 0.0], [0.0, 15.0], [-8.0, -6.0], [1.0, 1.0], [0.0, -30.0]])
    herders = torch.tensor([[10.0, 10.0], [-3.0, 0.0]])
    td = reset_at(env, herders, targets)
    u = torch.tensor([[5.0, -20.0], [0.0, 1.0]])
    sel = torch.tensor([[2, 4]])
    out = env.step(action(env, u, td, selected=sel))
    h1, t1 = out["next", "herder_pos"][0], out["next", "target_pos"][0]
    rew = out["next", "herders", "reward"][0, :, 0]
    u_clip = u.clamp(-12.0, 12.0)
    for j, i in enumerate(sel[0].tolist()):
        assert rew[j].item() == pytest.approx(driving_formula(h1[j], t1[i], u_clip[j], torch.zeros(2), 5.0, r),
                                              abs=1e-4)


# --------------------------------------------------------------------------- observations
def test_observation_layout_relative_to_goal():
    goal = LinearGoal(start=(2.0, -1.0), velocity=(0.5, 0.25))
    env = make_env(3, 2, batch=2, goal=goal, physics=QUIET)
    herders = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    targets = torch.tensor([[-7.0, 8.0], [9.0, -10.0]])
    td = reset_at(env, herders, targets)

    def expected_obs(h, t, c):
        hr, tr = h - c, t - c
        rows = []
        for j in range(3):
            others = [hr[i] for i in range(3) if i != j]
            rows.append(torch.cat([hr[j], *others, tr.reshape(-1)]))
        return torch.stack(rows)

    c0 = torch.tensor([2.0, -1.0])
    assert torch.allclose(td["goal_center"][0], c0)
    obs0 = td["herders", "observation"][0]
    assert torch.allclose(obs0, expected_obs(herders, targets, c0))
    # explicit: herder 1 sees itself, then herder 0, then herder 2, then both targets
    assert torch.allclose(obs0[1], torch.tensor([1.0, 5.0, -1.0, 3.0, 3.0, 7.0, -9.0, 9.0, 7.0, -9.0]))
    assert torch.allclose(td["state"][0], torch.cat([(herders - c0).reshape(-1), (targets - c0).reshape(-1)]))

    g = torch.Generator().manual_seed(3)
    for _ in range(5):
        u = (torch.rand(3, 2, generator=g) - 0.5) * 10
        td = step_mdp(env.step(action(env, u, td)))
    c = td["goal_center"]
    assert torch.allclose(c, goal(td["time"].flatten()), atol=1e-6)
    assert torch.allclose(c[0], torch.tensor([2.025, -0.9875]), atol=1e-5)
    for b in range(2):
        h, t = td["herder_pos"][b], td["target_pos"][b]
        assert torch.allclose(td["herders", "observation"][b], expected_obs(h, t, c[b]), atol=1e-6)
        assert torch.allclose(td["state"][b], torch.cat([(h - c[b]).reshape(-1), (t - c[b]).reshape(-1)]),
                              atol=1e-6)


def test_observation_single_herder():
    env = make_env(1, 1, batch=1, physics=QUIET)
    td = reset_at(env, torch.tensor([[3.0, -4.0]]), torch.tensor([[1.5, 2.5]]))
    assert torch.equal(td["herders", "observation"], torch.tensor([[[3.0, -4.0, 1.5, 2.5]]]))
    assert torch.equal(td["state"], torch.tensor([[3.0, -4.0, 1.5, 2.5]]))


# --------------------------------------------------------------------------- explicit initial conditions
def test_explicit_initial_conditions_are_used():
    env = make_env(2, 3, batch=3, seed=5)
    g = torch.Generator().manual_seed(9)
    h = torch.randn(3, 2, 2, generator=g) * 5
    t = torch.randn(3, 3, 2, generator=g) * 5
    td = env.reset(TensorDict({"init_herder_pos": h, "init_target_pos": t}, batch_size=[3]))
    assert torch.equal(td["herder_pos"], h) and torch.equal(td["target_pos"], t)
    assert torch.equal(env.sim.herders, h) and torch.equal(env.sim.targets, t)
    assert torch.equal(td["target_vel"], torch.zeros(3, 3, 2))
    # only targets given: herders are drawn in the start disk, targets as given
    t2 = t + 1.0
    td = env.reset(TensorDict({"init_target_pos": t2}, batch_size=[3]))
    assert torch.equal(td["target_pos"], t2)
    assert not torch.allclose(td["herder_pos"], h)
    assert (td["herder_pos"].norm(dim=-1) <= 25.0 * (1 + 1e-6)).all()
    # partial reset with explicit positions: flagged envs take theirs, the others keep their state
    td = step_mdp(env.step(env.rand_action(td)))
    keep_h = env.sim.herders.clone()
    td["_reset"] = torch.tensor([[False], [True], [False]])
    td["init_herder_pos"] = h
    td["init_target_pos"] = t
    td = env.reset(td)
    assert torch.equal(env.sim.herders[1], h[1]) and torch.equal(env.sim.targets[1], t[1])
    assert torch.equal(env.sim.herders[[0, 2]], keep_h[[0, 2]])
    assert torch.equal(td["herder_pos"], env.sim.herders)


@pytest.mark.parametrize(
    "h_shape, t_shape",
    [((3, 3, 2), (3, 3, 2)), ((3, 2, 2), (3, 4, 2)), ((3, 2, 3), (3, 3, 2)), ((3, 2, 2), (3, 3, 1))],
)
def test_wrong_initial_shapes_raise_value_error(h_shape, t_shape):
    env = make_env(2, 3, batch=3)
    td = TensorDict({"init_herder_pos": torch.zeros(h_shape), "init_target_pos": torch.ones(t_shape)},
                    batch_size=[3])
    with pytest.raises(ValueError, match="shape"):
        env.reset(td)


def test_sim_reset_wrong_count_raises_value_error():
    sim = ShepherdSim(ScenarioParams(n_herders=2, n_targets=3), batch_size=4)
    mask = torch.tensor([True, True, False, False])
    with pytest.raises(ValueError, match="herders"):
        sim.reset(mask, herders=torch.zeros(4, 2, 2), targets=torch.zeros(2, 3, 2))
    with pytest.raises(ValueError, match="targets"):
        sim.reset(mask, herders=torch.zeros(2, 2, 2), targets=torch.zeros(2, 2, 2))
    sim.reset(mask, herders=torch.zeros(2, 2, 2), targets=torch.ones(2, 3, 2))  # the right shapes work
    assert torch.equal(sim.targets[:2], torch.ones(2, 3, 2))
