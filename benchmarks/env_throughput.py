"""Simulator throughput (env-steps/s) at N=2, M=5, dt=0.01: raw dynamics (eager and compiled),
``EnvBase.step``, and a straightforward per-environment NumPy loop measured in the same run.

    python benchmarks/env_throughput.py                 # B = 1, 1024, 16384
    python benchmarks/env_throughput.py --batch 1024 --seconds 2

Prints a markdown table (and writes it with ``--out``). Times are medians over repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from shepherd.envs import ShepherdEnv
from shepherd.physics import PhysicsParams, ScenarioParams
from shepherd.physics.dynamics import compiled_dynamics_step, dynamics_step


def numpy_step(h: np.ndarray, t: np.ndarray, v: np.ndarray, u: np.ndarray, rng: np.random.Generator,
               p: PhysicsParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One environment, one step, written the obvious way (the reference the batch is compared to)."""
    x = np.concatenate([t, h])
    m = len(t)
    diff = x[:, None] - x[None]
    r2 = np.maximum((diff**2).sum(-1), p.min_distance**2)
    inv_r2 = 1.0 / r2
    mag = np.minimum(p.alpha * inv_r2, p.force_cap) * (r2 <= p.r_c**2)
    mag[:m, m:] += np.minimum(p.beta * inv_r2[:m, m:], p.force_cap)
    f = (diff * (mag / np.sqrt(r2))[..., None]).sum(1)
    a = -p.zeta * v + f[:m]
    v_new = v + a * p.dt + p.sigma * np.sqrt(p.dt) * rng.standard_normal(v.shape)
    return h + (f[m:] + np.clip(u, -p.v_h, p.v_h)) * p.dt, t + v * p.dt, v_new


def _rate(fn, batch: int, seconds: float, repeats: int = 5) -> float:
    """Median env-steps/s of ``fn`` (one call = one step of ``batch`` envs)."""
    for _ in range(3):
        fn()
    rates = []
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / repeats:
            fn()
            n += 1
        rates.append(n * batch / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench(batch: int, seconds: float) -> dict[str, float]:
    p = PhysicsParams()
    g = torch.Generator().manual_seed(0)
    h = torch.randn(batch, 2, 2, generator=g) * 10
    t = torch.randn(batch, 5, 2, generator=g) * 10
    v = torch.zeros(batch, 5, 2)
    u = torch.randn(batch, 2, 2, generator=g) * 12
    out: dict[str, float] = {}

    def raw(fn):
        def call():
            noise = torch.randn(t.shape, generator=g)
            fn(h, t, v, u, noise, p)
        return call

    out["raw eager"] = _rate(raw(dynamics_step), batch, seconds)
    compiled = compiled_dynamics_step(dynamic=False)
    out["raw compiled"] = _rate(raw(compiled), batch, seconds)
    for compile_ in (False, True):
        env = ShepherdEnv(ScenarioParams(), batch, seed=0, compile_physics=compile_)
        td = env.reset()
        td.set(("herders", "action"), u.clone())
        out[f"EnvBase.step{' (compiled physics)' if compile_ else ''}"] = _rate(lambda: env.step(td), batch, seconds)

    # per-environment NumPy loop: a Python loop over the batch each step
    rng = np.random.default_rng(0)
    n_np = min(batch, 256)  # the rate per env-step does not depend on how many envs the loop covers
    hs, ts, vs, us = (a[:n_np].numpy().astype(np.float64) for a in (h, t, v, u))

    def numpy_loop():
        for i in range(n_np):
            hs[i], ts[i], vs[i] = numpy_step(hs[i], ts[i], vs[i], us[i], rng, p)

    out["numpy per-env loop"] = _rate(numpy_loop, n_np, seconds)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 1024, 16384])
    ap.add_argument("--seconds", type=float, default=3.0, help="timed seconds per measurement")
    ap.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown table here")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    rows = {b: bench(b, args.seconds) for b in args.batch}
    names = list(next(iter(rows.values())))
    lines = ["| B | " + " | ".join(names) + " | batched eager / numpy | compiled / numpy |",
             "|---|" + "---|" * (len(names) + 2)]
    for b, r in rows.items():
        cells = [f"{r[n] / 1e6:.3f}M" for n in names]
        np_rate = r["numpy per-env loop"]
        lines.append(f"| {b} | " + " | ".join(cells) + f" | {r['raw eager'] / np_rate:.0f}x | "
                     f"{r['raw compiled'] / np_rate:.0f}x |")
    table = "\n".join(lines)
    print(f"env-steps/s, N=2, M=5, dt=0.01, torch threads={torch.get_num_threads()}\n{table}")
    if args.out:
        args.out.write_text(table + "\n")


if __name__ == "__main__":
    main()
