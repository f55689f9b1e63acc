"""Option-style target selection: a herder that picked a target outside the goal holds it until
that target is inside the goal disk, then is free to choose again (the selection task's ``commit`` option).

A free herder's choice becomes its commitment if the chosen target is outside the goal; a
choice of a target already inside is held for one decision only. Each herder reads only its
own commitment and the target positions it observes, so execution stays decentralised and
nothing is communicated. Under commitment a selector that chose uniformly at random still
gathers the herd most of the time (docs/selection.md, "From scratch"), which is what lets RL
start without a heuristic.
"""

from __future__ import annotations

import torch
from torch import Tensor

# why a committed selector needs every target sensed (the deployed controller and training refuse fewer)
COMMIT_SENSING = ("with commitment, herders at the goal sense only the nearest targets, all inside, and never "
                  "fetch the others")

# who picks a herd driver's targets: P2P's rule, or uniform draws held under commitment
CHOOSERS = ("p2p", "random")


class Commitment:
    """Per-environment commitments ``lock [B, N]`` (target index, ``-1`` = free).

    ``goal_radius`` (m): a committed target counts as delivered once its distance from the goal
    centre is at most this.
    """

    def __init__(self, goal_radius: float):
        if not goal_radius > 0:
            raise ValueError(f"goal_radius={goal_radius} is out of range: allowed > 0 (m)")
        self.goal_radius = float(goal_radius)
        self.lock: Tensor | None = None

    def _ensure(self, b: int, n: int, device: torch.device) -> Tensor:
        if self.lock is None or self.lock.shape != (b, n):
            self.lock = torch.full((b, n), -1, dtype=torch.long, device=device)
        return self.lock

    def reset(self, mask: Tensor | None = None) -> None:
        """Free every herder where ``mask [B]`` is true (everywhere if None)."""
        if mask is None or self.lock is None:
            self.lock = None
        else:
            self.lock[mask] = -1

    def keep(self, index: Tensor) -> None:
        """Keep only the environments ``index [B']``."""
        if self.lock is not None:
            self.lock = self.lock[index]

    def held(self, targets: Tensor, n: int) -> Tensor:
        """``[B, N]``: the commitment still in force at goal-centred ``targets [B, M, 2]`` (-1 = free):
        a herder whose committed target is now inside the goal is free."""
        lock = self._ensure(targets.shape[0], n, targets.device)
        r = targets.norm(dim=-1).gather(1, lock.clamp_min(0))  # [B, N]: committed target's radius
        return torch.where((lock >= 0) & (r > self.goal_radius), lock, torch.full_like(lock, -1))

    def action_mask(self, targets: Tensor, n: int) -> Tensor:
        """``[B, N, M]`` bool: the choices a herder may make now (only its commitment if it holds one)."""
        held = self.held(targets, n)
        m = targets.shape[1]
        one_hot = torch.nn.functional.one_hot(held.clamp_min(0), m).bool()
        return torch.where((held >= 0).unsqueeze(-1), one_hot, torch.ones_like(one_hot))

    def choose(self, choice: Tensor, targets: Tensor, deciding: Tensor | None = None) -> Tensor:
        """The targets pursued ``[B, N]`` given fresh choices ``[B, N]``: a held commitment
        overrides the choice; a free herder commits to its choice if that target is outside.
        ``deciding [B]`` (optional): only these environments decide now; the others' commitments
        are left as they are (a hierarchy that decides every ``decision_interval``)."""
        old = self._ensure(targets.shape[0], choice.shape[1], targets.device)
        held = self.held(targets, choice.shape[1])
        pursued = torch.where(held >= 0, held, choice.long())
        outside = targets.norm(dim=-1).gather(1, pursued) > self.goal_radius
        lock = torch.where(outside, pursued, torch.full_like(pursued, -1))
        self.lock = lock if deciding is None else torch.where(deciding.unsqueeze(-1), lock, old)
        return pursued


class RandomCommitChooser:
    """Uniform random target choices held under commitment: a herd task's chooser with no heuristic.

    Every call draws a fresh target per herder; :class:`Commitment` overrides the draw for a herder
    still holding an outside target, so a herder drives one target until it is inside the goal,
    then draws again. Stateful, unlike P2P's chooser: the task calls :meth:`reset` and :meth:`keep`
    with the environments it resets or keeps. ``seed``: of the draws (a CPU generator, restarted
    at every full reset); ``goal_radius`` (m): where a committed target counts as delivered.
    """

    def __init__(self, goal_radius: float, seed: int = 0):
        self.commitment = Commitment(goal_radius)
        self.seed = int(seed)
        self.generator = torch.Generator().manual_seed(self.seed)

    def __call__(self, herders: Tensor, targets: Tensor, deciding: Tensor | None = None) -> Tensor:
        """``[B, N]`` targets pursued at goal-centred ``herders [B, N, 2]``, ``targets [B, M, 2]``;
        ``deciding [B]`` (optional): only these environments may take new commitments."""
        fresh = torch.randint(0, targets.shape[1], herders.shape[:2], generator=self.generator)
        return self.commitment.choose(fresh.to(targets.device), targets, deciding)

    def reset(self, mask: Tensor | None = None) -> None:
        """Free the herders of the environments in ``mask [B]`` (all, and restart the draws, if None)."""
        self.commitment.reset(mask)
        if mask is None:
            self.generator.manual_seed(self.seed)

    def keep(self, index: Tensor) -> None:
        self.commitment.keep(index)
