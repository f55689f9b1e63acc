"""Every shipped policy (``shepherd/pretrained/<name>.pt``), rolled out on seeded episodes of its own
level through the controller ``evaluate.py`` builds for it, reaches the success its ``<name>.json``
documents, stated as k of n episodes.

k is one episode of slack below the documented rate: ``k = ceil(documented * n) - 1`` (at least 1),
and the successful episodes' median t* must be within 1.5 times the documented median. Policies with
re-drawn weights are far from these bars: each weight and bias tensor shuffled (the same values in a
random order, so the scale is the trained one) succeeds in 1 or 2 of the 20 1H1T episodes (those
whose target starts inside the goal) and in 0 of 10 at N=2, M=5; an all-zero network in 1 of 20 and
0 of 10 (checked by hand with ``scrambled_copy(..., mode="zero")``).
``test_shuffled_weights_fail_the_same_check`` keeps the shuffled control in the full suite. The t* bar
is what tells a selector from uniform random committed choices over the same driver: those succeed
in 9 of the 10 selection episodes too, but with a t* median of 115 s over ``driving_herd``.

Where the rollouts come from:

- 1H1T drivers (``level=driving``): held-out seed 1, the seed of docs/driving.md's table (``python
  evaluate.py level=driving compare=[ppo,dqn] episodes=1000 seed=1``: PPO 99.9%, DQN 99.2%); the JSON's
  own validation ran at seed 0, the seed the kept policy was chosen on.
- Herd drivers (``level=herd_driving``, N=2, M=5) under the chooser their JSON validated them with:
  P2P's choices (``controller=ppo controller.checkpoint=<driver>``), or uniform random committed
  choices for the heuristic-free ``driving_herd_scratch`` (``controller=random_commit``); seed 1000.
- Hierarchies (``level=selection``): ``controller=<name>``, seed 1000, train.py's held-out validation
  seed that their JSON's ``validation_note`` names.

The paper-recipe selectors (``selection_mappo_paper``, ``selection_dqn_ps_paper``) document 0% success,
and the check is that they still have none: a 0% claim cannot tell them from random weights (shuffled
weights also give 0 of 10), so they are not in the shuffled control.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from shepherd.config import build_goal, build_scenario
from shepherd.controllers import make_controller
from shepherd.envs import get_level
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.policy_io import PRETRAINED, shipped_names, shipped_policy_path

# shipped name -> (level, controller config evaluate.py runs it with, seed, episodes)
CASES: dict[str, tuple[str, dict, int, int]] = {
    "driving_ppo": ("driving", {"name": "ppo"}, 1, 20),
    "driving_dqn": ("driving", {"name": "dqn"}, 1, 20),
    "driving_ppo_paper": ("driving", {"name": "ppo", "checkpoint": "driving_ppo_paper"}, 1, 20),
    "driving_herd": ("herd_driving", {"name": "ppo", "checkpoint": "driving_herd"}, 1000, 10),
    "driving_herd_bc": ("herd_driving", {"name": "ppo", "checkpoint": "driving_herd_bc"}, 1000, 10),
    "driving_herd_goal": ("herd_driving", {"name": "ppo", "checkpoint": "driving_herd_goal"}, 1000, 10),
    "driving_herd_robust": ("herd_driving", {"name": "ppo", "checkpoint": "driving_herd_robust"}, 1000, 10),
    "driving_herd_velocity": ("herd_driving", {"name": "ppo", "checkpoint": "driving_herd_velocity"}, 1000, 10),
    "driving_herd_scratch": ("herd_driving", {"name": "random_commit", "checkpoint": "driving_herd_scratch"}, 1000, 10),
    "driving_herd_robust_free": ("herd_driving", {"name": "random_commit", "checkpoint": "driving_herd_robust_free"},
                                 1000, 10),
    "driving_herd_velocity_free": ("herd_driving", {"name": "random_commit", "checkpoint": "driving_herd_velocity_free"},
                                   1000, 20),
    "selection_mappo": ("selection", {"name": "mappo"}, 1000, 10),
    "selection_dqn_ps": ("selection", {"name": "dqn_ps"}, 1000, 10),
    "selection_mappo_scratch": ("selection", {"name": "mappo_scratch"}, 1000, 10),
    # the default's selector over the driver it trained with (controller=mappo deploys it over another)
    "selection_mappo_set": ("selection", {"name": "mappo", "checkpoint": "selection_mappo_set"}, 1000, 10),
    "selection_mappo_paper": ("selection", {"name": "mappo_paper"}, 1000, 10),
    "selection_dqn_ps_paper": ("selection", {"name": "dqn_ps_paper"}, 1000, 10),
}
# the shipped defaults and the 1H1T drivers run in the fast tier (a few seconds together); the rest in the full suite
FAST = {"driving_ppo", "driving_dqn", "driving_ppo_paper", "driving_herd", "selection_mappo"}


def _param(name: str):
    return pytest.param(name, id=name, marks=() if name in FAST else pytest.mark.slow)


def documented_success(name: str) -> float:
    """The success rate ``<name>.json`` records for the policy: its validation, or, for the distilled
    drivers, the validation of P2P's choices over it (``validation_p2p_selection_n2_m5``)."""
    record = json.loads((PRETRAINED / f"{name}.json").read_text())
    validation = record.get("validation") or record["validation_p2p_selection_n2_m5"]
    return float(validation["success_rate"])


def documented_settling_time(name: str) -> float | None:
    """The median t* (s) ``<name>.json`` records over its validation's successful episodes."""
    record = json.loads((PRETRAINED / f"{name}.json").read_text())
    validation = record.get("validation") or record["validation_p2p_selection_n2_m5"]
    return validation["settling_time"]["median"]


def required_successes(documented: float, n: int) -> int:
    """k of n: one episode of slack below the documented rate (0 for a documented 0%)."""
    return 0 if documented == 0 else max(1, math.ceil(documented * n - 1e-9) - 1)


def scrambled_copy(name: str, out: Path, mode: str = "shuffle", seed: int = 0) -> Path:
    """``<name>.pt`` with every weight and bias of its own network (a hierarchy's selector, not the
    driver stored with it) shuffled (``mode="shuffle"``) or zeroed (``"zero"``); buffers such as
    DQN's action grid and PPO's log-std are kept."""
    blob = torch.load(shipped_policy_path(name), weights_only=True)
    gen = torch.Generator().manual_seed(seed)
    state = {}
    for key, value in blob["state_dict"].items():
        if key.endswith(("weight", "bias")):
            value = (torch.zeros_like(value) if mode == "zero"
                     else value.flatten()[torch.randperm(value.numel(), generator=gen)].reshape(value.shape))
        state[key] = value
    blob["state_dict"] = state
    torch.save(blob, out)
    return out


def successes(compose, level: str, controller: dict, seed: int, episodes: int) -> tuple[int, torch.Tensor]:
    """Episodes that met the paper's success criterion, of ``episodes`` seeded ones of ``level``
    (validation physics, the level's horizon), and their settling times."""
    cfg = compose("evaluate", [f"level={level}", "baseline=null"])
    scenario = build_scenario(cfg.level, cfg.env)
    ctrl = make_controller(dict(controller), scenario)
    res = evaluate_controller(ctrl, scenario, episodes, seed, goal=build_goal(cfg.env), progress=False,
                              task=get_level(level).eval_task, workers=1)
    return int(res.per_episode["success"].sum()), res.per_episode["settling_time"]


def test_every_shipped_policy_has_a_rollout_check() -> None:
    assert sorted(CASES) == shipped_names(), "a new shipped policy needs its level and controller in CASES"


@pytest.mark.parametrize("name", [_param(n) for n in CASES])
def test_shipped_policy_reaches_its_documented_success(name: str, compose) -> None:
    level, controller, seed, n = CASES[name]
    documented = documented_success(name)
    k = required_successes(documented, n)
    got, t_star = successes(compose, level, controller, seed, n)
    if documented == 0:  # the paper recipes: "0% success" is the documented result
        assert got == 0, f"{name}: {got} of {n} succeeded where its JSON documents 0%: update the docs"
        return
    assert got >= k, f"{name}: {got} of {n} episodes succeeded, documented {documented:.1%} (needs >= {k})"
    assert torch.isfinite(t_star).sum() == got  # a settling time exactly for the successful episodes
    # and as fast as documented: within 1.5 times the documented median (medians of these 10 or 20
    # episodes are 0.8 to 1.3 times it). Uniform random committed choices over driving_herd succeed in
    # 9 of these 10 selection episodes too, but settle in 115 s (median), 8 times selection_mappo's
    # documented median.
    median = float(t_star[torch.isfinite(t_star)].median())
    assert median <= 1.5 * documented_settling_time(name), \
        f"{name}: t* median {median:.2f} s over {got} episodes, documented {documented_settling_time(name):.2f} s"


@pytest.mark.slow  # the failing episodes run to the level's horizon (150 s at N=2, M=5)
@pytest.mark.parametrize("name", [n for n in CASES if documented_success(n) > 0])
def test_shuffled_weights_fail_the_same_check(name: str, compose, tmp_path: Path) -> None:
    level, controller, seed, n = CASES[name]
    k = required_successes(documented_success(name), n)
    shuffled = {**controller, "checkpoint": str(scrambled_copy(name, tmp_path / f"{name}.pt"))}
    got, _ = successes(compose, level, shuffled, seed, n)
    assert got < k, f"{name} with shuffled weights: {got} of {n} succeeded, the check needs {k}: it cannot tell"
