"""Per-environment physics (``env=robust``) against the scalar constants, compiled, in one run.

    python benchmarks/per_env_physics.py                       # B = 16384, 8 s per measurement
    python benchmarks/per_env_physics.py --batch 1024 16384 --seconds 4

Measures raw ``dynamics_step`` (plus the noise draw) in env-steps/s, eager and compiled, with
the scalar ``PhysicsParams`` (``env=None``, the nominal path every other config runs) and with
per-environment ``sigma, zeta, beta [B]`` tensors. Medians of 5 repeats; compare the ratios.
"""

from __future__ import annotations

import argparse

import torch

from shepherd.physics import PhysicsParams, Perturbation, draw_physics
from shepherd.physics.dynamics import compiled_dynamics_step, dynamics_step

from env_throughput import _rate  # noqa: E402  (same timing helper, same directory)


def bench(batch: int, seconds: float) -> dict[str, float]:
    p = PhysicsParams()
    g = torch.Generator().manual_seed(0)
    h, t = torch.randn(batch, 2, 2, generator=g) * 10, torch.randn(batch, 5, 2, generator=g) * 10
    v, u = torch.zeros(batch, 5, 2), torch.randn(batch, 2, 2, generator=g) * 12
    env, _ = draw_physics(p, Perturbation(scale=0.2), batch, g)
    out = {}
    for label, fn in (("eager", dynamics_step), ("compiled", compiled_dynamics_step(dynamic=False))):
        for kind, extra in (("scalars", None), ("per-env", env)):
            def call(fn=fn, extra=extra):
                fn(h, t, v, u, torch.randn(t.shape, generator=g), p, extra)
            out[f"{label}, {kind}"] = _rate(call, batch, seconds)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, nargs="+", default=[16384])
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args()
    rows = {b: bench(b, args.seconds) for b in args.batch}
    names = list(next(iter(rows.values())))
    print(f"env-steps/s, N=2, M=5, dt=0.01, torch threads={torch.get_num_threads()}")
    print("| B | " + " | ".join(names) + " | compiled per-env / scalars |")
    print("|---|" + "---|" * (len(names) + 1))
    for b, r in rows.items():
        print(f"| {b} | " + " | ".join(f"{r[n] / 1e6:.2f}M" for n in names)
              + f" | {r['compiled, per-env'] / r['compiled, scalars']:.2f} |")


if __name__ == "__main__":
    main()
