"""Batched shepherding dynamics (paper eqs. 1-5), pure torch.

Shapes: herders ``[B, N, 2]``, targets and their velocities ``[B, M, 2]``; units are
metres (m), seconds (s) and m/s. Nothing here draws random numbers: the caller passes the
standard-normal noise in, so the step can be ``torch.compile``d (drawing inside the
compiled function was measured slower than eager) and stays reproducible.

Integration is explicit Euler-Maruyama: the state at ``t + dt`` is built only from the
state at ``t`` (positions move with the velocity at ``t``), and the target noise enters as
``sigma * sqrt(dt) * xi`` with ``xi ~ N(0, I)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from shepherd.physics.vectors import cached, scalar


@dataclass(frozen=True)
class Cohesion:
    """Vaughan et al.'s flock term among targets (``env.targets.model=cohesive``; docs/cohesive.md).

    Target ``i`` feels from every other target ``j``, along ``u_ij = (T_j - T_i) / d_ij``:
    ``(attraction / (offset + d_ij)^2 - repulsion / d_ij^2) u_ij``, attraction at long range and
    repulsion at short range. The two balance at ``d* = offset / (sqrt(attraction / repulsion) - 1)``
    (1 m with the defaults). Each of the two terms is capped at ``force_cap`` like every pairwise term.
    The paper gives no values; these keep a free group of 5 together for the 150 s horizon
    (``python benchmarks/cohesion_radius.py``, docs/figures/cohesive_radius.png).
    """

    attraction: float = 40.0  # long-range attraction strength k_a (m^3/s^2)
    repulsion: float = 10.0  # short-range repulsion strength k_r (m^3/s^2)
    offset: float = 1.0  # softening length R of the attraction, k_a / (R + d)^2 (m)


CONTACT_LAWS = ("force_cap", "kernel_cap")  # env.physics.contact: how the 1/r^2 terms are bounded at contact


@dataclass(frozen=True)
class PhysicsParams:
    """Constants of the model. Defaults are the paper's validation values (Table A1).

    The paper's eqs. (3) and (4) grow as 1/r^2 and are unusable at contact without a bound; it
    states none. ``contact`` names the bound (docs/model.md, "Contact laws"), with ``r = |X_i - X_j|``
    and ``d = X_i - X_j``:

    - ``force_cap``: each pairwise term keeps the printed shape and its magnitude is capped at
      ``force_cap`` (m/s^2): ``min(beta / r^2, force_cap) d / r`` and
      ``min(alpha / r^2, force_cap) d / r`` within ``r_c``. Every agent feels eq. (4) from every
      other. With the defaults the short-range term is a constant 1000 m/s^2 inside ``r_c = 0.1 m``
      (alpha / r^2 >= 4000 there), and the long-range one is capped below 0.2 m.
    - ``kernel_cap``: the law of the authors' public simulator. The kernel multiplying ``d`` is
      capped at ``kernel_cap`` (1/m^3): ``beta min(1/r^3, kernel_cap) d`` (peaks at 4000 m/s^2 at
      0.1 m, then falls linearly to 0), and within ``r_c`` the short-range term is shifted to
      vanish at ``r_c``, ``alpha min(1/r^3 - 1/r_c^3, kernel_cap) d`` (at most about 3175 m/s^2,
      at 0.079 m). Targets feel it from every agent; herders feel it from other herders only.

    ``force_cap = inf`` under ``force_cap`` is the paper's equations with no bound.
    ``min_distance`` floors distances before dividing, so that the 1/r^3 terms stay finite when
    two agents coincide.
    """

    sigma: float = 3.0  # target noise strength (m/s^{3/2})
    beta: float = 40.0  # herder->target long-range repulsion strength (m^3/s^2)
    alpha: float = 40.0  # short-range repulsion strength between all agents (m^3/s^2; m^3/s for herders)
    zeta: float = 4.0  # target velocity damping (1/s)
    r_c: float = 0.1  # short-range repulsion cut-off radius (m)
    v_h: float = 12.0  # bound on each component of the herder control (m/s)
    dt: float = 0.01  # integration step (s)
    force_cap: float = 1000.0  # contact=force_cap: cap on every pairwise term's magnitude (m/s^2; inf: none)
    contact: str = "force_cap"  # the contact law, one of CONTACT_LAWS
    kernel_cap: float = 1000.0  # contact=kernel_cap: cap on the 1/r^3 kernel (1/m^3; inf: none)
    min_distance: float = 1e-6  # distance floor before dividing (m)
    cohesion: Cohesion | None = None  # None: the paper's Langevin targets; else Vaughan et al.'s flock term added


PERTURBABLE = ("sigma", "zeta", "beta")  # the target-model constants the paper's robustness analysis varies


class EnvPhysics(NamedTuple):
    """Per-environment values ``[B]`` of the constants in :data:`PERTURBABLE`, overriding the
    scalars of :class:`PhysicsParams` (a robustness analysis draws one set per episode)."""

    sigma: Tensor  # target noise strength (m/s^{3/2})
    zeta: Tensor  # target velocity damping (1/s)
    beta: Tensor  # herder->target long-range repulsion strength (m^3/s^2)

    @classmethod
    def nominal(cls, p: PhysicsParams, batch: int, device: torch.device | str = "cpu") -> "EnvPhysics":
        """Every environment at the scalar values of ``p``."""
        return cls(*(torch.full((batch,), float(getattr(p, k)), device=device) for k in PERTURBABLE))


def pair_masks(k: int, m: int, dtype: torch.dtype, device: torch.device) -> tuple[Tensor, Tensor]:
    """Which of ``K`` agents (targets first, then herders) are targets, ``rows [K]`` bool, and
    the long-range pairs, target rows and herder columns, ``long_mask [K, K]`` in ``dtype``:
    constants of the sizes, built once (:func:`~shepherd.physics.vectors.cached`)."""
    def build() -> tuple[Tensor, Tensor]:
        rows = torch.arange(k, device=device) < m
        return rows, (rows.unsqueeze(-1) & ~rows.unsqueeze(-2)).to(dtype)

    return cached(("pair_masks", k, m, dtype, torch.device(device)), build)


def _per_env(value: Tensor) -> Tensor:
    """``[B]`` -> ``[B, 1, 1]``, broadcasting over agents and coordinates."""
    return value.reshape(-1, 1, 1)


def _inverse_square_push(diff: Tensor, strength: float, cap: float, min_distance: float) -> tuple[Tensor, Tensor]:
    """``strength * diff / |diff|^3`` with its magnitude capped at ``cap``.

    Returns the force ``[..., 2]`` and the distance ``[...]``. Coincident agents
    (``diff == 0``) get zero force: the direction is undefined and any choice would be arbitrary.
    """
    dist = diff.norm(dim=-1).clamp_min(min_distance)
    magnitude = (strength / dist.square()).clamp_max(cap)
    return diff * (magnitude / dist).unsqueeze(-1), dist


def _capped_kernel(diff: Tensor, strength: float | Tensor, p: PhysicsParams, shift: bool) -> tuple[Tensor, Tensor]:
    """``contact=kernel_cap``: ``strength * min(1/r^3 - [shift] 1/r_c^3, kernel_cap) * diff``.

    Returns the force ``[..., 2]`` and the distance ``[...]``; coincident agents get zero force.
    """
    dist = diff.norm(dim=-1).clamp_min(p.min_distance)
    kernel = dist.pow(-3)
    if shift:
        kernel = kernel - p.r_c ** -3
    return diff * (strength * kernel.clamp_max(p.kernel_cap)).unsqueeze(-1), dist


def herder_target_repulsion(targets: Tensor, herders: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (3): ``beta * sum_j (T_i - H_j) / |T_i - H_j|^3``, pushing each target away from each herder,
    bounded at contact by ``p.contact`` (:class:`PhysicsParams`).

    The printed equation carries a stray minus sign; the text says the force is repulsive.
    Returns ``[B, M, 2]`` (m/s^2). Reference form; :func:`interaction_forces` is the fused one.
    """
    diff = targets.unsqueeze(-2) - herders.unsqueeze(-3)  # [B, M, N, 2]
    if p.contact == "kernel_cap":
        force, _ = _capped_kernel(diff, p.beta, p, shift=False)
    else:
        force, _ = _inverse_square_push(diff, p.beta, p.force_cap, p.min_distance)
    return force.sum(dim=-2)


def short_range_repulsion(agents: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (4) among all agents: ``alpha * sum_{j: |X_i - X_j| <= r_c} (X_i - X_j)/|X_i - X_j|^3``,
    bounded at contact by ``p.contact`` (under ``kernel_cap``, shifted to vanish at ``r_c``).

    ``agents`` is ``[B, K, 2]``; returns ``[B, K, 2]``: every agent feels every other. Who feels
    whom under ``kernel_cap`` (herders only herders) is :func:`interaction_forces`'. Reference form.
    """
    diff = agents.unsqueeze(-2) - agents.unsqueeze(-3)  # [B, K, K, 2]; the diagonal is 0 -> 0 force
    if p.contact == "kernel_cap":
        if not p.r_c > 0:
            return torch.zeros_like(agents)
        force, dist = _capped_kernel(diff, p.alpha, p, shift=True)
    else:
        force, dist = _inverse_square_push(diff, p.alpha, p.force_cap, p.min_distance)
    return (force * (dist <= p.r_c).unsqueeze(-1)).sum(dim=-2)


def target_cohesion(targets: Tensor, p: PhysicsParams) -> Tensor:
    """The flock term of :class:`Cohesion` on each target, ``[B, M, 2]`` (m/s^2); zero without
    ``p.cohesion``. Reference form; :func:`interaction_forces` is the fused one."""
    if p.cohesion is None:
        return torch.zeros_like(targets)
    c = p.cohesion
    diff = targets.unsqueeze(-2) - targets.unsqueeze(-3)  # [B, M, M, 2]: T_i - T_j, zero on the diagonal
    dist = diff.norm(dim=-1).clamp_min(p.min_distance)
    push = (c.repulsion / dist.square()).clamp_max(p.force_cap)
    pull = (c.attraction / (c.offset + dist).square()).clamp_max(p.force_cap)
    return (diff * ((push - pull) / dist).unsqueeze(-1)).sum(dim=-2)


# From this many targets on, interaction_forces splits the pairs by kind and finds the target
# pairs within r_c by a sort-and-sweep rather than over all M^2 pairs: 7x faster at N=10, M=100
# (docs/notes/performance.md, "Large herds"). Below it the fused pass runs, so the N=2, M=5 numbers do not
# depend on the split, to the bit.
SPLIT_MIN_TARGETS = 16
SWEEP_WINDOW = 8  # target pairs compared per target in x order; more neighbours within r_c: dense


def interaction_forces(targets: Tensor, herders: Tensor, p: PhysicsParams, beta: Tensor | None = None
                       ) -> tuple[Tensor, Tensor]:
    """Eqs. (3) and (4) in one pass over all pairs: ``(force on targets [B, M, 2], on herders [B, N, 2])``.

    With ``p.cohesion`` the same pass adds the flock term among targets (:func:`target_cohesion`).
    Every pair's terms are bounded separately by ``p.contact`` (:class:`PhysicsParams`). Herders
    feel only the short-range term: from every agent under ``force_cap``, from other herders under
    ``kernel_cap``. ``beta`` ``[B]`` (optional) replaces ``p.beta`` per environment. (Summing as
    ``X_i sum_j c_ij - sum_j c_ij X_j`` with a matmul would be cheaper but loses the exact zero for
    coincident agents to float cancellation, so the differences are kept.)
    With ``M >= SPLIT_MIN_TARGETS`` and no cohesion, :func:`_split_interaction_forces` computes the
    same pairwise terms; only the order of the sums, so the last bits, differ.
    """
    m = targets.shape[-2]
    if m >= SPLIT_MIN_TARGETS and p.cohesion is None:
        return _split_interaction_forces(targets, herders, p, beta)
    if p.contact == "kernel_cap":
        return _kernel_cap_interaction_forces(targets, herders, p, beta)
    x = torch.cat([targets, herders], dim=-2)  # [B, K, 2]
    diff, r2 = _pair_differences(x, p.min_distance)
    inv_r2 = r2.reciprocal()
    # long range acts on target rows from herder columns only
    rows, long_mask = pair_masks(x.shape[-2], m, x.dtype, x.device)
    mag = ((scalar(p.beta, inv_r2) if beta is None else _per_env(beta)) * inv_r2).clamp_max(p.force_cap) * long_mask
    if p.alpha > 0.0:  # training physics (alpha = 0) skips the short-range term entirely
        near = (r2 <= scalar(p.r_c**2, r2)).to(x.dtype)
        mag = mag + (scalar(p.alpha, inv_r2) * inv_r2).clamp_max(p.force_cap) * near
    if p.cohesion is not None:  # env.targets.model=cohesive: target rows from target columns
        coh = p.cohesion
        same = (rows.unsqueeze(-1) & rows.unsqueeze(-2)).to(x.dtype)
        push = (coh.repulsion * inv_r2).clamp_max(p.force_cap)
        pull = (coh.attraction / (coh.offset + r2.sqrt()).square()).clamp_max(p.force_cap)
        mag = mag + (push - pull) * same
    c = mag * inv_r2.sqrt()  # |F_ij| / |X_i - X_j|; zero on the diagonal, where the differences are
    force = _pair_sum(diff, c)
    return force[..., :m, :], force[..., m:, :]


def _pair_differences(x: Tensor, min_distance: float) -> tuple[Tensor | tuple[Tensor, Tensor], Tensor]:
    """Every pair's ``X_i - X_j`` of agents ``x [B, K, 2]`` and its squared length floored at
    ``min_distance^2`` (``[B, K, K]``, m^2): ``(diff, r2)``, for :func:`_pair_sum`.

    Without autograd, ``diff`` is ``(dx, dy)``, ``[B, K, K]`` each (m): a broadcast subtraction
    whose innermost dimension has two elements is not vectorised (at B=500, K=7 it alone took a
    quarter of the step), and the values are the same to the bit. Where autograd records (APG
    differentiates through the physics), ``diff`` is one ``[B, K, K, 2]`` tensor: the per-coordinate
    form's backward adds the gradient terms in another order, and a last-bit change in a gradient
    is a different training run, so APG trains here as it did for every shipped driver.
    """
    if x.requires_grad and torch.is_grad_enabled():
        diff = x.unsqueeze(-2) - x.unsqueeze(-3)
        return diff, diff.square().sum(dim=-1).clamp_min(min_distance**2)
    xs, ys = x[..., 0], x[..., 1]
    dx = xs.unsqueeze(-1) - xs.unsqueeze(-2)
    dy = ys.unsqueeze(-1) - ys.unsqueeze(-2)
    return (dx, dy), (dx * dx + dy * dy).clamp_min(min_distance**2)


def _pair_sum(diff: Tensor | tuple[Tensor, Tensor], c: Tensor) -> Tensor:
    """``sum_j c_ij (X_i - X_j)``, ``[B, K, 2]``, from :func:`_pair_differences`' ``diff`` and the
    coefficients ``c [B, K, K]``. (On CPU, for K <= 7 agents, the per-coordinate form adds the
    terms in the order the ``[B, K, K, 2]`` form's reduction over its second-last dimension does;
    from K = 8 on, torch's vectorised reductions group them differently, so the last bits depend
    on which of the two forms runs.)"""
    if isinstance(diff, Tensor):
        return (diff * c.unsqueeze(-1)).sum(dim=-2)
    dx, dy = diff
    return torch.stack([(dx * c).sum(dim=-1), (dy * c).sum(dim=-1)], dim=-1)


def _inverse_cube(r2: Tensor) -> Tensor:
    """``1/r^3`` from squared distances (already floored at ``min_distance^2``)."""
    inv_r = r2.rsqrt()
    return inv_r * inv_r * inv_r


def _shifted_kernel(inv_r3: Tensor, p: PhysicsParams) -> Tensor:
    """``contact=kernel_cap``'s short-range kernel ``min(1/r^3 - 1/r_c^3, kernel_cap)`` (1/m^3); the
    caller masks the pairs beyond ``r_c`` (where it is negative) and multiplies by ``alpha``."""
    return (inv_r3 - scalar(p.r_c ** -3, inv_r3)).clamp_max(p.kernel_cap)


def _kernel_cap_interaction_forces(targets: Tensor, herders: Tensor, p: PhysicsParams, beta: Tensor | None
                                   ) -> tuple[Tensor, Tensor]:
    """:func:`interaction_forces` under ``contact=kernel_cap`` (:class:`PhysicsParams`), one pass over
    all pairs: targets feel eq. (3) from herders and the shifted eq. (4) from every agent, herders
    the shifted eq. (4) from other herders only. The flock term, if any, is as under ``force_cap``."""
    m = targets.shape[-2]
    x = torch.cat([targets, herders], dim=-2)  # [B, K, 2]
    diff, r2 = _pair_differences(x, p.min_distance)
    inv_r3 = _inverse_cube(r2)
    rows, long_mask = pair_masks(x.shape[-2], m, x.dtype, x.device)  # True: a target; target rows, herder columns
    c = (scalar(p.beta, inv_r3) if beta is None else _per_env(beta)) * inv_r3.clamp_max(p.kernel_cap) * long_mask
    if p.alpha > 0.0 and p.r_c > 0.0:
        felt = rows.unsqueeze(-1) | ~rows.unsqueeze(-2)  # targets feel everyone; herders feel herders
        near = ((r2 <= scalar(p.r_c**2, r2)) & felt).to(x.dtype)
        c = c + scalar(p.alpha, inv_r3) * _shifted_kernel(inv_r3, p) * near
    if p.cohesion is not None:
        coh = p.cohesion
        same = (rows.unsqueeze(-1) & rows.unsqueeze(-2)).to(x.dtype)
        inv_r = r2.rsqrt()
        inv_r2 = inv_r * inv_r
        push = (coh.repulsion * inv_r2).clamp_max(p.force_cap)
        pull = (coh.attraction / (coh.offset + r2.sqrt()).square()).clamp_max(p.force_cap)
        c = c + (push - pull) * same * inv_r
    force = _pair_sum(diff, c)  # zero on the diagonal because the differences are zero there
    return force[..., :m, :], force[..., m:, :]


def _short_range_terms(d: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (4)'s term for pairs ``d [..., 2]`` within r_c, else 0, bounded by ``p.contact``: capped
    ``alpha d / |d|^3`` with the same operations as the fused pass of :func:`interaction_forces`,
    or the shifted, kernel-capped term of ``kernel_cap``."""
    r2 = d.square().sum(dim=-1).clamp_min(p.min_distance**2)
    if p.contact == "kernel_cap":
        if not p.r_c > 0.0:
            return torch.zeros_like(d)
        kernel = _shifted_kernel(_inverse_cube(r2), p)
        return d * (scalar(p.alpha, r2) * kernel * (r2 <= scalar(p.r_c**2, r2)).to(d.dtype)).unsqueeze(-1)
    inv_r2 = r2.reciprocal()
    c = (scalar(p.alpha, r2) * inv_r2).clamp_max(p.force_cap) * (r2 <= scalar(p.r_c**2, r2)).to(d.dtype) * inv_r2.sqrt()
    return d * c.unsqueeze(-1)


def _near_target_repulsion(targets: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (4) among targets only, ``[B, M, 2]``, from the pairs within r_c found by sort-and-sweep.

    Sorted by x, a pair within r_c is at most ``SWEEP_WINDOW`` places apart unless some window of
    that many targets spans less than r_c in x; then (crowds far denser than a gathered herd) the
    dense M^2 form runs instead. The terms of the pairs found are those of the dense form, and
    both members of a pair get them (with opposite signs, exactly).
    """
    b, m = targets.shape[0], targets.shape[-2]
    w = min(SWEEP_WINDOW, m - 1)
    xs, order = targets[..., 0].sort(dim=-1)
    if bool((xs[:, w:] - xs[:, :-w] <= p.r_c).any()):
        return _short_range_terms(targets.unsqueeze(-2) - targets.unsqueeze(-3), p).sum(dim=-2)
    padded = torch.cat([xs, xs.new_full((b, w), float("inf"))], dim=-1)
    window = padded.unfold(-1, w + 1, 1)  # [B, M, w + 1]: each target and the next w in x order
    env, at, offset = (window[..., 1:] - window[..., :1] <= p.r_c).nonzero(as_tuple=True)
    out = torch.zeros_like(targets)
    if env.numel() == 0:
        return out
    i, j = order[env, at], order[env, at + offset + 1]
    f = _short_range_terms(targets[env, i] - targets[env, j], p)
    return out.index_put((torch.cat([env, env]), torch.cat([i, j])), torch.cat([f, -f]), accumulate=True)


def _split_interaction_forces(targets: Tensor, herders: Tensor, p: PhysicsParams, beta: Tensor | None
                              ) -> tuple[Tensor, Tensor]:
    """:func:`interaction_forces` for large herds, by kind of pair: herder-target pairs dense
    ``[B, M, N]`` (eq. 3 on targets, eq. 4 both ways), herder-herder dense ``[B, N, N]`` (eq. 4),
    and target-target pairs within r_c only (eq. 4, :func:`_near_target_repulsion`)."""
    d = targets.unsqueeze(-2) - herders.unsqueeze(-3)  # [B, M, N, 2]: T_i - H_j
    r2 = d.square().sum(dim=-1).clamp_min(p.min_distance**2)
    if p.contact == "kernel_cap":
        return _split_kernel_cap_forces(targets, herders, d, r2, p, beta)
    inv_r2 = r2.reciprocal()
    long = ((scalar(p.beta, inv_r2) if beta is None else _per_env(beta)) * inv_r2).clamp_max(p.force_cap)
    inv_r = inv_r2.sqrt()
    if not p.alpha > 0.0:  # training physics: the long range only, herders feel nothing
        return (d * (long * inv_r).unsqueeze(-1)).sum(dim=-2), torch.zeros_like(herders)
    short = (scalar(p.alpha, inv_r2) * inv_r2).clamp_max(p.force_cap) * (r2 <= scalar(p.r_c**2, r2)).to(d.dtype)
    force_t = (d * ((long + short) * inv_r).unsqueeze(-1)).sum(dim=-2)
    force_h = -(d * (short * inv_r).unsqueeze(-1)).sum(dim=-3)
    force_h = force_h + _short_range_terms(herders.unsqueeze(-2) - herders.unsqueeze(-3), p).sum(dim=-2)
    return force_t + _near_target_repulsion(targets, p), force_h


def _split_kernel_cap_forces(targets: Tensor, herders: Tensor, d: Tensor, r2: Tensor, p: PhysicsParams,
                             beta: Tensor | None) -> tuple[Tensor, Tensor]:
    """:func:`_split_interaction_forces` under ``contact=kernel_cap``: herder-target pairs
    (``d = T_i - H_j``, ``r2`` their squared distances) push targets only; herders feel herders."""
    inv_r3 = _inverse_cube(r2)
    c = (scalar(p.beta, inv_r3) if beta is None else _per_env(beta)) * inv_r3.clamp_max(p.kernel_cap)
    if not (p.alpha > 0.0 and p.r_c > 0.0):
        return (d * c.unsqueeze(-1)).sum(dim=-2), torch.zeros_like(herders)
    c = c + scalar(p.alpha, inv_r3) * _shifted_kernel(inv_r3, p) * (r2 <= scalar(p.r_c**2, r2)).to(d.dtype)
    force_t = (d * c.unsqueeze(-1)).sum(dim=-2) + _near_target_repulsion(targets, p)
    force_h = _short_range_terms(herders.unsqueeze(-2) - herders.unsqueeze(-3), p).sum(dim=-2)
    return force_t, force_h


def clip_control(u: Tensor, v_h: float) -> Tensor:
    """Eq. (5): each component of the herder control is bounded to ``[-v_h, v_h]``."""
    return u.clamp(scalar(-v_h, u), scalar(v_h, u))


def dynamics_step(
    herders: Tensor, targets: Tensor, velocities: Tensor, u: Tensor, noise: Tensor, p: PhysicsParams,
    env: EnvPhysics | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """Advance every environment by one Euler-Maruyama step of length ``p.dt``.

    Args:
        herders: ``[B, N, 2]`` herder positions (m).
        targets: ``[B, M, 2]`` target positions (m).
        velocities: ``[B, M, 2]`` target velocities (m/s).
        u: ``[B, N, 2]`` requested herder velocities (m/s); clipped to ``[-v_h, v_h]``.
        noise: ``[B, M, 2]`` standard-normal draws for the target noise.
        p: model constants.
        env: per-environment ``sigma``, ``zeta``, ``beta`` ``[B]`` replacing those of ``p``; the
            scalar path is unchanged when it is None, and equal values reproduce it exactly.

    Returns:
        ``(herders, targets, velocities)`` at ``t + dt``.
    """
    if env is None:
        force_t, force_h = interaction_forces(targets, herders, p)
        damping, noise_scale = -p.zeta, p.sigma * p.dt**0.5
    else:
        force_t, force_h = interaction_forces(targets, herders, p, env.beta)
        # the scalar path rounds sigma * sqrt(dt) from float64; so does this one, to match it exactly
        damping = _per_env(-env.zeta)
        noise_scale = _per_env((env.sigma.double() * p.dt**0.5).to(noise.dtype))
    dt = scalar(p.dt, velocities)  # 0-dim tensors: no conversion per op (vectors.scalar)
    accel = scalar(damping, velocities) * velocities + force_t
    new_velocities = velocities + accel * dt + scalar(noise_scale, noise) * noise
    new_targets = targets + velocities * dt
    new_herders = herders + (force_h + clip_control(u, p.v_h)) * dt
    return new_herders, new_targets, new_velocities


def compiled_dynamics_step(dynamic: bool | None = None) -> Callable[..., tuple[Tensor, Tensor, Tensor]]:
    """``torch.compile(dynamics_step, dynamic=dynamic)`` with the sort-and-sweep pair search of
    :func:`_near_target_repulsion` left out of the graph and run eagerly (its pair lists are
    data-dependent). ``torch.compiler.disable`` is applied here, at the first compile, rather than
    as a decorator: it imports ``torch._dynamo`` (about 2 s), which an eager process never needs."""
    global _near_target_repulsion, _pairs_eager
    if not _pairs_eager:
        _near_target_repulsion = torch.compiler.disable(_near_target_repulsion)
        _pairs_eager = True
    return torch.compile(dynamics_step, dynamic=dynamic)


_pairs_eager = False  # True once _near_target_repulsion is kept out of compiled graphs
