"""Size-agnostic target selection: one network for any number of herders N and targets M.

The input is the observation the MLP selectors of :mod:`shepherd.models.selection` read, herder
j's ``[H_j, H_others..., T_1..T_M]`` (goal-centred, m), ``[..., N, 2(N+M)]``; N is read from the
second-to-last dimension and M from the width, so nothing in the weights depends on either.
Each row is cut into entities, *self*, the N-1 *other herders* and the M *targets*, and every
entity is described in herder j's own frame (:func:`entity_features`). Then:

- **sensing** (:class:`Sensing`) keeps, per herder, all entities, the k nearest of each kind
  and/or those within a radius (m). The k nearest are gathered, so the attention below costs
  ``O(k^2)`` per herder instead of ``O(M^2)``; their scores are scattered back to the global
  target index, so the actor's output is always ``[..., N, M]`` over the env's targets;
- **attention**: every sensed target token attends to self, the sensed herders and the sensed
  targets (``layers`` rounds of multi-head scaled dot-product attention with key masks), then
  one MLP per target token (with the self token) gives its logit;
- **masks**: optional ``target_mask [..., M]`` / ``herder_mask [..., N]`` (True = real) so that
  padded entities change nothing; an unsensed or padded target's logit is :data:`MASKED_LOGIT`
  (-1e9), so it has probability 0 and is never the argmax.

Permutation-equivariance over targets and invariance over the other herders hold by
construction (tokens are built entity by entity, attention and masked pooling are symmetric;
the k-nearest gather only reorders), not by training. Execution stays decentralised: row j's
scores depend on row j only.

:class:`SetCritic` is MAPPO's centralised critic in the same style: each row of the observation
holds every position (the global state) when the env does not sense topologically, so herder
j's value is a pooling over all entities seen from herder j, ``-> V [..., N, 1]``, at any N, M.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from shepherd.models.mlp import mlp
from shepherd.models.selection import MASKED_LOGIT, SelectionPolicy
from shepherd.physics.angles import atan2, wrap_angle
from shepherd.physics.vectors import scalar

ENTITY_FEATURES = 8  # per-entity input width of entity_features
VELOCITY_FEATURES = 3  # per-target input width of velocity_features
# m/s per unit of the velocity features: about a free target's stationary speed per axis at nominal
# physics, sigma / sqrt(2 zeta) = 1.06 m/s, so the features are of order one as the others are
VELOCITY_SCALE = 1.0
# what a target token attends to besides self and the sensed herders: every sensed target ("all",
# O(k^2) per herder) or their masked mean as one key ("mean", O(k): P2P-like rules need no more)
TARGET_KEYS = ("all", "mean")


@dataclass(frozen=True)
class Sensing:
    """What each herder senses. ``targets`` / ``herders``: the k nearest of that kind (0 = all);
    ``radius``: only those within ``radius`` m of the herder (0 = no limit). Both apply together
    (the k nearest, of those within the radius). The nearest real target is always sensed, so
    that a herder always has a choice."""

    targets: int = 0
    herders: int = 0
    radius: float = 0.0

    def __post_init__(self) -> None:
        for key in ("targets", "herders"):
            v = getattr(self, key)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f"sensed_{key}={v!r} is out of range: allowed an integer >= 0 (0: all)")
        if not (isinstance(self.radius, (int, float)) and math.isfinite(self.radius) and self.radius >= 0):
            raise ValueError(f"sensing_radius={self.radius!r} is out of range: allowed a finite number >= 0 "
                             f"(0: no limit)")


def split_observation(obs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """``obs [..., N, 2(N+M)]`` -> ``(self [..., N, 2], others [..., N, N-1, 2], targets [..., N, M, 2])`` (m)."""
    n = obs.shape[-2]
    if obs.shape[-1] % 2 or obs.shape[-1] // 2 < n:
        raise ValueError(f"observation width {obs.shape[-1]} does not fit [H_j, H_others, T_1..T_M] for N={n} rows")
    pts = obs.unflatten(-1, (obs.shape[-1] // 2, 2))
    return pts[..., 0, :], pts[..., 1:n, :], pts[..., n:, :]


def herder_frame(own: Tensor) -> Callable[[Tensor], Tensor]:
    """The rotation by minus the angle of the herder at goal-centred ``own [..., 2]`` (m), applied to
    vectors ``[..., K, 2]``: in that frame the herder lies on the +x axis. A herder on the goal
    centre keeps the world frame."""
    r_own = own.norm(dim=-1, keepdim=True)
    safe = r_own > scalar(1e-9, r_own)
    c = torch.where(safe, own[..., :1] / r_own.clamp_min(1e-9), torch.ones_like(r_own)).unsqueeze(-2)
    s = torch.where(safe, own[..., 1:] / r_own.clamp_min(1e-9), torch.zeros_like(r_own)).unsqueeze(-2)

    def rotate(v: Tensor) -> Tensor:
        return torch.cat([c * v[..., :1] + s * v[..., 1:], c * v[..., 1:] - s * v[..., :1]], dim=-1)

    return rotate


def entity_features(own: Tensor, points: Tensor, scale: float, goal_radius: float = 0.0) -> Tensor:
    """Per-entity features of goal-centred ``points [..., K, 2]`` seen by a herder at ``own [..., 2]`` (m).

    The frame is rotated so that the herder lies on the +x axis: the task is symmetric under
    rotations about the goal, so expressing everything in that frame spares the network from
    learning the symmetry. Columns (lengths / ``scale``, angles / pi):
    relative position to the herder (2), position from the goal (2), radius from the goal,
    distance to the herder, the angle around the goal relative to the herder's own angle
    (the ``polar`` features' angle, as sector-based cooperation reads it), and the signed distance
    outside the goal's edge, ``|p| - goal_radius`` (over ``scale`` like every length): a target is
    inside where it is <= 0, at any goal radius, so one network can serve every rho_G it is told.
    """
    rotate = herder_frame(own)
    rel = points - own.unsqueeze(-2)
    # every angle in one call, as selection.py does (shepherd's atan2 is batch-layout independent)
    every = torch.cat([own.unsqueeze(-2), points], dim=-2)
    th = atan2(every[..., 1], every[..., 0])
    gap = wrap_angle(th[..., 1:] - th[..., :1]) / scalar(math.pi, th)
    r = points.norm(dim=-1, keepdim=True)
    scale = scalar(scale, r)  # 0-dim tensors: no conversion per op (vectors.scalar)
    return torch.cat([rotate(rel) / scale, rotate(points) / scale, r / scale,
                      rel.norm(dim=-1, keepdim=True) / scale, gap.unsqueeze(-1),
                      (r - scalar(goal_radius, r)) / scale], dim=-1)


def velocity_features(own: Tensor, points: Tensor, velocity: Tensor, scale: float = VELOCITY_SCALE) -> Tensor:
    """Per-target velocity features ``[..., K, 3]`` of targets at goal-centred ``points [..., K, 2]`` (m)
    moving at ``velocity [..., K, 2]`` (m/s), seen by a herder at ``own [..., 2]``: the velocity in
    the herder's rotated frame (as :func:`entity_features` rotates positions, 2) and its radial
    component, positive when the target moves away from the goal centre (1), each over ``scale``
    (m/s). A target leaving the goal shows here before its position has crossed the rim, which is
    what the position-only selector could not see in the low-damping tail of ``env=robust``."""
    r = points.norm(dim=-1, keepdim=True)
    radial = (points * velocity).sum(dim=-1, keepdim=True) / r.clamp_min(1e-9)
    return torch.cat([herder_frame(own)(velocity), radial], dim=-1) / scale


def k_nearest(dist: Tensor, valid: Tensor, k: int) -> tuple[Tensor, Tensor]:
    """Indices ``[..., k]`` of the ``k`` smallest ``dist [..., K]`` among ``valid`` entries, nearest
    first, and whether each is valid. The same ``topk(largest=False, sorted=True)`` search as
    :func:`shepherd.tasks.topological.nearest_neighbours` (``level=scaling``), on distances where
    padded entries are +inf so that they come last (tests check that the two agree)."""
    masked = torch.where(valid, dist, torch.full_like(dist, float("inf")))
    idx = masked.topk(k, dim=-1, largest=False, sorted=True).indices
    return idx, valid.gather(-1, idx)


def _gather(x: Tensor, idx: Tensor) -> Tensor:
    """``x [..., K, F]`` at ``idx [..., k]`` -> ``[..., k, F]``."""
    return x.gather(-2, idx.unsqueeze(-1).expand(*idx.shape, x.shape[-1]))


def _row_masks(obs: Tensor, target_mask: Tensor | None, herder_mask: Tensor | None) -> tuple[Tensor, Tensor]:
    """Per-row validity of the targets ``[..., N, M]`` and of the other herders ``[..., N, N-1]``.

    ``target_mask``: ``[..., M]`` (the same for every row) or ``[..., N, M]``; ``herder_mask``:
    ``[..., N]`` in global herder order, mapped to each row's ``H_others`` order (the others in
    increasing index, as :func:`shepherd.tasks.base.observation_permutation` lays them out)."""
    n, m = obs.shape[-2], obs.shape[-1] // 2 - obs.shape[-2]
    lead = obs.shape[:-1]
    if target_mask is None:
        t_valid = torch.ones(*lead, m, dtype=torch.bool, device=obs.device)
    else:
        t_valid = target_mask.bool()
        if t_valid.dim() == len(lead):  # [..., M]: every herder row has the same targets
            t_valid = t_valid.unsqueeze(-2)
        t_valid = t_valid.expand(*lead, m)
    if herder_mask is None:
        h_valid = torch.ones(*lead, n - 1, dtype=torch.bool, device=obs.device)
    else:
        others = torch.tensor([[i for i in range(n) if i != j] for j in range(n)], dtype=torch.long,
                              device=obs.device).reshape(n, n - 1)
        hm = herder_mask.bool()
        h_valid = hm[..., others] if n > 1 else hm.unsqueeze(-1)[..., :0].expand(*lead, 0)
    return t_valid, h_valid


class EntityEncoder(nn.Module):
    """One small MLP per entity kind (self, herder, target): features -> ``dim`` tokens.

    ``velocities``: the target tokens also read :func:`velocity_features`. Their input weights
    start at zero, so that a network given velocities begins as the position-only one it is
    warm-started from (:meth:`load_position_only`) and learns what the velocities add."""

    def __init__(self, dim: int, velocities: bool = False):
        super().__init__()
        self.velocities = bool(velocities)
        self.own, self.herder = (mlp(ENTITY_FEATURES, dim, [dim]) for _ in range(2))
        self.target = mlp(ENTITY_FEATURES + VELOCITY_FEATURES * self.velocities, dim, [dim])
        if self.velocities:
            with torch.no_grad():
                self.target[0].weight[:, ENTITY_FEATURES:].zero_()

    def forward(self, own: Tensor, others: Tensor, targets: Tensor, scale: float, goal_radius: float = 0.0,
                velocity: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """Tokens of self ``[..., 1, d]``, of ``others [..., K, 2]`` and of ``targets [..., K', 2]`` (m);
        ``velocity [..., K', 2]`` (m/s) of the targets when the encoder reads velocities (None: at rest)."""
        # one feature call for every entity (each entity's features are its own: the values are
        # those of one call per kind, at a third of the tensor ops, most of a small batch's cost)
        k_h = others.shape[-2]
        feat = entity_features(own, torch.cat([own.unsqueeze(-2), others, targets], dim=-2), scale, goal_radius)
        own_feat, h_feat = feat[..., :1, :].contiguous(), feat[..., 1:1 + k_h, :].contiguous()
        t_feat = feat[..., 1 + k_h:, :].contiguous()
        if self.velocities:
            v = velocity_features(own, targets, velocity) if velocity is not None else \
                t_feat.new_zeros(*t_feat.shape[:-1], VELOCITY_FEATURES)
            t_feat = torch.cat([t_feat, v], dim=-1)
        return self.own(own_feat), self.herder(h_feat), self.target(t_feat)


def row_velocities(velocity: Tensor | None, obs: Tensor) -> Tensor | None:
    """Target velocities per herder row, ``[..., N, M, 2]`` (m/s), from the env's ``target_vel
    [..., M, 2]`` (the same for every row) or from per-row ``[..., N, M, 2]``."""
    if velocity is None:
        return None
    if velocity.dim() == obs.dim():  # [..., M, 2]: every herder sees every target's velocity
        velocity = velocity.unsqueeze(-3)
    return velocity.expand(*obs.shape[:-1], *velocity.shape[-2:])


def load_position_only(net: nn.Module, state_dict: dict[str, Tensor]) -> None:
    """Load a position-only network's ``state_dict`` into ``net``, whose encoders read velocities:
    the target encoders' velocity columns are set to zero, so ``net`` computes what the source did
    (at any velocity). Raises ``RuntimeError`` (as ``load_state_dict``) when the layers do not match."""
    own = net.state_dict()
    padded = dict(state_dict)
    for key, w in state_dict.items():
        if key.endswith("encoder.target.0.weight") and key in own and own[key].shape[-1] == w.shape[-1] + VELOCITY_FEATURES:
            padded[key] = torch.cat([w, w.new_zeros(w.shape[0], VELOCITY_FEATURES)], dim=-1)
    net.load_state_dict(padded)


class MaskedAttention(nn.Module):
    """Multi-head scaled dot-product attention of ``queries [L, Q, d]`` over ``keys [L, K, d]``
    where ``mask [L, K]`` is True; pre-norm, with a residual and a feed-forward block."""

    def __init__(self, dim: int, heads: int):
        super().__init__()
        if dim % heads:
            raise ValueError(f"set_dim={dim} is not a multiple of set_heads={heads}")
        self.heads = heads
        self.norm_q, self.norm_k, self.norm_ff = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.q, self.kv, self.out = nn.Linear(dim, dim), nn.Linear(dim, 2 * dim), nn.Linear(dim, dim)
        self.ff = mlp(dim, dim, [2 * dim])

    def forward(self, queries: Tensor, keys: Tensor, mask: Tensor | None) -> Tensor:
        """``mask`` None: every key is real (the same values as an all-True mask, two ops fewer)."""
        split = lambda x: x.unflatten(-1, (self.heads, -1)).transpose(-2, -3)  # noqa: E731  [L, heads, len, d/heads]
        k, v = self.kv(self.norm_k(keys)).chunk(2, dim=-1)
        # by hand rather than F.scaled_dot_product_attention: TorchRL's GAE runs the critic under
        # vmap, which has no batching rule for the fused CPU kernel (a slow fallback and a warning)
        q = split(self.q(self.norm_q(queries)))
        w = q @ split(k).transpose(-1, -2)
        w = w / scalar(math.sqrt(q.shape[-1]), w)  # [L, heads, Q, K]
        if mask is not None:
            w = w.masked_fill(~mask[..., None, None, :], float("-inf"))
        w = w.softmax(dim=-1)  # every row has self: no NaN
        a = w @ split(v)
        x = queries + self.out(a.transpose(-2, -3).flatten(-2))
        return x + self.ff(self.norm_ff(x))


def masked_mean(tok: Tensor, ok: Tensor | None) -> Tensor:
    """Mean of the tokens ``tok [..., K, d]`` where ``ok [..., K]`` (None: all of them, K > 0; the
    same values: a weight of 1 changes no bit); zero where there is none (N = 1)."""
    if ok is None:
        return tok.sum(dim=-2) / scalar(float(tok.shape[-2]), tok)
    w = ok.unsqueeze(-1).to(tok.dtype)
    return (tok * w).sum(dim=-2) / w.sum(dim=-2).clamp_min(1.0)


def masked_logits(scores: Tensor, valid: Tensor) -> Tensor:
    """``scores`` where ``valid``, else :data:`MASKED_LOGIT`."""
    return scores.masked_fill(~valid, MASKED_LOGIT)


class SetSelectionActor(nn.Module):
    """MAPPO actor: ``obs [..., N, 2(N+M)] -> logits [..., N, M]`` for any N, M (see the module docstring).

    ``n_herders``, ``n_targets``: the sizes it was trained at (a record; the weights fit every
    size). ``hidden``: the per-target score MLP; ``dim``, ``heads``, ``layers``: token width,
    attention heads and rounds; ``scale``: m per unit of the features (rho_0).
    """

    size_agnostic = True

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float, dim: int = 64,
                 heads: int = 4, layers: int = 2, sensing: Sensing | None = None, target_keys: str = "all",
                 goal_radius: float = 0.0, velocities: bool = False):
        super().__init__()
        # not a weight: the goal radius of the scenario it runs in (m), set again by whoever deploys it
        self.goal_radius = float(goal_radius)
        if target_keys not in TARGET_KEYS:
            raise ValueError(f"set_target_keys={target_keys!r} is unknown: allowed one of {list(TARGET_KEYS)}")
        self.target_keys = target_keys
        self.n_herders, self.n_targets, self.hidden, self.scale = n_herders, n_targets, list(hidden), float(scale)
        self.dim, self.heads, self.layers = int(dim), int(heads), int(layers)
        self.sensing = sensing or Sensing()
        self.velocities = bool(velocities)  # the target tokens read velocity_features too
        self.encoder = EntityEncoder(self.dim, self.velocities)
        self.blocks = nn.ModuleList(MaskedAttention(self.dim, self.heads) for _ in range(self.layers))
        self.score = mlp(2 * self.dim, 1, self.hidden)

    def sense(self, obs: Tensor, target_mask: Tensor | None = None, herder_mask: Tensor | None = None
              ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Per row: ``own [..., N, 2]``, the sensed herders ``[..., N, k_h, 2]`` and their validity,
        the sensed targets ``[..., N, k_t, 2]``, their validity and their global index ``[..., N, k_t]``,
        and the global validity ``[..., N, M]`` of the targets (before sensing)."""
        own, others, targets = split_observation(obs)
        t_valid, h_valid = _row_masks(obs, target_mask, herder_mask)
        sense = self.sensing
        m, n_o = targets.shape[-2], others.shape[-2]
        nearest_t, nearest_h = 0 < sense.targets < m, 0 < sense.herders < n_o  # a k-nearest gather of that kind
        # distances only where a gather or the radius reads them
        d_t = (targets - own.unsqueeze(-2)).norm(dim=-1) if nearest_t or sense.radius > 0 else None
        d_h = (others - own.unsqueeze(-2)).norm(dim=-1) if nearest_h or sense.radius > 0 else None
        if nearest_t:
            t_idx, t_ok = k_nearest(d_t, t_valid, sense.targets)
            targets, d_t = _gather(targets, t_idx), d_t.gather(-1, t_idx)
        else:
            t_idx = torch.arange(m, device=obs.device).expand(t_valid.shape)
            t_ok = t_valid
        if nearest_h:
            h_idx, h_ok = k_nearest(d_h, h_valid, sense.herders)
            others, d_h = _gather(others, h_idx), d_h.gather(-1, h_idx)
        else:
            h_ok = h_valid
        if sense.radius > 0:
            # the nearest real target stays sensed whatever the radius: a herder always has a choice
            nearest = torch.where(t_ok, d_t, torch.full_like(d_t, float("inf"))).argmin(dim=-1, keepdim=True)
            keep = torch.zeros_like(t_ok).scatter(-1, nearest, True)
            t_ok = t_ok & ((d_t <= sense.radius) | keep)
            h_ok = h_ok & (d_h <= sense.radius)
        return own, others, h_ok, targets, t_ok, t_idx, t_valid

    def forward(self, obs: Tensor, target_mask: Tensor | None = None, herder_mask: Tensor | None = None,
                velocities: Tensor | None = None) -> Tensor:
        """Logits ``[..., N, M]`` over the global targets; unsensed and padded ones are masked (:func:`masked_logits`).
        Rows of padded herders (``herder_mask`` False) are computed but mean nothing. ``velocities``:
        the targets' ``[..., M, 2]`` (m/s, the env's ``target_vel``), read when the actor was built
        with ``velocities=True`` (None: at rest) and ignored otherwise."""
        own, others, h_ok, targets, t_ok, t_idx, t_valid = self.sense(obs, target_mask, herder_mask)
        lead = own.shape[:-1]  # [..., N]: every herder row is one independent set problem
        flat = lambda x: x.reshape(lead.numel(), *x.shape[len(lead):])  # noqa: E731  (explicit: N-1 may be 0)
        vel = row_velocities(velocities, obs) if self.velocities else None
        if vel is not None and t_idx.shape[-1] < vel.shape[-2]:  # the k nearest, as sense() gathered the targets
            vel = _gather(vel, t_idx)
        own_tok, h_tok, t_tok = self.encoder(flat(own), flat(others), flat(targets), self.scale, self.goal_radius,
                                             None if vel is None else flat(vel))
        h_ok, t_ok = flat(h_ok), flat(t_ok)
        # no mask, no radius: every sensed entity is real, and the masks below change nothing (skipped)
        dense = target_mask is None and herder_mask is None and self.sensing.radius == 0
        always = None if dense else torch.ones_like(t_ok[..., :1])
        for block in self.blocks:
            # each target attends to self, the sensed herders and the sensed targets (as they are this
            # round), or, with target_keys="mean", their masked mean as one key: O(k) per herder, not O(k^2)
            if self.target_keys == "all":
                ctx = torch.cat([own_tok, h_tok, t_tok], dim=-2)
                ok = None if dense else torch.cat([always, h_ok, t_ok], dim=-1)
            else:
                pooled = masked_mean(t_tok, None if dense else t_ok).unsqueeze(-2)
                ctx = torch.cat([own_tok, h_tok, pooled], dim=-2)
                ok = None if dense else torch.cat([always, h_ok, always], dim=-1)
            t_tok = block(t_tok, ctx, ok)
        scores = self.score(torch.cat([t_tok, own_tok.expand_as(t_tok)], dim=-1)).squeeze(-1)
        if not dense:
            scores = masked_logits(scores, t_ok)
        scores = scores.reshape(*lead, -1)
        if scores.shape[-1] == t_valid.shape[-1]:  # every target sensed, in order: slot = global index
            return scores
        # sensed slot -> global target index
        out = torch.full((*lead, t_valid.shape[-1]), MASKED_LOGIT, dtype=scores.dtype,
                         device=scores.device)
        return out.scatter(-1, t_idx, scores)

    def arch(self) -> dict[str, Any]:
        """What :func:`shepherd.policy_io.selection_from_blob` needs to rebuild it."""
        return {"network": "set", "n_herders": self.n_herders, "n_targets": self.n_targets, "hidden": list(self.hidden),
                "scale": self.scale, "features": "set", "dim": self.dim, "heads": self.heads, "layers": self.layers,
                "sensed_targets": self.sensing.targets, "sensed_herders": self.sensing.herders,
                "sensing_radius": float(self.sensing.radius), "target_keys": self.target_keys,
                "goal_radius": self.goal_radius, "entity_features": ENTITY_FEATURES,
                **({"velocities": True} if self.velocities else {})}


class SetCritic(nn.Module):
    """MAPPO's centralised critic at any N, M: ``obs [..., N, 2(N+M)] -> V [..., N, 1]``.

    Row j holds every herder and target (the global state, when the env senses everything), seen
    from herder j. Its value pools all of them: the self token attends to every token, and the
    masked means of the herder and target tokens are added, then an MLP (``hidden``) gives V.
    Attention and means are symmetric, so V is invariant to the order of targets.

    ``pool``: ``"herder"`` computes V_j from every row j (invariant to the order of the other
    herders); ``"team"`` computes one value from herder 1's row, the same global state, and gives
    it to every herder, as :class:`~shepherd.models.selection.CentralCritic`'s ``global`` input
    does: N times less work (at N=5, M=50 the per-row critic is most of an update), exact when the
    herders share their reward (``algo.reward.k_dup`` = 0), a team baseline when they do not.
    """

    POOLS = ("herder", "team")

    def __init__(self, hidden: Sequence[int], scale: float, dim: int = 64, heads: int = 4, goal_radius: float = 0.0,
                 pool: str = "herder", velocities: bool = False):
        super().__init__()
        if pool not in self.POOLS:
            raise ValueError(f"set_critic_pool={pool!r} is unknown: allowed one of {list(self.POOLS)}")
        self.scale, self.goal_radius, self.team = float(scale), float(goal_radius), pool == "team"
        self.velocities = bool(velocities)
        self.encoder = EntityEncoder(dim, self.velocities)
        self.pool = MaskedAttention(dim, heads)
        self.head = mlp(3 * dim, 1, list(hidden))

    def forward(self, obs: Tensor, target_mask: Tensor | None = None, herder_mask: Tensor | None = None,
                velocities: Tensor | None = None) -> Tensor:
        """``velocities``: the targets' ``[..., M, 2]`` (m/s), read when built with ``velocities=True``."""
        own, others, targets = split_observation(obs)
        t_valid, h_valid = _row_masks(obs, target_mask, herder_mask)
        vel = row_velocities(velocities, obs) if self.velocities else None
        n = own.shape[-2]
        if self.team:  # herder 1's row only: the team's value, given to every herder below
            own, t_valid, h_valid = own[..., :1, :], t_valid[..., :1, :], h_valid[..., :1, :]  # [..., 1, *]
            others, targets = others[..., :1, :, :], targets[..., :1, :, :]  # [..., 1, K, 2]
            vel = None if vel is None else vel[..., :1, :, :]
        lead = own.shape[:-1]
        flat = lambda x: x.reshape(lead.numel(), *x.shape[len(lead):])  # noqa: E731  (explicit: N-1 may be 0)
        own_tok, h_tok, t_tok = self.encoder(flat(own), flat(others), flat(targets), self.scale, self.goal_radius,
                                             None if vel is None else flat(vel))
        h_ok, t_ok = flat(h_valid), flat(t_valid)
        ctx = torch.cat([own_tok, h_tok, t_tok], dim=-2)
        pooled = self.pool(own_tok, ctx, torch.cat([torch.ones_like(t_ok[..., :1]), h_ok, t_ok], dim=-1))
        x = torch.cat([pooled.squeeze(-2), masked_mean(h_tok, h_ok), masked_mean(t_tok, t_ok)], dim=-1)
        value = self.head(x).reshape(*lead, 1)
        return value.expand(*lead[:-1], n, 1) if self.team else value


def make_set_actor(arch: dict[str, Any]) -> SetSelectionActor:
    """The actor an ``arch`` dict (:meth:`SetSelectionActor.arch`) describes."""
    sensing = Sensing(int(arch.get("sensed_targets", 0)), int(arch.get("sensed_herders", 0)),
                      float(arch.get("sensing_radius", 0.0)))
    return SetSelectionActor(arch["n_herders"], arch["n_targets"], arch["hidden"], arch["scale"], arch["dim"],
                             arch["heads"], arch["layers"], sensing, arch.get("target_keys", "all"),
                             float(arch.get("goal_radius", 0.0)), bool(arch.get("velocities", False)))




class SetSelectionPolicy(SelectionPolicy):
    """Deployment form of a :class:`SetSelectionActor`: ``obs [..., N, 2(N+M)] -> target index [..., N]``
    (global indices) at any N, M. Unlike :class:`SelectionPolicy` it never folds herder rows into
    the batch: the actor reads N from the observation itself."""

    def __init__(self, net: SetSelectionActor):
        super().__init__("mappo", net)

    def forward(self, obs: Tensor, target_mask: Tensor | None = None, herder_mask: Tensor | None = None,
                velocities: Tensor | None = None) -> Tensor:
        return self.net(obs, target_mask, herder_mask, velocities).argmax(dim=-1)


class VelocityInput(nn.Module):
    """``(obs, target_vel) -> net(obs, velocities=target_vel)``: a set network that reads velocities
    as a TensorDictModule's positional inputs, whose second slot is otherwise ``target_mask``."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, obs: Tensor, velocities: Tensor) -> Tensor:
        return self.net(obs, velocities=velocities)


__all__ = ["MASKED_LOGIT", "TARGET_KEYS", "VELOCITY_FEATURES", "VELOCITY_SCALE", "Sensing", "split_observation",
           "entity_features", "velocity_features", "row_velocities", "load_position_only", "VelocityInput",
           "k_nearest", "EntityEncoder",
           "MaskedAttention",
           "masked_mean", "masked_logits", "SetSelectionActor", "SetCritic", "SetSelectionPolicy", "make_set_actor"]
