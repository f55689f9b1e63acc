"""The controller interface shared by heuristics and trained policies.

A controller reads the environment's TensorDict (raw positions ``herder_pos [B, N, 2]``,
``target_pos [B, M, 2]``, ``goal_center [B, 2]`` and the per-herder observations) and writes
``("herders", "action")`` ``[B, N, 2]`` (m/s) and ``("herders", "selected")`` ``[B, N]`` (target
index each herder pursues, ``-1`` for none). Stateful controllers (periodic re-selection)
keep per-environment state and clear it in :meth:`Controller.reset`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor

from shepherd.physics.angles import atan2
from shepherd.physics.vectors import saturate, unit  # noqa: F401  (re-exported: the controllers' helpers)
from shepherd.tasks.decisions import DecisionSchedule

if TYPE_CHECKING:  # the TorchRL env passes a TensorDict; evaluate.py a dict of the same keys
    from tensordict import TensorDictBase


class Controller:
    """Base class: subclasses implement :meth:`act` on batched tensors."""

    name = "controller"

    def reset(self, mask: Tensor | None = None) -> None:
        """Forget per-environment state where ``mask`` ``[B]`` is true (everywhere if None)."""

    def keep(self, index: Tensor) -> None:
        """Keep per-environment state only for the environments ``index`` ``[B']`` (long), in that
        order: the evaluator drops finished episodes from the batch (``ShepherdSim.keep``)."""

    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        """Return ``(u [B, N, 2], selected [B, N] long)`` for goal-centred positions."""
        raise NotImplementedError

    @torch.no_grad()
    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        center = td.get("goal_center")
        herders = td.get("herder_pos") - center.unsqueeze(-2)
        targets = td.get("target_pos") - center.unsqueeze(-2)
        u, selected = self.act(herders, targets, center, td)
        td.set(("herders", "action"), u)
        td.set(("herders", "selected"), selected)
        return td


class ScheduledController(Controller):
    """A controller whose target choices are held between decisions by :attr:`schedule`.

    Any further per-environment state (a commitment, a lookahead, a random chooser) is listed by
    :meth:`per_env_states`; :meth:`reset` and :meth:`keep` reach each of them as they reach the
    schedule, so that no subclass forgets one when the evaluator drops finished episodes."""

    schedule: DecisionSchedule

    def per_env_states(self) -> tuple:
        """The controller's per-environment states besides the schedule (None entries are skipped);
        each has ``reset(mask)`` and ``keep(index)``."""
        return ()

    def reset(self, mask: Tensor | None = None) -> None:
        self.schedule.reset(mask)
        for state in self.per_env_states():
            if state is not None:
                state.reset(mask)

    def keep(self, index: Tensor) -> None:
        self.schedule.keep(index)
        for state in self.per_env_states():
            if state is not None:
                state.keep(index)


def polar(x: Tensor) -> tuple[Tensor, Tensor]:
    """Radius (m) and angle (rad) of goal-centred points ``[..., 2]``."""
    return x.norm(dim=-1), atan2(x[..., 1], x[..., 0])
