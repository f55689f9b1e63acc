"""What a selector sees once the herd is gathered: each target where its velocity carries it.

Targets obey second-order (Langevin) dynamics, so a target keeps its velocity for about
``1/zeta`` s: 0.25 s at the nominal zeta = 4, twice that in the low-damping tail of
``env=robust``. The shipped selectors read positions only and were trained on nominal
physics. There, a target inside the goal but moving out is soon slowed, and its position is
enough. In the tail it is not: the target crosses the rim before the selector turns to it.
Shifting every target by ``seconds * v`` before the selector reads the herd lets it turn
earlier. The driver still pushes the target where it is.

The velocity is the positions' last finite difference, ``(T_k - T_{k-1}) / dt``. Under the
explicit Euler update (``T_k = T_{k-1} + v_{k-1} dt``, docs/model.md) this is the target's
velocity one step earlier, exactly: no damping or noise constant is assumed, so the same rule
serves every perturbed episode.

The shift starts once the herd has first been gathered (every target inside the goal disk at
once; it stays on for the rest of the episode). While the herders push targets in, the
shift shows a pushed target nearer the goal than it is, and the selector leaves it early,
which lengthens the gathering path (docs/notes/measurements.md, "Robustness", how the design was chosen).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

MAX_SECONDS = 2.0  # longer than any target's velocity memory in env=robust: a larger value is a unit slip


def check_lookahead(seconds: float, key: str) -> float:
    """``seconds`` as a float if it is finite and in [0, :data:`MAX_SECONDS`], else a ``ValueError``
    naming ``key``."""
    seconds = float(seconds)
    if not (math.isfinite(seconds) and 0.0 <= seconds <= MAX_SECONDS):
        raise ValueError(f"{key}={seconds} is out of range: allowed 0 to {MAX_SECONDS:g} (seconds; 0 = off)")
    return seconds


class Lookahead:
    """Per-environment state of the shift: the last goal-relative target positions, and whether
    each environment's herd has been gathered yet.

    Call it once per physics step with the step's goal-relative targets ``[B, M, 2]`` (m). It
    returns them shifted by ``seconds`` times their velocity (m/s) where the herd has been
    gathered, and unchanged elsewhere. An environment's first step after a reset has no
    velocity yet, and it is not shifted.
    """

    def __init__(self, seconds: float, dt: float, goal_radius: float):
        self.seconds = check_lookahead(seconds, "lookahead")
        if self.seconds == 0.0:
            raise ValueError("Lookahead needs seconds > 0; leave it out for 0")
        self.dt, self.goal_radius = float(dt), float(goal_radius)
        self._last: Tensor | None = None  # [B, M, 2] (m)
        self._fresh: Tensor | None = None  # [B] bool: no last position yet
        self._gathered: Tensor | None = None  # [B] bool

    def reset(self, mask: Tensor | None = None) -> None:
        """Forget the state where ``mask`` ``[B]`` is true (everywhere if None)."""
        if mask is None or self._last is None:
            self._last = self._fresh = self._gathered = None
        else:
            self._fresh = self._fresh | mask
            self._gathered = self._gathered & ~mask

    def keep(self, index: Tensor) -> None:
        """Keep the state of the environments ``index`` ``[B']`` only, in that order."""
        if self._last is not None:
            self._last, self._fresh, self._gathered = self._last[index], self._fresh[index], self._gathered[index]

    def __call__(self, targets: Tensor) -> Tensor:
        inside = (targets.norm(dim=-1) <= self.goal_radius).all(dim=-1)  # |T - c| <= rho_G, as chi counts
        if self._last is None or self._last.shape != targets.shape:
            velocity = torch.zeros_like(targets)
            gathered = inside
        else:
            fresh = self._fresh.unsqueeze(-1).unsqueeze(-1)
            velocity = torch.where(fresh, 0.0, (targets - self._last) / self.dt)
            gathered = torch.where(self._fresh, inside, self._gathered | inside)
        self._last = targets.clone()
        self._fresh = torch.zeros(targets.shape[0], dtype=torch.bool, device=targets.device)
        self._gathered = gathered
        return torch.where(gathered.unsqueeze(-1).unsqueeze(-1), targets + self.seconds * velocity, targets)
