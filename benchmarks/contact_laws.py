"""The contact-law experiment: the default hierarchy and P2P under each bound on the 1/r^2 terms.

Runs ``evaluate.py "compare=[mappo,p2p]" diagnostics=true`` once per setting of
:data:`SETTINGS` (the contact laws of ``env.physics.contact`` and the paper's equations with no
bound), on the same seeded episodes, and writes ``results/contact_laws.json``: per setting and
controller the success rate with its 95% Clopper-Pearson interval, the medians of t* and d_f with
95% bootstrap intervals, the Mann-Whitney p of the hierarchy against P2P, and the jumps per
episode. Then :data:`PAPER_CHECKS`: the paper's published success rates and gathering times
(robustness, cohesive targets) under each law. ``--render`` rewrites the table between the markers in docs/model.md from that JSON (a
test checks that the two agree).

    python benchmarks/contact_laws.py                    # 1000 episodes, seed 11: about 15 minutes on 2 cores
    python benchmarks/contact_laws.py --render           # docs/model.md from results/contact_laws.json
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shepherd.suite.stats import bootstrap_interval, success_interval

REPO = Path(__file__).resolve().parents[1]
RESULT = REPO / "results" / "contact_laws.json"
DOC = REPO / "docs" / "model.md"
BEGIN, END = "<!-- contact_laws:begin (python benchmarks/contact_laws.py --render) -->", "<!-- contact_laws:end -->"

# name -> (what it is, evaluate.py overrides)
SETTINGS: dict[str, tuple[str, list[str]]] = {
    "force_cap": ("`contact=force_cap` (the default): each force's magnitude capped at 1000 m/s^2", []),
    "kernel_cap": ("`contact=kernel_cap`: the authors' simulator's law", ["env.physics.contact=kernel_cap"]),
    "no_cap": ("no bound: `env.physics.force_cap=inf`", ["env.physics.force_cap=inf"]),
}
CONTROLLERS = ("mappo", "p2p")
METRICS = {"settling_time": "t*", "path_length_final": "d_f"}
LAWS = ("force_cap", "kernel_cap")

# The paper's published numbers that a contact law could move, checked under each law:
# name -> (what it is, evaluate.py overrides, controllers, {controller: {"success": rate, "t_g_mean": s}})
PAPER_CHECKS: dict[str, tuple[str, list[str], tuple[str, ...], dict[str, dict[str, float]]]] = {
    "robust": ("`env=robust` (sigma, zeta, beta drawn per episode, ±20%)", ["env=robust"], ("mappo", "p2p"),
               {"mappo": {"success": 0.998}, "p2p": {"success": 0.987}}),
    "cohesive": ("`env.targets.model=cohesive` (Vaughan et al.'s flock term)", ["env.targets.model=cohesive"],
                 ("mappo", "pierson_schwager"),
                 {"mappo": {"success": 0.998, "t_g_mean": 11.85}, "pierson_schwager": {"success": 0.968,
                                                                                     "t_g_mean": 28.01}}),
}


def _episodes(run: Path, name: str) -> list[dict]:
    with open(run / name / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def _summarise(run: Path, name: str, seed: int) -> dict:
    rows = _episodes(run, name)
    ok = [r for r in rows if r["success"] in ("1", "True", "true")]
    summary = json.loads((run / "comparison.json").read_text())["summaries"][name]
    out = {"episodes": len(rows), "success_rate": len(ok) / len(rows),
           "success_ci95": list(success_interval(len(ok), len(rows))),
           "jumps_per_episode": summary["jumps"]["per_episode_mean"]}
    for key in METRICS:
        values = np.array([float(r[key]) for r in rows if r[key] != ""])  # as evaluate.py: where defined
        out[key] = {"median": float(np.median(values)) if len(values) else math.nan,
                    "median_ci95": list(bootstrap_interval(values, np.median, seed))}
    return out


def _evaluate(controllers: tuple[str, ...], overrides: list[str], episodes: int, seed: int, run_dir: Path) -> dict:
    """One ``evaluate.py`` run; returns its comparison.json."""
    argv = [sys.executable, "evaluate.py", f"compare=[{','.join(controllers)}]", f"episodes={episodes}",
            f"seed={seed}", "diagnostics=true", "video=false", "plots=false", "progress=false",
            f"hydra.run.dir={run_dir}", *overrides]
    subprocess.run(argv, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return json.loads((run_dir / "comparison.json").read_text())


def _verdict(ci: list[float], paper: float) -> str:
    """Where the paper's success rate lies against our 95% interval."""
    return "within" if ci[0] <= paper <= ci[1] else ("better" if ci[0] > paper else "below")


def run(episodes: int, seed: int, out: Path) -> dict:
    git = lambda *a: subprocess.run(["git", *a], cwd=REPO, capture_output=True, text=True)
    commit = git("rev-parse", "HEAD").stdout.strip()
    dirty = bool(git("status", "--porcelain", "--", "shepherd", "conf", "evaluate.py").stdout.strip())
    result = {"command": f"python benchmarks/contact_laws.py --episodes {episodes} --seed {seed}",
              "commit": commit, "uncommitted_changes": dirty, "seed": seed, "episodes": episodes,
              "machine": {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()},
              "settings": {}}
    total = len(SETTINGS) + len(PAPER_CHECKS) * len(LAWS)
    step = 0
    for name, (label, overrides) in SETTINGS.items():
        start, step = time.perf_counter(), step + 1
        comparison = _evaluate(CONTROLLERS, overrides, episodes, seed, out / name)
        p = comparison["mann_whitney_p"][f"{CONTROLLERS[0]}_vs_{CONTROLLERS[1]}"]
        result["settings"][name] = {
            "label": label, "overrides": overrides,
            "controllers": {c: _summarise(out / name, c, seed) for c in CONTROLLERS},
            "mann_whitney_p": {k: p[k] for k in METRICS}}
        print(f"[{step}/{total}] {name}: {time.perf_counter() - start:.0f} s", flush=True)
    result["paper_checks"] = {}
    for name, (label, overrides, controllers, paper) in PAPER_CHECKS.items():
        rows = {}
        for law in LAWS:
            start, step = time.perf_counter(), step + 1
            run_dir = out / f"{name}_{law}"
            comparison = _evaluate(controllers, [*overrides, f"env.physics.contact={law}"], episodes, seed, run_dir)
            rows[law] = {}
            for c in controllers:
                ours = _summarise(run_dir, c, seed)
                ours["t_g_mean"] = comparison["summaries"][c]["gathering_time"]["mean"]
                ours["paper"] = paper[c]
                ours["verdict"] = _verdict(ours["success_ci95"], paper[c]["success"])
                rows[law][c] = ours
            print(f"[{step}/{total}] {name}, contact={law}: {time.perf_counter() - start:.0f} s", flush=True)
        result["paper_checks"][name] = {"label": label, "overrides": overrides, "laws": rows}
    return result


def _fmt_ci(lo: float, hi: float, digits: int) -> str:
    return f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def render_table(result: dict) -> str:
    """The Markdown table of ``result`` (the JSON this script writes)."""
    lines = [f"`{result['command']}` ({result['episodes']} episodes, seed {result['seed']}; medians over "
             "the episodes where each is defined, 95% intervals: Clopper-Pearson for success, bootstrap for medians; "
             "p: two-sided Mann-Whitney U, hierarchy against P2P)", "",
             "| contact law | controller | success | t* median (s) | d_f median (m) | jumps per episode | p (t*, d_f) |",
             "|---|---|---|---|---|---|---|"]
    for s in result["settings"].values():
        for j, (name, c) in enumerate(s["controllers"].items()):
            t, d = c["settling_time"], c["path_length_final"]
            p = f"{s['mann_whitney_p']['settling_time']:.1e}, {s['mann_whitney_p']['path_length_final']:.1e}"
            lines.append(
                f"| {s['label'] if j == 0 else ''} | {name} | {100 * c['success_rate']:.1f}% "
                f"{_fmt_ci(*(100 * x for x in c['success_ci95']), 1)} | {t['median']:.2f} {_fmt_ci(*t['median_ci95'], 2)} "
                f"| {d['median']:.1f} {_fmt_ci(*d['median_ci95'], 1)} | {c['jumps_per_episode']:.2f} | {p if j == 0 else ''} |")
    checks = result.get("paper_checks", {})
    if checks:
        lines += ["", "Against the paper's published numbers, under each law (same episodes; the verdict says where "
                  "the paper's success rate lies against our 95% interval; t_g: mean over gathered episodes):", "",
                  "| experiment | contact law | controller | success | paper | verdict | mean t_g (s) | paper |",
                  "|---|---|---|---|---|---|---|---|"]
        for check in checks.values():
            for i, (law, row) in enumerate(check["laws"].items()):
                for j, (name, c) in enumerate(row.items()):
                    paper_tg = c["paper"].get("t_g_mean")
                    lines.append(
                        f"| {check['label'] if i == j == 0 else ''} | {f'`{law}`' if j == 0 else ''} | {name} "
                        f"| {100 * c['success_rate']:.1f}% {_fmt_ci(*(100 * x for x in c['success_ci95']), 1)} "
                        f"| {100 * c['paper']['success']:.1f}% | {c['verdict']} | {c['t_g_mean']:.2f} "
                        f"| {'' if paper_tg is None else f'{paper_tg:.2f}'} |")
    return "\n".join(lines)


def render_doc(doc_text: str, result: dict) -> str:
    """``doc_text`` with the block between :data:`BEGIN` and :data:`END` replaced by the table."""
    head, rest = doc_text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{render_table(result)}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", type=Path, default=REPO / "outputs" / "contact_laws")
    ap.add_argument("--json", type=Path, default=RESULT)
    ap.add_argument("--render", action="store_true", help="only rewrite docs/model.md's table from --json")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes={args.episodes} is out of range: allowed an integer >= 1")
    if not args.render:
        result = run(args.episodes, args.seed, args.out)
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")
    if not args.json.exists():
        ap.error(f"--json={args.json} does not exist: run the experiment first (without --render)")
    result = json.loads(args.json.read_text())
    DOC.write_text(render_doc(DOC.read_text(), result))
    print(render_table(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
