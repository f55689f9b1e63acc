"""The contact laws of ``env.physics.contact`` (PhysicsParams): ``force_cap`` and ``kernel_cap``.

Against hand-computed forces at 0.05, 0.08 and 0.15 m for every kind of pair, against a
pair-by-pair loop written from the equations (fused pass and large-herd pass), the same
trajectory as ``force_cap`` away from contact, gradients and a compiled step, and the config keys.
"""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.physics.dynamics import (
    SPLIT_MIN_TARGETS,
    PhysicsParams,
    compiled_dynamics_step,
    dynamics_step,
    herder_target_repulsion,
    interaction_forces,
    short_range_repulsion,
)

F64 = torch.float64


def pair_forces(kind: str, r: float, p: PhysicsParams) -> tuple[float, float]:
    """x-force on the agent at ``(r, 0)`` and on the one at the origin, for one pair of ``kind``
    (``ht``: target at r, herder at 0; ``hh``: two herders; ``tt``: two targets), nothing else."""
    a = torch.tensor([[[r, 0.0]]], dtype=F64)
    o = torch.tensor([[[0.0, 0.0]]], dtype=F64)
    if kind == "ht":
        ft, fh = interaction_forces(a, o, p)
        return ft[0, 0, 0].item(), fh[0, 0, 0].item()
    if kind == "hh":  # a lone target far away: its forces on the herders are 40 / 1e8^2, nothing
        far = torch.tensor([[[1e8, 0.0]]], dtype=F64)
        _, fh = interaction_forces(far, torch.cat([a, o], dim=1), p)
        return fh[0, 0, 0].item(), fh[0, 1, 0].item()
    far = torch.tensor([[[1e8, 0.0]]], dtype=F64)
    ft, _ = interaction_forces(torch.cat([a, o], dim=1), far, p)
    return ft[0, 0, 0].item(), ft[0, 1, 0].item()


# (kind, r): expected x-force on the agent at r, on the agent at 0 (m/s^2), alpha = beta = 40, r_c = 0.1,
# cap 1000. kernel_cap: beta r min(1/r^3, 1000) + alpha r min(1/r^3 - 1000, 1000) [r <= r_c]; the herder
# of a herder-target pair feels nothing. force_cap: min(beta / r^2, 1000) + min(alpha / r^2, 1000) [r <= r_c].
HAND = {
    "kernel_cap": {
        ("ht", 0.05): (40 * 0.05 * 1000 + 40 * 0.05 * 1000, 0.0),        # 1/r^3 = 8000: both kernels capped
        ("ht", 0.08): (40 * 0.08 * 1000 + 40 * 0.08 * 953.125, 0.0),     # 1/r^3 = 1953.125: 3200 + 3050
        ("ht", 0.15): (40 / 0.15**2, 0.0),                                # 1777.8: beyond r_c, below the cap
        ("hh", 0.05): (2000.0, -2000.0), ("hh", 0.08): (3050.0, -3050.0), ("hh", 0.15): (0.0, 0.0),
        ("tt", 0.05): (2000.0, -2000.0), ("tt", 0.08): (3050.0, -3050.0), ("tt", 0.15): (0.0, 0.0),
    },
    "force_cap": {
        ("ht", 0.05): (2000.0, -1000.0), ("ht", 0.08): (2000.0, -1000.0), ("ht", 0.15): (1000.0, 0.0),
        ("hh", 0.05): (1000.0, -1000.0), ("hh", 0.08): (1000.0, -1000.0), ("hh", 0.15): (0.0, 0.0),
        ("tt", 0.05): (1000.0, -1000.0), ("tt", 0.08): (1000.0, -1000.0), ("tt", 0.15): (0.0, 0.0),
    },
}


@pytest.mark.parametrize("law", sorted(HAND))
@pytest.mark.parametrize("kind, r", sorted(HAND["force_cap"]))
def test_contact_forces_against_hand_computed(law: str, kind: str, r: float) -> None:
    got = pair_forces(kind, r, PhysicsParams(contact=law))
    assert got == pytest.approx(HAND[law][(kind, r)], rel=1e-12, abs=1e-9)


def test_kernel_cap_peaks_as_the_equations_say() -> None:
    """Herder->target peaks at beta * 1000 * 0.1 = 4000 m/s^2 at 0.1 m; the shifted short range at
    alpha (2000^(2/3) - 1000 / 2000^(1/3)) = 3174.8 m/s^2 at r = 2000^(-1/3) = 0.0794 m."""
    p = PhysicsParams(contact="kernel_cap", alpha=0.0)
    r = torch.linspace(0.01, 1.0, 9901, dtype=F64)
    h = torch.zeros(r.numel(), 1, 2, dtype=F64)
    t = torch.stack([r, torch.zeros_like(r)], dim=-1).unsqueeze(1)
    f = interaction_forces(t, h, p)[0][:, 0, 0]
    assert f.max().item() == pytest.approx(4000.0, rel=1e-9)
    assert r[f.argmax()].item() == pytest.approx(0.1, abs=1e-4)
    far = torch.full_like(r, 1e8)
    pair = torch.stack([torch.stack([r, torch.zeros_like(r)], -1), torch.zeros(r.numel(), 2, dtype=F64)], 1)
    fh = interaction_forces(torch.stack([far, far], -1).unsqueeze(1), pair, PhysicsParams(contact="kernel_cap"))[1]
    peak = 40 * (2000 ** (2 / 3) - 1000 / 2000 ** (1 / 3))
    assert fh[:, 0, 0].max().item() == pytest.approx(peak, abs=40000 * 1e-4)  # the grid: 1e-4 m, slope 40000 m/s^2 per m
    assert r[fh[:, 0, 0].argmax()].item() == pytest.approx(2000 ** (-1 / 3), abs=2e-4)


def loop_reference(targets: torch.Tensor, herders: torch.Tensor, p: PhysicsParams) -> tuple[torch.Tensor, torch.Tensor]:
    """The kernel-cap law pair by pair, from the equations: targets feel beta min(1/r^3, K) d from
    each herder and alpha min(1/r^3 - 1/r_c^3, K) d from every agent within r_c; herders feel the
    latter from herders only."""
    ft, fh = torch.zeros_like(targets), torch.zeros_like(herders)
    agents = [(x, "t", i) for i, x in enumerate(targets[0])] + [(x, "h", j) for j, x in enumerate(herders[0])]
    for xi, ki, i in agents:
        total = torch.zeros(2, dtype=F64)
        for xj, kj, j in agents:
            if (ki, i) == (kj, j):
                continue
            d = xi - xj
            r = max(float(d.norm()), p.min_distance)
            if ki == "t" and kj == "h":
                total += p.beta * min(r ** -3, p.kernel_cap) * d
            if r <= p.r_c and (ki == "t" or kj == "h"):
                total += p.alpha * min(r ** -3 - p.r_c ** -3, p.kernel_cap) * d
        (ft if ki == "t" else fh)[0, i] = total
    return ft, fh


@pytest.mark.parametrize("m", [5, SPLIT_MIN_TARGETS + 4])  # the fused pass, and the large-herd pass
def test_kernel_cap_matches_pair_by_pair_loop(m: int) -> None:
    gen = torch.Generator().manual_seed(3)
    p = PhysicsParams(contact="kernel_cap")
    targets = (torch.rand(1, m, 2, generator=gen, dtype=F64) - 0.5) * 3.0
    herders = (torch.rand(1, 3, 2, generator=gen, dtype=F64) - 0.5) * 3.0
    targets[0, 1] = targets[0, 0] + torch.tensor([0.06, 0.02], dtype=F64)   # target-target within r_c
    targets[0, 2] = herders[0, 0] + torch.tensor([0.0, 0.07], dtype=F64)    # herder-target within r_c
    herders[0, 2] = herders[0, 1] + torch.tensor([0.04, 0.0], dtype=F64)    # herder-herder within r_c
    got_t, got_h = interaction_forces(targets, herders, p)
    exp_t, exp_h = loop_reference(targets, herders, p)
    torch.testing.assert_close(got_t, exp_t, rtol=1e-12, atol=1e-9)
    torch.testing.assert_close(got_h, exp_h, rtol=1e-12, atol=1e-9)
    assert exp_h.abs().max() > 1000.0  # the planted herder pair is felt


def test_reference_forms_follow_the_law() -> None:
    """herder_target_repulsion and short_range_repulsion (every agent feels every other) take the law."""
    p = PhysicsParams(contact="kernel_cap")
    t = torch.tensor([[[0.08, 0.0]]], dtype=F64)
    h = torch.zeros(1, 1, 2, dtype=F64)
    assert herder_target_repulsion(t, h, p)[0, 0, 0].item() == pytest.approx(3200.0, rel=1e-12)
    short = short_range_repulsion(torch.cat([t, h], dim=1), p)
    assert short[0, :, 0].tolist() == pytest.approx([3050.0, -3050.0], rel=1e-12)


def far_apart_start(b: int, n: int, m: int, gen: torch.Generator) -> tuple[torch.Tensor, ...]:
    """Agents on a jittered 3 m grid, so that every pair starts more than 2 m apart."""
    k = n + m
    side = math.ceil(math.sqrt(k))
    grid = torch.stack(torch.meshgrid(torch.arange(side), torch.arange(side), indexing="ij"), -1).reshape(-1, 2)[:k]
    x = grid.to(F64) * 3.0 + (torch.rand(b, k, 2, generator=gen, dtype=F64) - 0.5) * 0.4
    return x[:, n:], x[:, :n], torch.zeros(b, m, 2, dtype=F64)


def min_pair_distance(targets: torch.Tensor, herders: torch.Tensor) -> float:
    x = torch.cat([targets, herders], dim=1)
    d = (x.unsqueeze(-2) - x.unsqueeze(-3)).norm(dim=-1)
    k = x.shape[1]
    return d[:, ~torch.eye(k, dtype=torch.bool)].min().item()


@pytest.mark.parametrize("m", [5, SPLIT_MIN_TARGETS])
def test_laws_agree_away_from_contact(m: int) -> None:
    """Every pair more than 0.75 m apart at every step: both laws are eqs. (3)-(4) there, so 200
    noiseless steps give the same trajectory to float64 rounding."""
    gen = torch.Generator().manual_seed(0)
    targets, herders, vel = far_apart_start(8, 2, m, gen)
    u = (torch.rand(8, 2, 2, generator=gen, dtype=F64) - 0.5) * 2.0
    noise = torch.zeros_like(targets)
    states = {}
    for law in ("force_cap", "kernel_cap"):
        p = PhysicsParams(contact=law)
        h, t, v = herders.clone(), targets.clone(), vel.clone()
        closest = math.inf
        for _ in range(200):
            h, t, v = dynamics_step(h, t, v, u, noise, p)
            closest = min(closest, min_pair_distance(t, h))
        assert closest > 0.75  # the premise: no contact anywhere along the way
        states[law] = (h, t, v)
    moved = (states["force_cap"][1] - targets).abs().max().item()
    assert moved > 0.01  # the herders' repulsion did act
    for a, b in zip(states["force_cap"], states["kernel_cap"]):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)


def test_laws_differ_at_contact() -> None:
    """A herder 0.08 m behind a target: one step moves the target's velocity by (6250 - 2000) dt more
    under kernel_cap, and the herder not at all (it feels no target) instead of 1000 dt."""
    t = torch.tensor([[[0.08, 0.0]]], dtype=F64)
    h = torch.zeros(1, 1, 2, dtype=F64)
    v = torch.zeros_like(t)
    zero = torch.zeros_like(h)
    out = {law: dynamics_step(h, t, v, zero, torch.zeros_like(t), PhysicsParams(contact=law))
           for law in ("force_cap", "kernel_cap")}
    dv = out["kernel_cap"][2][0, 0, 0] - out["force_cap"][2][0, 0, 0]
    assert dv.item() == pytest.approx((6250.0 - 2000.0) * 0.01, rel=1e-12)
    assert out["kernel_cap"][0][0, 0, 0].item() == 0.0
    assert out["force_cap"][0][0, 0, 0].item() == pytest.approx(-1000.0 * 0.01, rel=1e-12)


def contact_batch(m: int) -> tuple[torch.Tensor, ...]:
    """Four environments of 2 herders and ``m`` targets in a 2 m box, a target 5 cm from a herder."""
    gen = torch.Generator().manual_seed(1)
    targets = (torch.rand(4, m, 2, generator=gen) - 0.5) * 2.0
    herders = (torch.rand(4, 2, 2, generator=gen) - 0.5) * 2.0
    targets[:, 1] = herders[:, 0] + torch.tensor([0.05, 0.0])
    return herders, targets, torch.zeros_like(targets), torch.randn(targets.shape, generator=gen)


@pytest.mark.parametrize("m", [5, SPLIT_MIN_TARGETS])
def test_kernel_cap_has_gradients(m: int) -> None:
    """APG back-propagates through the step."""
    p = PhysicsParams(contact="kernel_cap")
    herders, targets, vel, noise = contact_batch(m)
    u = torch.zeros_like(herders, requires_grad=True)
    h1, t1, v1 = dynamics_step(herders, targets, vel, u, noise, p)
    _, _, v2 = dynamics_step(h1, t1, v1, u, noise, p)  # the control reaches the targets through h1
    v2.square().sum().backward()
    assert u.grad is not None and torch.isfinite(u.grad).all() and u.grad.abs().sum() > 0


@pytest.mark.slow  # torch.compile: about 20 s per shape
@pytest.mark.parametrize("m", [5, SPLIT_MIN_TARGETS])
def test_kernel_cap_compiles(m: int) -> None:
    """The simulator may torch.compile the step (env.compile=true): the same numbers as eager."""
    p = PhysicsParams(contact="kernel_cap")
    herders, targets, vel, noise = contact_batch(m)
    args = (herders, targets, vel, torch.zeros_like(herders), noise)
    eager = dynamics_step(*args, p)
    compiled = compiled_dynamics_step(dynamic=False)(*args, p)
    for a, b in zip(compiled, eager):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-4)


def test_kernel_cap_without_short_range_radius_is_finite() -> None:
    """r_c = 0 (no short range): 1/r_c^3 is infinite, and must not turn into NaN forces."""
    p = PhysicsParams(contact="kernel_cap", r_c=0.0)
    t = torch.tensor([[[0.05, 0.0], [0.06, 0.0]]], dtype=F64)
    h = torch.tensor([[[0.0, 0.0], [0.01, 0.0]]], dtype=F64)
    ft, fh = interaction_forces(t, h, p)
    assert torch.isfinite(ft).all() and torch.equal(fh, torch.zeros_like(fh))


@pytest.mark.parametrize("override, needle", [
    ("env.physics.contact=soft", r"env\.physics\.contact='soft' is out of range: allowed one of \['force_cap', 'kernel_cap'\]"),
    ("env.physics.kernel_cap=0", r"env\.physics\.kernel_cap=0\.0 is out of range: allowed > 0 \(1/m\^3"),
])
def test_contact_keys_are_checked(compose, override: str, needle: str) -> None:
    from shepherd.config import build_scenario

    cfg = compose("evaluate", [override])
    with pytest.raises(ConfigError, match=needle):
        build_scenario(cfg.level, cfg.env)


def test_contact_law_reaches_the_simulator(compose) -> None:
    from shepherd.config import build_scenario

    cfg = compose("evaluate", ["env.physics.contact=kernel_cap", "env.physics.kernel_cap=500"])
    physics = build_scenario(cfg.level, cfg.env).physics
    assert (physics.contact, physics.kernel_cap) == ("kernel_cap", 500.0)


def test_contact_law_result_holds_the_issue_bars() -> None:
    """What the contact-law experiment must show, read from the suite's committed result
    (``conf/suite/experiment/contact_kernel_cap.yaml``): under kernel_cap the default hierarchy succeeds in
    >= 99.5% of 1000 episodes, with t* and d_f medians below P2P's at p < 0.001."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "results" / "paper" / "contact_kernel_cap.json"
    result = json.loads(path.read_text())
    assert not result["uncommitted_changes"]  # the numbers come from committed code
    run = result["runs"]["seed_0"]
    mappo, p2p = run["controllers"]["mappo"], run["controllers"]["p2p"]
    assert mappo["episodes"] >= 1000 and mappo["metrics"]["success_rate"]["rate"] >= 0.995
    for key in ("settling_time", "path_length_final"):
        assert mappo["metrics"][key]["median"] < p2p["metrics"][key]["median"]
        assert run["mann_whitney_p"]["mappo_vs_p2p"][key] < 1e-3
