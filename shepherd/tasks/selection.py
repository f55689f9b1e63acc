"""The target-selection level (paper section "Multiple Herders - Multiple Targets"): the action
of each herder is the index of the target it pursues, and a frozen driving policy turns (own
position, chosen target) into velocities for every herder of every environment in one batched
call (:func:`drive_selected`, which the deployed hierarchy calls too).

One step is ``decision_steps`` physics steps with the choice held (the paper's ``n_w``; 1 is
the validation setting). The reward is the selection reward (eq. reward_L2) summed over those
physics steps while the episode runs. Termination and truncation are latched within the
window: an episode that ended on an inner step stays ended even if a target leaves the goal on
a later inner step.

With ``commit=True`` a herder holds a target it chose until that target is inside
the goal (:class:`~shepherd.tasks.commitment.Commitment`): the env then also emits
``("herders", "action_mask") [B, N, M]``, true only at the commitment of a committed herder,
so a masked actor's log-probability of the forced choice is 0 and it takes no gradient there.
"""

from __future__ import annotations

import torch
from torch import Tensor

from shepherd.models.driving import DrivingPolicy
from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks.base import HerdingTask, goal_frame
from shepherd.tasks.commitment import Commitment
from shepherd.tasks.rewards import RewardParams, herder_rewards
from shepherd.tasks.separation import check_separation, separate


def drive_selected(driver: DrivingPolicy, herders: Tensor, targets: Tensor, selected: Tensor,
                   goal_radius: float | None = None, velocities: Tensor | None = None) -> Tensor:
    """Velocities ``[B, N, 2]`` (m/s) for goal-centred herders ``[B, N, 2]`` chasing ``targets[selected]``.

    One call of ``driver`` for all herders and environments (the driver is batched over leading dims).
    ``goal_radius`` (m) is the scenario's, read by a goal-aware driver only; ``velocities`` ``[B, M, 2]``
    (m/s, every target's) are read by a velocity-aware driver only, which refuses a call without them.
    """
    b, n, _ = herders.shape
    index = selected.long().unsqueeze(-1).expand(b, n, 2)
    chosen = targets.gather(1, index)
    if not driver.reads_velocity or velocities is None:
        return driver(herders, chosen, goal_radius)
    return driver(herders, chosen, goal_radius, velocities.gather(1, index))


class SelectionTask(HerdingTask):
    """Observation as :class:`HerdingTask`; action ``[B, N]`` target indices over a frozen driver."""

    name = "selection"
    action_kind = "target"

    def __init__(self, scenario: ScenarioParams, driver: DrivingPolicy, decision_steps: int = 1,
                 reward: RewardParams | None = None, commit: bool = False, separation: float = 0.0):
        if decision_steps < 1:
            raise ValueError(f"decision_steps={decision_steps} is out of range: allowed an integer >= 1 "
                             f"(physics steps per decision)")
        reward = reward if reward is not None else RewardParams(objective="selection")
        if reward.objective != "selection":
            raise ValueError(f"reward.objective={reward.objective!r}: the selection task uses the 'selection' reward")
        super().__init__(scenario, reward)
        self.driver = driver.eval()
        for p in self.driver.parameters():
            p.requires_grad_(False)
        self.decision_steps = int(decision_steps)
        self.commitment = Commitment(scenario.goal_radius) if commit else None
        # m; > 0: the herders keep apart as the deployed hierarchy's controller.herder_separation does
        self.separation = check_separation(separation)

    def extra_keys(self) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
        return {"action_mask": ((self.scenario.n_targets,), torch.bool)} if self.commitment is not None else {}

    def observations(self, sim: ShepherdSim) -> dict[str, Tensor]:
        out = {"observation": self.observe(sim)}
        if self.commitment is not None:
            out["action_mask"] = self.commitment.action_mask(goal_frame(sim)[1], self.scenario.n_herders)
        return out

    def reset(self, sim: ShepherdSim, mask: Tensor) -> None:
        if self.commitment is not None:
            self.commitment.reset(mask)

    def keep(self, index: Tensor) -> None:
        if self.commitment is not None:
            self.commitment.keep(index)

    def to(self, device: torch.device | str) -> "SelectionTask":
        super().to(device)
        self.driver = self.driver.to(device)
        return self

    @torch.no_grad()
    def step(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None
             ) -> tuple[Tensor, Tensor, Tensor]:
        selected = action.long()
        if self.commitment is not None:  # a committed herder keeps its target whatever it sampled
            selected = self.commitment.choose(selected, goal_frame(sim)[1])
        b, n = selected.shape
        total = torch.zeros(b, n, device=sim.device)
        terminated = torch.zeros(b, dtype=torch.bool, device=sim.device)
        truncated = torch.zeros_like(terminated)
        for _ in range(self.decision_steps):  # time steps of one decision; environments and herders stay batched
            running = ~(terminated | truncated)
            herders, targets = goal_frame(sim)
            u = drive_selected(self.driver, herders, targets, selected, self.scenario.goal_radius, sim.velocities)
            sim.step(separate(herders, u, self.separation, self.scenario.physics.v_h))
            total += torch.where(running.unsqueeze(-1), herder_rewards(sim, self.reward_params, selected),
                                 torch.zeros_like(total))
            terminated |= running & sim.terminated
            truncated |= running & sim.truncated
        return total, terminated, truncated & ~terminated
