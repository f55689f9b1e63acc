"""Run one experiment of the suite and write its JSON.

Every run is a subprocess of the program a user would type (``evaluate.py``, ``python -m
shepherd.robotarium``, ``benchmarks/headline.py``), so the suite measures exactly what the docs
tell a user to run. The JSON holds the experiment's config, the commit, the seeds and episodes,
the machine, every metric's median and mean with 95% intervals, the Mann-Whitney p of every pair
of controllers, and the verdicts against the paper. Each controller's episodes are kept beside it
(:func:`episodes_store`), so that a run after one controller changed evaluates that one alone.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from shepherd.config import ConfigError
from shepherd.policy_io import DRIVING_FORMAT, SELECTION_FORMAT, load_torch, resolve_policy, write_json, write_text
from shepherd.suite.spec import HIGHER_IS_BETTER, Experiment
from shepherd.suite.stats import describe, success_interval, verdict

REPO = Path(__file__).resolve().parents[2]
PAPER_EPISODES = 1000  # the paper's validation protocol: its success rates are of 1000 episodes
RATE_COLUMNS = {"success": "success_rate", "criterion": "criterion_rate", "tracked": "tracked_rate",
                "chi_reached_one": "chi_reached_one_rate"}


# ----------------------------------------------------------------------------- the user's controller
def controller_overrides(controller: str) -> tuple[str, list[str]]:
    """``(name, evaluate.py overrides)`` for ``controller=<name or policy .pt>``.

    A registered name is used as it is. A policy file (a ``train.py`` run's ``policy.pt``) is
    evaluated by the controller its format, kind and network call for: a driver by ``ppo`` or
    ``dqn`` (P2P's choices over it, at the selection levels); a MAPPO hierarchy, set-based or
    fixed-size (MLP), by ``mappo``, the shipped hierarchy's preset (whose sensing keys an MLP
    selector leaves to the level); a DQN one by ``dqn_ps``.
    """
    from shepherd.controllers import CONTROLLERS

    if controller in CONTROLLERS:
        return controller, []
    if not str(controller).endswith(".pt"):
        raise ConfigError(f"controller={controller!r} is unknown: allowed one of {sorted(CONTROLLERS)} "
                          "or the path of a policy .pt written by train.py")
    path = resolve_policy(controller, key="controller")
    blob = load_torch(path, key="controller")
    fmt, kind = (blob.get("format"), blob.get("kind")) if isinstance(blob, dict) else (None, None)
    network = ((blob.get("arch") or {}).get("network", "mlp")) if isinstance(blob, dict) else None
    names = {(DRIVING_FORMAT, "ppo", "mlp"): "ppo", (DRIVING_FORMAT, "dqn", "mlp"): "dqn",
             (SELECTION_FORMAT, "mappo", "mlp"): "mappo", (SELECTION_FORMAT, "mappo", "set"): "mappo",
             (SELECTION_FORMAT, "dqn", "mlp"): "dqn_ps"}
    if (fmt, kind, network) not in names:
        raise ConfigError(f"controller={controller!r} holds format={fmt!r}, kind={kind!r}, network={network!r}: "
                          f"allowed a {DRIVING_FORMAT} (ppo, dqn) or {SELECTION_FORMAT} (mappo, dqn; mappo also set) "
                          f"policy file")
    return names[(fmt, kind, network)], [f"controller.checkpoint={Path(path).resolve()}"]


# ----------------------------------------------------------------------------- provenance
def machine() -> dict[str, Any]:
    """The CPU (and GPU) this ran on, and the versions that matter to the numbers."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {"cpu": cpu, "cores": os.cpu_count(), "gpu": gpu, "python": platform.python_version(),
            "torch": torch.__version__}


def git_state() -> tuple[str, bool]:
    """``(commit, uncommitted changes to the code)`` of the checkout."""
    run = lambda *a: subprocess.run(["git", *a], cwd=REPO, capture_output=True, text=True)
    commit = run("rev-parse", "HEAD").stdout.strip() or "unknown"
    dirty = bool(run("status", "--porcelain", "--", "shepherd", "conf", "evaluate.py", "train.py").stdout.strip())
    return commit, dirty


# ----------------------------------------------------------------------------- the runs
def _call(argv: list[str], log: Path) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "WANDB_MODE": os.environ.get("WANDB_MODE", "disabled"), "MPLBACKEND": "Agg"}
    with open(log, "w") as f:
        proc = subprocess.run(argv, cwd=REPO, stdout=f, stderr=subprocess.STDOUT, env=env)
    if proc.returncode != 0:
        tail = log.read_text().strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"{shlex.join(argv)} exited {proc.returncode}: {tail[0]} (log: {log})")


def _evaluate_argv(exp: Experiment, tier: str, seed: int, run_dir: Path, extra: list[str],
                   workers: int | None, names: list[str]) -> list[str]:
    """evaluate.py's command line for the controllers ``names`` of ``exp`` (each one's episodes
    are the same whichever others run beside it: the seed alone draws them)."""
    episodes = exp.episodes[tier]
    # compare= takes the composed controller where the name is the same, so its checkpoint applies
    mine = extra if extra and names[0] == exp.controllers[0] else []
    pick = [f"compare=[{','.join(names)}]"] + ([f"controller={exp.controllers[0]}", *mine] if mine else [])
    argv = [sys.executable, "evaluate.py", *exp.overrides_for(tier), *pick, f"episodes={episodes}", f"seed={seed}",
            "video=false", "plots=false", "progress=false", f"hydra.run.dir={run_dir}"]
    return argv + ([f"workers={workers}"] if workers else [])


def _read_episodes(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _controller_result(rows: list[dict[str, str]], metrics: tuple[str, ...], seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {"episodes": len(rows), "metrics": {}}
    for column, name in RATE_COLUMNS.items():
        if rows and column in rows[0]:
            k = sum(r[column] in ("1", "True", "true") for r in rows)
            out["metrics"][name] = {"rate": k / len(rows), "successes": k, "ci95": list(success_interval(k, len(rows)))}
    for metric in metrics:
        if metric in RATE_COLUMNS.values() or not rows or metric not in rows[0]:
            continue
        values = np.array([float(r[metric]) for r in rows if r[metric] != ""], dtype=np.float64)
        out["metrics"][metric] = describe(values, seed)
    return out


def episodes_store(result: Path) -> Path:
    """Where an experiment's per-episode tables live beside its JSON:
    ``<results dir>/episodes/<experiment>/seed_<s>/<controller>.csv`` (evaluate.py's ``episodes.csv``)."""
    return result.parent / "episodes" / result.stem


def reusable(previous: dict[str, Any] | None, inputs: dict[str, Any], store: Path, seed: int,
             episodes: int) -> set[str]:
    """The controllers whose episodes at ``seed`` need not be evaluated again: ``previous`` (the
    experiment's last result, of the same config) measured each with the same inputs (preset
    values and policy files), and its table of ``episodes`` rows is in ``store``."""
    if not previous:
        return set()
    run = previous.get("runs", {}).get(f"seed_{seed}", {}).get("controllers", {})
    keep = set()
    for name, made_of in inputs.items():
        table = store / f"seed_{seed}" / f"{name}.csv"
        if name in run and previous.get("inputs", {}).get(name) == made_of and table.is_file():
            with open(table, newline="") as f:
                if sum(1 for _ in csv.DictReader(f)) == episodes:
                    keep.add(name)
    return keep


def _measured_at(previous: dict[str, Any], seed: int, name: str) -> dict[str, Any]:
    """The commit a reused controller's episodes were evaluated at (a result written before this
    record was kept holds one commit for all)."""
    entry = previous["runs"][f"seed_{seed}"]["controllers"][name]
    return entry.get("measured_at") or {"commit": previous.get("commit"),
                                         "uncommitted_changes": previous.get("uncommitted_changes")}


def run_evaluate(exp: Experiment, tier: str, work: Path, extra: list[str], workers: int | None,
                 progress, store: Path, inputs: dict[str, Any], previous: dict[str, Any] | None = None,
                 measured_at: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every seed of ``exp``: the controllers that :func:`reusable` does not keep from ``previous``
    are evaluated (one evaluate.py run) and their episodes written to ``store``; every metric and
    every pair's Mann-Whitney p is then computed from the stored tables, so a result is the same
    whichever of its controllers were evaluated this time."""
    from shepherd.experiment.report import read_episode_table
    from shepherd.experiment.statistics import mann_whitney

    runs = {}
    names = list(exp.controllers)
    for seed in exp.seeds:
        run_dir = work / f"seed_{seed}"
        start = time.perf_counter()
        keep = reusable(previous, inputs, store, seed, exp.episodes[tier])
        fresh = [n for n in names if n not in keep]
        if fresh:
            _call(_evaluate_argv(exp, tier, seed, run_dir, extra, workers, fresh), run_dir / "suite.log")
            for n in fresh:
                table = run_dir / ("" if len(fresh) == 1 else n) / "episodes.csv"
                write_text(store / f"seed_{seed}" / f"{n}.csv", table.read_text())
        tables = {n: store / f"seed_{seed}" / f"{n}.csv" for n in names}
        ctrl = {n: _controller_result(_read_episodes(tables[n]), exp.metrics, seed) for n in names}
        for n in names:
            ctrl[n]["measured_at"] = _measured_at(previous, seed, n) if n in keep else measured_at
        per_episode = {n: read_episode_table(tables[n]).per_episode for n in names}
        p = {f"{a}_vs_{b}": mann_whitney(per_episode[a], per_episode[b])
             for i, a in enumerate(names) for b in names[i + 1:]}
        runs[f"seed_{seed}"] = {"seed": seed, "controllers": ctrl, "mann_whitney_p": p,
                                "reused": [n for n in names if n in keep],
                                "wall_time_s": round(time.perf_counter() - start, 1)}
        again = f" ({', '.join(sorted(keep))} kept from the last result)" if keep else ""
        progress(f"seed {seed}: {runs[f'seed_{seed}']['wall_time_s']:.0f} s{again}")
    return runs


def run_robotarium(exp: Experiment, tier: str, work: Path, checkpoint: list[str], progress) -> dict[str, Any]:
    """Each of the experiment's controllers in the Robotarium simulator (``checkpoint``: the user's
    policy file for the first one, as ``controller=<policy.pt>`` gives it), on the same seeds."""
    runs = {}
    for seed in exp.seeds:
        start = time.perf_counter()
        results = {}
        for i, controller in enumerate(exp.controllers):
            out = work / f"seed_{seed}" / controller
            argv = [sys.executable, "-m", "shepherd.robotarium", "--seeds", str(exp.episodes[tier]), "--first-seed",
                    str(seed), "--controller", controller, "--out", str(out), "--figures", "none", "--no-progress",
                    *exp.args_for(tier)]
            if checkpoint and i == 0:
                argv += ["--checkpoint", checkpoint[0].split("=", 1)[1]]
            _call(argv, out / "suite.log")
            rows = []
            for path in sorted((out / "runs").glob("seed_*/metrics.json")):
                m = json.loads(path.read_text())
                rows.append({"success": "1" if m["success"] else "0",
                             "settling_time": "" if m["settling_time"] is None else str(m["settling_time"]),
                             "simultaneous_selection_fraction":
                                 str(m["simultaneous_selection_steps"] / max(m["steps"], 1))})
            results[controller] = _controller_result(rows, exp.metrics, seed)
            results[controller]["summary"] = json.loads((out / "summary.json").read_text())
        runs[f"seed_{seed}"] = {"seed": seed, "controllers": results,
                                "mann_whitney_p": {}, "wall_time_s": round(time.perf_counter() - start, 1)}
        progress(f"seeds {seed}..{seed + exp.episodes[tier] - 1}: {runs[f'seed_{seed}']['wall_time_s']:.0f} s")
    return runs


def run_headline(exp: Experiment, tier: str, work: Path, progress) -> dict[str, Any]:
    out = work / "headline.md"
    start = time.perf_counter()
    argv = [sys.executable, "benchmarks/headline.py", "--episodes", str(exp.episodes[tier]), "--out", str(out),
            *exp.args_for(tier)]
    _call(argv, work / "suite.log")
    data = json.loads(out.with_suffix(".json").read_text())
    wall = round(time.perf_counter() - start, 1)
    progress(f"{wall:.0f} s")
    return {"seed_0": {"seed": 0, "controllers": {"headline": data}, "mann_whitney_p": {}, "wall_time_s": wall}}


# ----------------------------------------------------------------------------- verdicts
def _paper_verdicts(exp: Experiment, runs: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for run in runs.values():
        for name, values in exp.paper.items():
            got = run["controllers"].get(name, {}).get("metrics", {})
            for metric, paper in values.items():
                stat, _, which = metric.partition(":")  # "gathering_time:mean" compares the mean
                entry = got.get(stat)
                if entry is None:
                    ci, ours = None, None
                elif "rate" in entry:  # the paper's rate is one of PAPER_EPISODES episodes: do the intervals meet?
                    ours, low, high = entry["rate"], *entry["ci95"]
                    paper_low, paper_high = success_interval(round(paper * PAPER_EPISODES), PAPER_EPISODES)
                    v = "reproduced" if low <= paper_high and paper_low <= high else ("better" if low > paper_high
                                                                                       else "worse")
                    out.append({"seed": run["seed"], "controller": name, "metric": metric, "paper": paper,
                                "paper_ci95": [paper_low, paper_high], "ours": ours, "ci95": [low, high],
                                "verdict": v})
                    continue
                else:
                    which = which or "median"
                    ci, ours = entry[f"{which}_ci95"], entry[which]
                out.append({"seed": run["seed"], "controller": name, "metric": metric, "paper": paper,
                            "ours": ours, "ci95": ci, "verdict": verdict(ci, paper, stat in HIGHER_IS_BETTER, ours)})
    return out


def _claim_verdicts(exp: Experiment, runs: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    ours = exp.controllers[0]
    for run in runs.values():
        for c in exp.claims:
            mine = run["controllers"].get(ours, {}).get("metrics", {}).get(c.metric, {})
            theirs = run["controllers"].get(c.than, {}).get("metrics", {}).get(c.metric, {})
            p = run["mann_whitney_p"].get(f"{ours}_vs_{c.than}", {}).get(c.metric)
            a, b = mine.get("median"), theirs.get("median")
            holds = (a is not None and b is not None and p is not None and p < c.alpha
                     and (a < b if c.better == "lower" else a > b))
            out.append({"seed": run["seed"], "claim": f"{ours} {c.metric} {c.better} than {c.than} at p < {c.alpha:g}",
                        "ours": a, "baseline": b, "p": p, "verdict": "reproduced" if holds else "not reproduced"})
    return out


def refresh_verdicts(data: dict[str, Any], exp: Experiment) -> dict[str, Any]:
    """``data`` (an experiment's JSON) with its verdicts and status recomputed from its runs under
    the current rules and ``exp``'s paper values and claims (the measurements are not touched)."""
    if data.get("status") == "failed":
        return data
    paper, claims = _paper_verdicts(exp, data["runs"]), _claim_verdicts(exp, data["runs"])
    return {**data, "paper_verdicts": paper, "claim_verdicts": claims, "status": status(paper, claims)}


def status(paper: list[dict[str, Any]], claims: list[dict[str, Any]]) -> str:
    """The experiment's one-word status: ``differs`` if any verdict failed, else ``better`` if any
    value beat the paper's, else ``reproduced``; ``no paper value`` where the paper gives none."""
    verdicts = [v["verdict"] for v in paper + claims]
    if not verdicts:
        return "no paper value"
    if any(v in ("worse", "not reproduced", "no data") for v in verdicts):
        return "differs"
    return "better" if "better" in verdicts else "reproduced"


def previous_result(result: Path, exp: Experiment, tier: str, controller: str | None) -> dict[str, Any] | None:
    """``result``'s JSON if it is a measurement of this very config (whatever its controllers'
    inputs: :func:`reusable` checks those one controller at a time), else None."""
    try:
        data = json.loads(result.read_text())
    except (OSError, ValueError):
        return None
    same = data.get("config") == json.loads(json.dumps(config_key(exp, tier, controller)))
    return data if same and data.get("status") != "failed" else None


def run_experiment(exp: Experiment, tier: str, work: Path, result: Path, *, controller: str | None = None,
                   workers: int | None = None, command: str = "", progress=print, reuse: bool = True) -> dict[str, Any]:
    """Run ``exp`` at ``tier`` (its evaluations under ``work``) and write its JSON to ``result``.
    ``reuse``: a controller whose inputs are those of ``result``'s last measurement keeps its
    stored episodes (:func:`reusable`); False evaluates every one again."""
    extra: list[str] = []
    inputs = controller_inputs(exp, controller)
    previous = previous_result(result, exp, tier, controller) if reuse else None
    if controller is not None:
        name, extra = controller_overrides(controller)
        exp = exp.with_controller(name)
    start = time.perf_counter()
    if exp.kind == "evaluate":
        commit, dirty = git_state()
        runs = run_evaluate(exp, tier, work, extra, workers, progress, episodes_store(result), inputs, previous,
                            {"commit": commit, "uncommitted_changes": dirty})
    elif exp.kind == "robotarium":
        runs = run_robotarium(exp, tier, work, extra, progress)
    else:
        runs = run_headline(exp, tier, work, progress)
    paper, claims = _paper_verdicts(exp, runs), _claim_verdicts(exp, runs)
    commit, dirty = git_state()
    data = {"experiment": exp.name, "title": exp.title, "tier": tier, "command": command,
            "commit": commit, "uncommitted_changes": dirty, "machine": machine(),
            "config": config_key(exp, tier, controller), "inputs": inputs,
            "paper_ref": exp.paper_ref,
            "runs": runs, "paper_verdicts": paper, "claim_verdicts": claims, "status": status(paper, claims),
            "wall_time_s": round(time.perf_counter() - start, 1)}
    write_json(result, data)
    return data


def write_failure(exp: Experiment, tier: str, result: Path, controller: str | None, error: str, command: str) -> None:
    """A record of a run that failed (the report names it; the next run tries again)."""
    commit, dirty = git_state()
    write_json(result, {"experiment": exp.name, "title": exp.title, "tier": tier, "command": command,
                        "commit": commit, "uncommitted_changes": dirty, "machine": machine(),
                        "config": config_key(exp, tier, controller), "status": "failed", "error": error,
                        "runs": {}, "paper_verdicts": [], "claim_verdicts": [], "wall_time_s": 0.0})


def config_key(exp: Experiment, tier: str, controller: str | None) -> dict[str, Any]:
    """What makes two results of an experiment the same measurement (a finished one is not rerun)."""
    return {"kind": exp.kind, "controllers": list(exp.controllers), "controller": controller,
            "overrides": list(exp.overrides_for(tier)), "args": exp.args_for(tier), "seeds": list(exp.seeds),
            "episodes": exp.episodes[tier],
            "metrics": list(exp.metrics), "options": exp.options,
            "paper": exp.paper, "claims": [c.__dict__ for c in exp.claims]}


def controller_inputs(exp: Experiment, controller: str | None) -> dict[str, Any]:
    """What the experiment's controllers are made of: each one's preset values
    (``conf/controller/<name>.yaml``) and the SHA-256 of every policy file it loads (a shipped one,
    or the user's ``controller=<policy.pt>``). A changed default or policy file makes a result stale."""
    from shepherd.controllers import preset
    from shepherd.experiment.run_info import json_safe
    from shepherd.policy_io import shipped_policy_path
    from shepherd.suite.zoo import loaded_policies

    digest = lambda path: hashlib.sha256(Path(path).read_bytes()).hexdigest()  # noqa: E731
    extra = []
    if controller is not None:
        name, extra = controller_overrides(controller)
        exp = exp.with_controller(name)
    out: dict[str, Any] = {}
    for i, name in enumerate(exp.controllers):
        mine = extra[0].split("=", 1)[1] if i == 0 and extra else None  # the user's file replaces the preset's own
        paths = {p: Path(p) if p == mine else shipped_policy_path(p) for p in loaded_policies(name, own=mine)}
        out[name] = {"preset": preset(name), "policies": {p: digest(path) for p, path in paths.items() if path.is_file()}}
    return json.loads(json.dumps(json_safe(out)))  # as written: inf (a valid preset value) as a string


def finished(result: Path, exp: Experiment, tier: str, controller: str | None) -> bool:
    """Whether ``result`` holds this very measurement already: the same experiment config, and
    controllers made of the same presets and policy files (its ``inputs``; a result written
    without that record is judged on its config alone)."""
    data = previous_result(result, exp, tier, controller)
    return data is not None and data.get("inputs", None) in (None, controller_inputs(exp, controller))
