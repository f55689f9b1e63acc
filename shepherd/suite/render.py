"""The suite's report and the generated blocks of the docs, from the experiments' JSON (and, by the
same command, docs/reference.md from the config schemas: :mod:`shepherd.suite.reference`).

``python reproduce.py render`` rewrites every block between ``<!-- suite:NAME:begin -->`` and
``<!-- suite:NAME:end -->`` in README.md and docs/ from ``results/paper/*.json`` (and the zoo of
docs/controllers.md from the presets and the shipped policies' JSON); a test renders them again and
fails when the docs differ, so no number in a generated block is typed by hand.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from shepherd.policy_io import write_json, write_text
from shepherd.suite.spec import Experiment

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "results" / "paper"
MARKER = "<!-- suite:"


def docs_with_blocks() -> list[Path]:
    """README.md and every page under docs/ that holds a generated block."""
    pages = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
    return [p for p in pages if MARKER in p.read_text()]
BLOCK = re.compile(r"(<!-- suite:(?P<name>[\w-]+):begin[^>]*-->\n)(?P<body>.*?)(<!-- suite:(?P=name):end -->)", re.DOTALL)

LABELS = {"success_rate": "success", "criterion_rate": "paper's criterion", "tracked_rate": "tracked",
          "chi_reached_one_rate": "chi reaches 1", "settling_time": "t* (s)", "gathering_time": "t_g (s)",
          "path_length_final": "d_f (m)", "path_length_gathering": "d_g (m)", "cooperation_final": "Psi_f",
          "cooperation_gathering": "Psi_g", "chi_after_first_minute": "mean chi after 60 s",
          "centroid_distance_mean": "centroid to c(t) (m)", "chi_after_gathering": "chi after t_g",
          "jumps": "jumps per episode (mean)", "flings_target_contact": "flings, target contact (mean)",
          "flings_no_target_contact": "flings, other (mean)"}
# counts of rare events, whose median is 0 almost always: their tables give the mean instead
MEAN_METRICS = {"jumps", "flings_target_contact", "flings_no_target_contact"}


def _stat(metric: str) -> str:
    """The statistic a table shows for ``metric``."""
    return "mean" if metric in MEAN_METRICS else "median"


def load_results(directory: Path = RESULTS) -> dict[str, dict[str, Any]]:
    """Every experiment JSON in ``directory``, by experiment name."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))}


def _num(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _ci(ci: list[float] | None, digits: int = 2, scale: float = 1.0) -> str:
    return "" if not ci else f" [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def format_metric(entry: dict[str, Any] | None, stat: str = "median") -> str:
    """``rate%`` or ``median [95% interval]`` of one metric's JSON entry."""
    if not entry:
        return "–"
    if "rate" in entry:
        return f"{100 * entry['rate']:.1f}%{_ci(entry['ci95'], 1, 100)}"
    if entry.get(stat) is None:
        return "–"
    digits = 1 if abs(entry[stat]) >= 100 else 2
    return f"{entry[stat]:.{digits}f}{_ci(entry.get(f'{stat}_ci95'), digits)}"


def _p(p: float | None) -> str:
    return "–" if p is None else f"{p:.1e}"


STALE = "(stale)"
STALE_NOTE = (f"{STALE}: measured with other preset values or policy files than the controller has now; "
              "`python reproduce.py tier=paper{experiment}` measures it again.")


def stale_controllers(results: dict[str, dict[str, Any]], specs: dict[str, Experiment]) -> dict[str, set[str]]:
    """``{experiment: controllers}`` whose recorded ``inputs`` (preset values, policy digests) are
    not what the controller is made of now: a shipped policy or a preset changed after the
    measurement. A result without that record is not judged."""
    from shepherd.suite.runner import controller_inputs

    out: dict[str, set[str]] = {}
    for name, data in results.items():
        recorded = data.get("inputs")
        if not recorded or name not in specs or data.get("status") == "failed":
            continue
        now = controller_inputs(specs[name], None)
        changed = {c for c, made_of in recorded.items() if now.get(c) != made_of}
        if changed:
            out[name] = changed
    return out


def _named(name: str, stale: set[str]) -> str:
    return f"{name} {STALE}" if name in stale else name


def experiment_table(data: dict[str, Any], stale: set[str] = frozenset()) -> str:
    """One experiment's full table: each seed and controller, each metric's median with its 95%
    interval (success rates with Clopper-Pearson), the Mann-Whitney p against the first controller;
    a controller in ``stale`` is marked, with a note under the table."""
    runs = list(data["runs"].values())
    first = next(iter(runs[0]["controllers"].values())) if runs else {}
    if "metrics" not in first:
        return _throughput_table(data)
    metrics = [m for m in first["metrics"]]
    head = ["seed", "controller", *[LABELS.get(m, m) for m in metrics]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run in runs:
        names = list(run["controllers"])
        for name in names:
            cells = []
            for m in metrics:
                cell = format_metric(run["controllers"][name]["metrics"].get(m), _stat(m))
                p = run["mann_whitney_p"].get(f"{names[0]}_vs_{name}", {}).get(m)
                cells.append(cell + (f" (p {_p(p)})" if p is not None and "rate" not in
                                     run["controllers"][name]["metrics"].get(m, {}) else ""))
            lines.append(f"| {run['seed']} | {_named(name, stale)} | " + " | ".join(cells) + " |")
    if stale:
        lines += ["", STALE_NOTE.format(experiment=f" experiment={data['experiment']}")]
    return "\n".join(lines)


def _throughput_table(data: dict[str, Any]) -> str:
    """The throughput headline: each figure, and its share of the compiled physics of the same run."""
    lines = ["| figure | rate | share of compiled physics |", "|---|---|---|"]
    for run in data["runs"].values():
        for values in run["controllers"].values():
            rows = values.get("rows", [])
            reference = rows[0][1] if rows else None
            for label, rate, unit in rows:
                if unit == "ratio":  # the hierarchy's rollout time over P2P's, measured in the same run
                    lines.append(f"| {label} | {rate:.2f} | |")
                    continue
                share = f"{rate / reference:.3f}" if reference and unit == "env-steps/s" else ""
                lines.append(f"| {label} | {rate:,.0f} {unit} | {share} |")
            parts = values.get("parts_1000")
            if parts:
                lines += ["", "| one evaluator step at B=1000 | ms |", "|---|---|"]
                lines += [f"| {k} | {v:.2f} |" for k, v in parts.items()]
    return "\n".join(lines)


def verdict_table(data: dict[str, Any]) -> str:
    rows = [f"| {v['seed']} | {v['controller']} {LABELS.get(v['metric'].split(':')[0], v['metric'])} | "
            f"{_paper_value(v['metric'], v['paper'])} | {_ours(v)} | {v['verdict']} |" for v in data["paper_verdicts"]]
    rows += [f"| {v['seed']} | {v['claim']} | better | {_num(v['ours'])} vs {_num(v['baseline'])} (p {_p(v['p'])}) "
             f"| {v['verdict']} |" for v in data["claim_verdicts"]]
    if not rows:
        return ""
    return "\n".join(["| seed | against the paper | paper | ours | verdict |", "|---|---|---|---|---|", *rows])


def _paper_value(metric: str, value: float) -> str:
    return f"{100 * value:.1f}%" if metric.endswith("_rate") else f"{value:g}"


def _ours(v: dict[str, Any]) -> str:
    if v["ours"] is None:
        return "–"
    if v["metric"].endswith("_rate"):
        return f"{100 * v['ours']:.1f}%{_ci(v['ci95'], 1, 100)}"
    return f"{v['ours']:.2f}{_ci(v['ci95'])}"


def _headline(data: dict[str, Any]) -> str:
    """The summary table's cell for one experiment: ours and the baseline on the first two metrics."""
    run = next(iter(data["runs"].values()))
    names = list(run["controllers"])
    if "metrics" not in run["controllers"][names[0]]:
        return "see its table"
    parts = []
    wanted = list(data["config"].get("metrics", []))  # the experiment's own metrics come first
    for name in names[:2]:
        m = run["controllers"][name]["metrics"]
        rates = [k for k in wanted if k.endswith("_rate") and k in m] or [k for k in m if k.endswith("_rate")]
        values = [k for k in wanted if not k.endswith("_rate") and k in m] or [k for k in m if not k.endswith("_rate")]
        keys = rates[:1] + values[:1]
        parts.append(f"{name}: " + ", ".join(f"{LABELS.get(k, k)} {format_metric(m[k], _stat(k))}" for k in keys))
    return "; ".join(parts)


def summary_table(results: dict[str, dict[str, Any]], specs: dict[str, Experiment], controller: str | None = None,
                  stale: dict[str, set[str]] | None = None) -> str:
    """One row per experiment: what it is, ours and the baseline at the first seed, the status
    (and the controllers ``stale`` names for it)."""
    stale = stale or {}
    lines = ["| experiment | result (first seed; median [95% interval]) | against the paper | tier, episodes |",
             "|---|---|---|---|"]
    for name, spec in specs.items():
        data = results.get(name)
        if data is None:
            missing = spec.missing_requirement()
            state = (f"skipped: needs `{missing}`" if missing else
                     "skipped: it measures the project's own presets" if controller and not spec.replaceable else
                     "not run")
            lines.append(f"| {spec.title} | {state} | | |")
            continue
        if data["status"] == "failed":
            lines.append(f"| {data['title']} | failed: {data['error'][-200:]} | | {data['tier']} |")
            continue
        status = data["status"] + (f"; stale: {', '.join(sorted(stale[name]))}" if name in stale else "")
        lines.append(f"| {data['title']} | {_headline(data)} | {status} | "
                     f"{data['tier']}, {data['config']['episodes']} x {len(data['config']['seeds'])} seed(s) |")
    return "\n".join(lines)


DEFAULT, HEURISTIC_FREE, BASELINE = "mappo", "mappo_scratch", "p2p"


def heuristic_free_table(results: dict[str, dict[str, Any]], specs: dict[str, Experiment],
                         stale: dict[str, set[str]] | None = None) -> str:
    """The heuristic-free hierarchy against the default on every experiment that runs both: per seed,
    the experiment's first rate, its first other metric and its final path length (where it lists
    one) for the default, the heuristic-free one and P2P, the heuristic-free one's value over the
    default's, and its Mann-Whitney p against P2P. An experiment with a stale controller
    (:func:`stale_controllers`) is marked."""
    stale = stale or {}
    lines = ["| experiment | seed | metric | default (`mappo`) | heuristic-free (`mappo_scratch`) | P2P "
             "| heuristic-free / default | p, heuristic-free vs P2P |", "|---|---|---|---|---|---|---|---|"]
    for name in specs:
        data = results.get(name)
        if not data or data["status"] == "failed":
            continue
        for run in data["runs"].values():
            ctrl = run["controllers"]
            if DEFAULT not in ctrl or HEURISTIC_FREE not in ctrl:
                continue
            # as the summary's cells: the experiment's own metrics first, then whatever the result holds
            have = ctrl[DEFAULT]["metrics"]
            wanted = [k for k in data["config"].get("metrics", []) if k in have]
            rates = [k for k in wanted if k.endswith("_rate")] or [k for k in have if k.endswith("_rate")]
            values = [k for k in wanted if not k.endswith("_rate")] or [k for k in have if not k.endswith("_rate")]
            p = (run["mann_whitney_p"].get(f"{HEURISTIC_FREE}_vs_{BASELINE}")
                 or run["mann_whitney_p"].get(f"{BASELINE}_vs_{HEURISTIC_FREE}") or {})
            # and the final path length, the other figure the paper tests the hierarchy on
            extra = ["path_length_final"] if "path_length_final" in values[1:] else []
            for metric in rates[:1] + values[:1] + extra:
                stat = "rate" if metric.endswith("_rate") else _stat(metric)
                ours, theirs = (ctrl[c]["metrics"].get(metric) or {} for c in (HEURISTIC_FREE, DEFAULT))
                ratio = (f"{ours[stat] / theirs[stat]:.2f}" if ours.get(stat) is not None and theirs.get(stat)
                         else "–")
                cells = [format_metric(ctrl[c]["metrics"].get(metric), _stat(metric)) if c in ctrl else "–"
                         for c in (DEFAULT, HEURISTIC_FREE, BASELINE)]
                title = data["title"] + (f" {STALE}: {', '.join(sorted(stale[name]))}" if name in stale else "")
                lines.append(f"| {title} | {run['seed']} | {LABELS.get(metric, metric)} | "
                             f"{' | '.join(cells)} | {ratio} | {'' if stat == 'rate' else _p(p.get(metric))} |")
    if any(name in stale for name in specs if name in results):
        lines += ["", STALE_NOTE.format(experiment="")]
    return "\n".join(lines)


def report(results: dict[str, dict[str, Any]], specs: dict[str, Experiment], tier: str,
           controller: str | None = None) -> str:
    """The whole report: the summary, then each experiment's tables and provenance."""
    machines = sorted({d["machine"]["cpu"] for d in results.values()})
    out = [f"# Benchmark suite report: tier={tier}", ""]
    if controller is not None:
        out += [f"`controller={controller}` in each experiment's first place, against P2P on the same episodes "
                "(the paper's orderings are checked against P2P; the project's own presets are skipped).", ""]
    if tier == "quick":
        out += ["This is the quick tier: fewer episodes than the paper's protocol, the same experiments. "
                "Its intervals are wide; `python reproduce.py tier=paper` runs the paper's protocol.", ""]
    # a user's controller= results are judged by their own run; the project's by today's presets and files
    stale = stale_controllers(results, specs) if controller is None else {}
    out += [summary_table(results, specs, controller, stale), "", f"Machine: {', '.join(machines) or '–'}.", ""]
    for name in specs:
        data = results.get(name)
        if data is None or data["status"] == "failed":
            continue
        out += [f"## {data['title']}", "", f"`{data['command']}` (commit {data['commit'][:10]}"
                f"{', uncommitted changes' if data['uncommitted_changes'] else ''}; {data['wall_time_s']:.0f} s)", "",
                experiment_table(data, stale.get(name, set())), ""]
        verdicts = verdict_table(data)
        if verdicts:
            out += [verdicts, ""]
    return "\n".join(out)


def render_blocks(text: str, blocks: dict[str, str]) -> str:
    """``text`` with every generated block whose name is in ``blocks`` replaced by its content."""
    def sub(m: re.Match) -> str:
        name = m.group("name")
        return m.group(0) if name not in blocks else f"{m.group(1)}{blocks[name]}\n{m.group(4)}"
    return BLOCK.sub(sub, text)


def doc_blocks(results: dict[str, dict[str, Any]], specs: dict[str, Experiment]) -> dict[str, str]:
    """Every generated block of the docs: ``summary``, ``heuristic_free`` (:func:`heuristic_free_table`),
    one ``<experiment>`` block each, and the zoo
    (``controllers``, ``policies``: :mod:`shepherd.suite.zoo`)."""
    from shepherd.suite.zoo import controller_table, policy_table

    stale = stale_controllers(results, specs)
    blocks = {"summary": summary_table(results, specs, stale=stale), "controllers": controller_table(),
              "policies": policy_table(), "heuristic_free": heuristic_free_table(results, specs, stale)}
    for name, data in results.items():
        if data["status"] == "failed":
            continue
        body = [f"`{data['command']}`", "", experiment_table(data, stale.get(name, set()))]
        verdicts = verdict_table(data)
        if verdicts:
            body += ["", verdicts]
        blocks[name] = "\n".join(body)
    return blocks


def main(argv: list[str] | None = None) -> int:
    from shepherd.experiment.hydra_setup import OneLineParser
    from shepherd.suite.job import load_specs

    ap = OneLineParser(prog="python reproduce.py render",
                                 description="Rewrite the generated blocks of README.md and docs/ from results/paper")
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--check", action="store_true", help="exit 1 if a doc differs from its rendering; write nothing")
    ap.add_argument("--refresh-verdicts", action="store_true",
                    help="first recompute each JSON's verdicts from its runs under the current rules")
    args = ap.parse_args(argv)
    if args.refresh_verdicts:
        from shepherd.suite.runner import refresh_verdicts

        specs = load_specs()
        for name, data in load_results(args.results).items():
            if name in specs and data.get("tier") == "paper":
                # a paper-tier run of the project's own controllers: the spec's paper values apply
                write_json(args.results / f"{name}.json", refresh_verdicts(data, specs[name]))
    results, specs = load_results(args.results), load_specs()
    blocks = doc_blocks(results, specs)
    stale = []
    page = args.results / "report.md"  # the whole tier's report, beside its JSON
    text = report(results, specs, "paper") + "\n"
    if not page.is_file() or page.read_text() != text:
        stale.append(page)
        if not args.check:
            write_text(page, text)
    for doc in docs_with_blocks():
        text = doc.read_text()
        new = render_blocks(text, blocks)
        if new != text:
            stale.append(doc)
            if not args.check:
                doc.write_text(new)
    for doc in stale:
        print(f"{'differs' if args.check else 'rendered'}: {doc.relative_to(REPO) if doc.is_relative_to(REPO) else doc}")
    from shepherd.suite.reference import main as reference  # docs/reference.md: every config key

    reference_stale = reference(["--check"] if args.check else [])
    return 1 if (args.check and (stale or reference_stale)) else 0
