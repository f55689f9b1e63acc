"""Soak test of the batched simulator: many env-steps of random and adversarial actions through
``ShepherdSim``, counting every non-finite value that ever appears in the state.

    python benchmarks/soak.py                          # 1e7 env-steps, B = 4096, compiled physics
    python benchmarks/soak.py --steps 2e5 --physics eager
    python benchmarks/soak.py --physics both --out outputs/soak/both.json

The batch is cut into contiguous slices, one per scenario (random and adversarial actions and
start states, listed in ``SCENARIOS``), and run under two sets of constants: ``nominal`` (the
paper's validation physics, ``PhysicsParams()``: alpha = 40, force cap 1000) and ``perturbed``
(per-environment sigma, zeta, beta drawn at every reset, scale 0.2 as in ``env=robust``, plus one
slice at the extremes of that distribution). ``--steps`` is the total over both sets. Every
environment is reset when it terminates or is truncated, with its own scenario's start state.

After every step the whole state is checked (herder and target positions, target velocities, the
clipped control, goal centre, chi and the per-environment constants): the count of non-finite
values must be 0; the exit status is 1 otherwise. Also recorded per scenario: the largest target
speed (m/s), herder speed (displacement / dt, m/s) and |position| (m), against the closed-form
bounds (``speed_bound``; docs/benchmarks.md, "Soak test", derives them).

Contract on actions: ``ShepherdSim.step`` clips each component to [-v_h, v_h], which maps any
finite value and +-inf to +-v_h, so those are tested; NaN is a caller bug and propagates (the
``nan_action`` scenario, run only by the test and ``--inject-nan``, checks that it is seen).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import platform
import time
from dataclasses import dataclass
from datetime import date
from pathlib import Path

import torch
from torch import Tensor

from shepherd.experiment.run_info import json_safe  # non-finite floats as "inf"/"nan" strings
from shepherd.physics import EnvPhysics, Perturbation, ScenarioParams, ShepherdSim, draw_physics, uniform_disk

PERTURBATION = Perturbation(scale=0.2)  # the paper's robustness analysis (conf/env/robust.yaml)
PHYSICS_SETS = {"nominal": ScenarioParams(), "perturbed": ScenarioParams(perturbation=PERTURBATION)}
NOISE_SDS = 8.0  # the speed bound adds this many standard deviations of the stationary noise
HUGE = (1e6, 1e30, torch.finfo(torch.float32).max)  # finite out-of-range action components (m/s)


@dataclass(frozen=True)
class Scenario:
    """One slice of the batch: how its episodes start and what its herders request.

    start: ``disk`` (area-uniform in rho_0), ``coincident`` (every agent at one random point),
    ``pairs`` (herder j on target j, the other targets in coincident pairs), ``spaced_1e-9``
    (agents 1e-9 m apart in a row at the origin, exactly representable there in float32),
    ``log_pairs`` (pairs at distances log-uniform in [1e-9, r_c] m, centres within 1 m of the
    origin), ``targets_at_goal`` (every target at the goal centre), ``tiny`` (disk of 1e-6 m),
    ``zero`` (every agent at the origin, radius 0).
    action: ``uniform`` (each component in [-v_h, v_h]), ``huge`` (+-1e6, +-1e30, +-float32 max),
    ``inf`` (+-inf), ``chase_target`` (v_h * unit(T_k - H_j), k drawn per herder at reset),
    ``chase_herder`` (v_h * unit(H_{j+1} - H_j)), ``nan`` (caller bug, for the test).
    """

    name: str
    start: str
    action: str
    reset_prob: float = 0.0  # chance per step of a reset mid-episode (partial resets with masks)
    constants: str = "drawn"  # perturbed set only, else: "extreme" (zeta at its floor, sigma and beta at
    # +5 sd), "unstable" (zeta = UNSTABLE_ZETA_DT / dt, as a draw at scale 20 can give)

    @property
    def perturbed_only(self) -> bool:
        return self.constants != "drawn"


SCENARIOS = (
    Scenario("random_uniform", "disk", "uniform"),
    Scenario("random_huge", "disk", "huge"),
    Scenario("random_inf", "disk", "inf"),
    Scenario("chase_target", "disk", "chase_target"),
    Scenario("chase_herder", "disk", "chase_herder"),
    Scenario("coincident_all", "coincident", "chase_target"),
    Scenario("coincident_pairs", "pairs", "chase_target"),
    Scenario("spaced_1e-9", "spaced_1e-9", "chase_target"),
    Scenario("log_pairs", "log_pairs", "chase_target"),
    Scenario("targets_at_goal", "targets_at_goal", "chase_target"),
    Scenario("radius_1e-6", "tiny", "uniform"),
    Scenario("radius_0", "zero", "uniform"),
    Scenario("partial_resets", "disk", "uniform", reset_prob=0.01),
    Scenario("extreme_constants", "coincident", "chase_target", constants="extreme"),
)
NAN_ACTION = Scenario("nan_action", "disk", "nan")
# The explicit Euler limit (docs/benchmarks.md, "Soak test"): at zeta * dt >= 2 the explicit Euler
# damping v <- (1 - zeta dt) v diverges and the velocities overflow to inf, then NaN, within
# ~100-300 steps. Without a ceiling on zeta (draw_physics floors the drawn constants), a large
# env.perturbation.scale reaches it, which this soak detects; perturbation draws are capped at
# zeta = 1 / dt (shepherd/physics/perturbation.py), so only constants set by hand reach it;
# --known-failures shows the explicit Euler limit itself.
UNSTABLE_ZETA_DT = 2.3  # zeta * dt of the unstable slice (zeta = 230 1/s at dt = 0.01)
UNSTABLE_ZETA = Scenario("unstable_zeta", "disk", "uniform", constants="unstable")
KNOWN_FAILURES = (UNSTABLE_ZETA,)


def fixed_constants(kind: str, scenario: ScenarioParams, k: int, device: torch.device) -> EnvPhysics:
    """``extreme``: the corner of the perturbed distribution that is hardest on the bounds, the
    smallest damping the floor allows, noise and repulsion 5 standard deviations above nominal.
    ``unstable``: nominal sigma and beta, zeta = UNSTABLE_ZETA_DT / dt (the known failure)."""
    p, q = scenario.physics, scenario.perturbation
    full = lambda v: torch.full((k,), float(v), device=device)
    if kind == "unstable":
        return EnvPhysics(sigma=full(p.sigma), zeta=full(UNSTABLE_ZETA_DT / p.dt), beta=full(p.beta))
    if kind != "extreme":
        raise ValueError(f"unknown constants {kind!r}")
    return EnvPhysics(sigma=full(p.sigma * (1 + 5 * q.scale)), zeta=full(p.zeta * q.floor),
                      beta=full(p.beta * (1 + 5 * q.scale)))


def speed_bound(scenario: ScenarioParams, zeta: Tensor, sigma: Tensor) -> Tensor:
    """Closed-form bound on the target speed (m/s) per environment: ``dt * F_max / (1 - |1 - zeta dt|)``
    (``F_max / zeta`` for zeta dt <= 1) plus ``NOISE_SDS`` stationary standard deviations of one
    component of the noise's response, ``sigma / sqrt(zeta (2 - zeta dt))``; inf (no bound) where
    zeta dt >= 2, where the Euler step diverges.

    ``F_max = cap * (N + (N + M - 1))``: each of the N herders contributes a capped long-range
    term and a capped short-range one, each of the M - 1 other targets a capped short-range one.
    """
    p, n, m = scenario.physics, scenario.n_herders, scenario.n_targets
    f_max = p.force_cap * (n + (n + m - 1 if p.alpha > 0 else 0))
    zdt = zeta * p.dt
    contraction = 1.0 - (1.0 - zdt).abs()
    stable = contraction > 0
    noise_sd = sigma / torch.sqrt((zeta * (2.0 - zdt)).clamp_min(1e-30))
    return torch.where(stable, p.dt * f_max / contraction.clamp_min(1e-30) + NOISE_SDS * noise_sd, math.inf)


def herder_speed_bound(scenario: ScenarioParams) -> float:
    """``v_h * sqrt(2) + cap * (N + M - 1)`` (m/s): the clipped control plus every capped
    short-range push from the other agents."""
    p, n, m = scenario.physics, scenario.n_herders, scenario.n_targets
    return p.v_h * math.sqrt(2.0) + (p.force_cap * (n + m - 1) if p.alpha > 0 else 0.0)


class _Slices:
    """The scenarios' contiguous slices of a batch, their start states and their actions."""

    def __init__(self, sim: ShepherdSim, scenarios: list[Scenario]):
        self.sim, self.scenarios = sim, scenarios
        b, k = sim.batch_size, len(scenarios)
        if b < k:
            raise ValueError(f"batch {b} is smaller than the number of scenarios {k}")
        edges = [round(i * b / k) for i in range(k + 1)]
        self.ranges = list(itertools.pairwise(edges))
        self.reset_prob = torch.zeros(b)
        for s, (lo, hi) in zip(scenarios, self.ranges):
            self.reset_prob[lo:hi] = s.reset_prob
        self.partial = bool((self.reset_prob > 0).any())
        self.chosen = torch.zeros(b, sim.scenario.n_herders, dtype=torch.long)  # target each herder chases
        self.huge = torch.tensor(HUGE)

    def _rand(self, *shape: int) -> Tensor:
        return torch.rand(shape, generator=self.sim.generator)

    def start(self, s: Scenario, k: int) -> tuple[Tensor, Tensor]:
        sc, g = self.sim.scenario, self.sim.generator
        n, m = sc.n_herders, sc.n_targets
        if s.start == "disk":
            pts = uniform_disk((k, n + m), sc.start_radius, generator=g)
        elif s.start == "coincident":
            pts = uniform_disk((k, 1), sc.start_radius, generator=g).expand(k, n + m, 2)
        elif s.start == "pairs":
            pts = uniform_disk((k, n + m), sc.start_radius, generator=g)
            pts[:, n:2 * n] = pts[:, :n]  # herder j on target j
            rest = torch.arange(2 * n, n + m - 1, 2)
            pts[:, rest + 1] = pts[:, rest]  # the other targets in pairs (the last one alone if odd)
        elif s.start == "spaced_1e-9":
            direction = uniform_disk((k, 1), 1.0, generator=g)
            direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-12)
            pts = direction * (1e-9 * torch.arange(n + m, dtype=torch.float32)).reshape(1, -1, 1)
        elif s.start == "log_pairs":
            pairs = (n + m + 1) // 2
            centres = uniform_disk((k, pairs), 1.0, generator=g)
            half = 0.5 * torch.exp(math.log(1e-9) + math.log(sc.physics.r_c / 1e-9) * self._rand(k, pairs))
            angle = 2 * math.pi * self._rand(k, pairs)
            off = torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1) * half.unsqueeze(-1)
            pair_order = torch.stack([centres + off, centres - off], dim=2).reshape(k, 2 * pairs, 2)[:, :n + m]
            # pair herder j with target j, then the remaining targets with each other
            order = [a for j in range(min(n, m)) for a in (j, n + j)] + list(range(n + min(n, m), n + m))
            pts = torch.empty(k, n + m, 2)
            pts[:, order] = pair_order
        elif s.start == "targets_at_goal":
            pts = uniform_disk((k, n + m), sc.start_radius, generator=g)
            pts[:, n:] = self.sim.goal(torch.zeros(k)).unsqueeze(1)
        elif s.start == "tiny":
            pts = uniform_disk((k, n + m), 1e-6, generator=g)
        elif s.start == "zero":
            pts = torch.zeros(k, n + m, 2)
        else:
            raise ValueError(f"unknown start {s.start!r}")
        pts = pts.contiguous()
        return pts[:, :n], pts[:, n:]

    def reset(self, mask: Tensor | None = None) -> None:
        """Reset the envs in ``mask`` (all if None), each with its own scenario's start state."""
        sim = self.sim
        mask = torch.ones(sim.batch_size, dtype=torch.bool) if mask is None else mask
        herders, targets, kinds = [], [], []
        for s, (lo, hi) in zip(self.scenarios, self.ranges):
            k = int(mask[lo:hi].sum())
            if k:
                h, t = self.start(s, k)
                herders.append(h)
                targets.append(t)
                kinds.append((s.constants, k))
                self.chosen[lo:hi][mask[lo:hi]] = torch.randint(
                    sim.scenario.n_targets, (k, sim.scenario.n_herders), generator=sim.generator)
        if not herders:
            return
        physics = None
        if sim.scenario.perturbation.active:
            k = int(mask.sum())
            physics, _ = draw_physics(sim.physics, sim.scenario.perturbation, k, sim.generator)
            for kind in {c for c, _ in kinds} - {"drawn"}:
                rows = torch.cat([torch.full((n,), c == kind) for c, n in kinds])
                fixed = fixed_constants(kind, sim.scenario, k, sim.device)
                physics = EnvPhysics(*(torch.where(rows, f, v) for f, v in zip(fixed, physics)))
        sim.reset(mask, torch.cat(herders), torch.cat(targets), physics)

    @staticmethod
    def _towards(frm: Tensor, to: Tensor, v_h: float) -> Tensor:
        d = to - frm
        norm = d.norm(dim=-1, keepdim=True)
        return torch.where(norm > 0, v_h * d / norm, torch.zeros_like(d))

    def actions(self) -> Tensor:
        sim = self.sim
        v_h = sim.physics.v_h
        u = torch.empty_like(sim.herders)
        for s, (lo, hi) in zip(self.scenarios, self.ranges):
            h = sim.herders[lo:hi]
            shape = h.shape
            if s.action == "uniform":
                u[lo:hi] = (2.0 * self._rand(*shape) - 1.0) * v_h
            elif s.action in ("huge", "inf"):
                sign = torch.where(self._rand(*shape) < 0.5, -1.0, 1.0)
                if s.action == "inf":
                    u[lo:hi] = sign * math.inf
                else:
                    u[lo:hi] = sign * self.huge[torch.randint(len(HUGE), shape, generator=sim.generator)]
            elif s.action == "chase_target":
                idx = self.chosen[lo:hi].unsqueeze(-1).expand(*shape)
                u[lo:hi] = self._towards(h, sim.targets[lo:hi].gather(1, idx), v_h)
            elif s.action == "chase_herder":
                u[lo:hi] = self._towards(h, h.roll(-1, dims=1), v_h)
            elif s.action == "nan":
                u[lo:hi] = math.nan
            else:
                raise ValueError(f"unknown action {s.action!r}")
        return u


def _nonfinite_per_env(sim: ShepherdSim) -> Tensor:
    """Count of non-finite values in every state tensor of each environment, ``[B]``."""
    b = sim.batch_size
    parts = [sim.herders, sim.targets, sim.velocities, sim.last_u, sim.center, sim.chi_now]
    if sim.env_physics is not None:
        parts.extend(sim.env_physics)
    return sum((~torch.isfinite(x)).reshape(b, -1).sum(dim=1) for x in parts)


def soak_physics(name: str, iterations: int, batch: int, scenarios: list[Scenario], compile_physics: bool,
                 seed: int) -> dict:
    """``iterations`` steps of ``batch`` envs under the constants ``PHYSICS_SETS[name]``."""
    sc = PHYSICS_SETS[name]
    active = [s for s in scenarios if not s.perturbed_only or sc.perturbation.active]
    sim = ShepherdSim(sc, batch, seed=seed, compile_physics=compile_physics)
    slices = _Slices(sim, active)
    slices.reset()
    b, dt = batch, sc.physics.dt
    zeros = lambda dtype=torch.float32: torch.zeros(b, dtype=dtype)
    nonfinite, max_speed, max_hspeed, max_pos = zeros(torch.long), zeros(), zeros(), zeros()
    max_ratio, max_steps, resets = zeros(), zeros(torch.long), zeros(torch.long)
    min_zeta, max_zeta = torch.full((b,), sc.physics.zeta), torch.full((b,), sc.physics.zeta)
    if sim.env_physics is not None:
        min_zeta, max_zeta = sim.env_physics.zeta.clone(), sim.env_physics.zeta.clone()
    first_bad: dict | None = None
    nonfinite += _nonfinite_per_env(sim)
    hbound = herder_speed_bound(sc)
    t0 = time.perf_counter()
    t_first = None
    with torch.no_grad():
        for it in range(iterations):
            u = slices.actions()
            h_old = sim.herders
            sim.step(u)
            # --- every state after the step, before any reset overwrites it
            bad = _nonfinite_per_env(sim)
            nonfinite += bad
            if first_bad is None and bool(bad.any()):
                env = int(bad.nonzero()[0])
                first_bad = {"iteration": it, "env": env,
                             "scenario": next(s.name for s, (lo, hi) in zip(active, slices.ranges) if lo <= env < hi)}
            speed = sim.velocities.norm(dim=-1).amax(dim=-1)
            max_speed = torch.fmax(max_speed, speed)
            max_hspeed = torch.fmax(max_hspeed, (sim.herders - h_old).norm(dim=-1).amax(dim=-1) / dt)
            max_pos = torch.fmax(max_pos, torch.cat([sim.herders, sim.targets], dim=1).norm(dim=-1).amax(dim=-1))
            if sim.env_physics is None:
                bound = speed_bound(sc, torch.tensor(sc.physics.zeta), torch.tensor(sc.physics.sigma))
            else:
                bound = speed_bound(sc, sim.env_physics.zeta, sim.env_physics.sigma)
                min_zeta = torch.minimum(min_zeta, sim.env_physics.zeta)
                max_zeta = torch.maximum(max_zeta, sim.env_physics.zeta)
            max_ratio = torch.fmax(max_ratio, torch.where(torch.isinf(bound), math.inf, speed / bound))
            max_steps = torch.maximum(max_steps, sim.step_count)
            done = sim.terminated | sim.truncated
            if slices.partial:
                done |= torch.rand(b, generator=sim.generator) < slices.reset_prob
            if bool(done.any()):
                resets += done.long()
                slices.reset(done)
            if t_first is None:
                t_first = time.perf_counter() - t0  # compilation happens in the first step
    wall = time.perf_counter() - t0
    rows = {}
    for s, (lo, hi) in zip(active, slices.ranges):
        sl = slice(lo, hi)
        rows[s.name] = {
            "envs": hi - lo, "env_steps": (hi - lo) * iterations, "nonfinite": int(nonfinite[sl].sum()),
            "max_speed": float(max_speed[sl].max()), "max_speed_over_bound": float(max_ratio[sl].max()),
            "max_herder_speed": float(max_hspeed[sl].max()), "max_abs_position": float(max_pos[sl].max()),
            "longest_episode_s": float(max_steps[sl].max()) * dt, "resets": int(resets[sl].sum()),
            "zeta_range": [float(min_zeta[sl].min()), float(max_zeta[sl].max())],
        }
    nominal_bound = float(speed_bound(sc, torch.tensor(sc.physics.zeta), torch.tensor(sc.physics.sigma)))
    timed = iterations - 1 if iterations > 1 else iterations
    return {
        "physics": name, "compiled": compile_physics, "batch": b, "iterations": iterations,
        "env_steps": b * iterations, "nonfinite": int(nonfinite.sum()), "first_nonfinite": first_bad,
        "max_speed": float(max_speed.max()), "max_speed_over_bound": float(max_ratio.max()),
        "max_herder_speed": float(max_hspeed.max()), "max_abs_position": float(max_pos.max()),
        "speed_bound_nominal_zeta": nominal_bound, "herder_speed_bound": hbound,
        "wall_s": wall, "first_step_s": t_first,
        "env_steps_per_s": b * timed / max(wall - (t_first if iterations > 1 else 0.0), 1e-9),
        "scenarios": rows,
    }


def soak(steps: float = 1e7, batch: int = 4096, physics: tuple[str, ...] = ("nominal", "perturbed"),
         compile_physics: bool | tuple[bool, ...] = True, seed: int = 0,
         scenarios: tuple[Scenario, ...] | list[Scenario] = SCENARIOS) -> dict:
    """The soak test's core: ``steps`` env-steps in all, split evenly over the physics sets and
    compile modes. Returns the runs and the totals (``nonfinite`` must be 0)."""
    modes = (compile_physics,) if isinstance(compile_physics, bool) else tuple(compile_physics)
    runs = [(name, mode) for mode in modes for name in physics]
    iterations = max(1, math.ceil(float(steps) / (batch * len(runs))))
    results = [soak_physics(name, iterations, batch, list(scenarios), mode, seed + i)
               for i, (name, mode) in enumerate(runs)]
    total_steps = sum(r["env_steps"] for r in results)
    return {
        "steps_requested": int(steps), "env_steps": total_steps, "batch": batch, "seed": seed,
        "nonfinite": sum(r["nonfinite"] for r in results),
        "max_speed": max(r["max_speed"] for r in results),
        "max_speed_over_bound": max(r["max_speed_over_bound"] for r in results),
        "max_herder_speed": max(r["max_herder_speed"] for r in results),
        "max_abs_position": max(r["max_abs_position"] for r in results),
        "wall_s": sum(r["wall_s"] for r in results),
        "env_steps_per_s": total_steps / sum(r["env_steps"] / r["env_steps_per_s"] for r in results),
        "runs": results,
    }


def table(result: dict) -> str:
    lines = [("| physics | scenario | env-steps | non-finite | max speed (m/s) | speed / bound | max herder speed "
              "(m/s) | max abs position (m) | longest episode (s) | resets |"),
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["runs"]:
        label = f"{r['physics']}{' compiled' if r['compiled'] else ' eager'}"
        for name, s in r["scenarios"].items():
            lines.append(f"| {label} | {name} | {s['env_steps']:,} | {s['nonfinite']} | {s['max_speed']:.1f} | "
                         f"{s['max_speed_over_bound']:.4f} | {s['max_herder_speed']:.0f} | "
                         f"{s['max_abs_position']:.1f} | {s['longest_episode_s']:.2f} | {s['resets']} |")
        lines.append(f"| {label} | **all** | {r['env_steps']:,} | {r['nonfinite']} | {r['max_speed']:.1f} | "
                     f"{r['max_speed_over_bound']:.4f} | {r['max_herder_speed']:.0f} | {r['max_abs_position']:.1f} "
                     f"| | |")
    lines.append(f"| **total** | | {result['env_steps']:,} | {result['nonfinite']} | {result['max_speed']:.1f} | "
                 f"{result['max_speed_over_bound']:.4f} | {result['max_herder_speed']:.0f} | "
                 f"{result['max_abs_position']:.1f} | | |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=float, default=1e7, help="env-steps in all (default 1e7)")
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--physics", choices=("compiled", "eager", "both"), default="compiled",
                    help="compile_physics=True, False, or one run of each (the steps are split)")
    ap.add_argument("--sets", nargs="+", choices=tuple(PHYSICS_SETS), default=list(PHYSICS_SETS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    ap.add_argument("--inject-nan", action="store_true", help="add the nan_action scenario (must exit 1)")
    ap.add_argument("--known-failures", action="store_true",
                    help="add the scenarios of KNOWN_FAILURES (unstable_zeta; exits 1 until the physics is fixed)")
    ap.add_argument("--out", type=Path, default=Path("outputs/soak/soak.json"))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    modes = {"compiled": (True,), "eager": (False,), "both": (False, True)}[args.physics]
    scenarios = SCENARIOS + ((NAN_ACTION,) if args.inject_nan else ()) + (KNOWN_FAILURES if args.known_failures else ())
    t0 = time.perf_counter()
    result = soak(args.steps, args.batch, tuple(args.sets), modes, args.seed, scenarios)
    result.update(command_wall_s=time.perf_counter() - t0, torch=torch.__version__, threads=torch.get_num_threads(),
                  machine=f"{platform.node()} ({platform.processor() or platform.machine()})",
                  date=date.today().isoformat())
    print(table(result))
    for r in result["runs"]:
        print(f"{r['physics']} ({'compiled' if r['compiled'] else 'eager'}): {r['env_steps_per_s'] / 1e6:.2f}M "
              f"env-steps/s after a first step of {r['first_step_s']:.1f} s; {r['wall_s']:.1f} s; speed bound at "
              f"nominal zeta {r['speed_bound_nominal_zeta']:.0f} m/s, herder speed bound "
              f"{r['herder_speed_bound']:.0f} m/s")
    verdict = "PASS: no non-finite value" if result["nonfinite"] == 0 else \
        f"FAIL: {result['nonfinite']} non-finite values"
    print(f"{result['env_steps']:,} env-steps, {result['env_steps_per_s'] / 1e6:.2f}M env-steps/s overall, "
          f"{result['command_wall_s']:.0f} s; {verdict}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(json_safe(result), indent=2) + "\n")
    return 0 if result["nonfinite"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
