"""One experiment of the suite, as its config file ``conf/suite/experiment/<name>.yaml`` gives it.

An experiment is a list of ``evaluate.py`` overrides, the controllers it compares (the first is
"ours", the second the baseline of the Mann-Whitney p), its seeds, the episodes of each tier, the
metrics it reports, and the paper's published values and orderings where the paper gives them.
``kind`` names the program that runs it: ``evaluate`` (``evaluate.py``), ``robotarium``
(``python -m shepherd.robotarium``) or ``headline`` (``benchmarks/headline.py``).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError

KINDS = ("evaluate", "robotarium", "headline")
TIERS = ("quick", "paper")
# metrics where a larger value is the better one (the rest: times, lengths, distances, jumps)
HIGHER_IS_BETTER = {"success_rate", "criterion_rate", "tracked_rate", "chi_reached_one_rate", "chi_after_first_minute",
                    "chi_after_gathering", "inside_fraction_after_gathering", "centroid_within_fraction",
                    "cooperation_gathering", "cooperation_final"}


@dataclass(frozen=True)
class Claim:
    """The paper's ordering: ``metric`` of ours is ``better`` (lower or higher) than ``than``'s at p < ``alpha``."""

    metric: str
    than: str
    better: str = "lower"
    alpha: float = 1e-3


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    kind: str
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    episodes: dict[str, int]
    metrics: tuple[str, ...]
    overrides: tuple[str, ...] = ()
    paper: dict[str, dict[str, float]] = field(default_factory=dict)
    claims: tuple[Claim, ...] = ()
    paper_ref: str = ""
    requires: dict[str, str] | None = None  # {"module": import name, "install": the pip command}
    replaceable: bool = True  # `controller=` replaces the first controller (and compares it with P2P)
    options: dict[str, Any] = field(default_factory=dict)  # kind-specific arguments (robotarium, headline)
    tier_overrides: dict[str, tuple[str, ...]] = field(default_factory=dict)  # per tier: how, never what, is run
    order: int = 100  # the experiment's place in the report (then by name)

    def overrides_for(self, tier: str) -> tuple[str, ...]:
        """The overrides of a run at ``tier``: the experiment's, then the tier's (e.g. env.compile=true)."""
        return (*self.overrides, *self.tier_overrides.get(tier, ()))

    def args_for(self, tier: str) -> list[str]:
        """The extra command-line arguments of a robotarium or headline run at ``tier``."""
        args = self.options.get("args", [])
        return [str(a) for a in (args.get(tier, []) if isinstance(args, dict) else args)]

    def missing_requirement(self) -> str | None:
        """The install command when the optional module this experiment needs is not importable."""
        if self.requires and importlib.util.find_spec(self.requires["module"]) is None:
            return self.requires["install"]
        return None

    def with_controller(self, controller: str | None, baseline: str = "p2p") -> Experiment:
        """This experiment scoring ``controller`` (a name) against ``baseline`` instead of its own pair."""
        if controller is None or not self.replaceable:
            return self
        others = [baseline] if self.kind == "evaluate" and controller != baseline else []
        claims = tuple(Claim(c.metric, baseline, c.better, c.alpha) for c in self.claims)
        return dataclasses.replace(self, controllers=(controller, *others), paper={}, claims=claims if others else ())


def _key(name: str, key: str) -> str:
    return f"experiment={name}: {key}"


def parse(name: str, node: DictConfig | dict) -> Experiment:
    """The :class:`Experiment` of ``conf/suite/experiment/<name>.yaml``; a missing or bad key is a
    :class:`ConfigError` naming it."""
    raw = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else dict(node)
    for key in ("title", "kind", "controllers", "seeds", "episodes", "metrics"):
        if key not in raw:
            raise ConfigError(f"{_key(name, key)} is missing: allowed see conf/suite/experiment/README.md")
    if raw["kind"] not in KINDS:
        raise ConfigError(f"{_key(name, 'kind')}={raw['kind']!r} is out of range: allowed one of {list(KINDS)}")
    episodes = dict(raw["episodes"])
    if set(episodes) != set(TIERS) or not all(isinstance(v, int) and v >= 1 for v in episodes.values()):
        raise ConfigError(f"{_key(name, 'episodes')}={episodes} is out of range: allowed an integer >= 1 for each "
                          f"tier {list(TIERS)}")
    bad_tiers = set(raw.get("tier_overrides") or {}) - set(TIERS)
    if bad_tiers:
        raise ConfigError(f"{_key(name, 'tier_overrides')} has {sorted(bad_tiers)}: allowed keys {list(TIERS)}")
    if not raw["controllers"]:
        raise ConfigError(f"{_key(name, 'controllers')}=[] is out of range: allowed a list of >= 1 controller names")
    claims = []
    for c in raw.get("claims") or []:
        if c.get("better", "lower") not in ("lower", "higher") or c.get("than") not in raw["controllers"]:
            raise ConfigError(f"{_key(name, 'claims')}={c} is out of range: allowed better lower|higher, than one of "
                              f"{list(raw['controllers'])}")
        claims.append(Claim(str(c["metric"]), str(c["than"]), str(c.get("better", "lower")),
                            float(c.get("alpha", 1e-3))))
    return Experiment(name=name, title=str(raw["title"]), kind=str(raw["kind"]),
                      controllers=tuple(str(c) for c in raw["controllers"]),
                      seeds=tuple(int(s) for s in raw["seeds"]), episodes=episodes,
                      metrics=tuple(str(m) for m in raw["metrics"]),
                      overrides=tuple(str(o) for o in raw.get("overrides") or ()),
                      paper={str(k): dict(v) for k, v in (raw.get("paper") or {}).items()},
                      claims=tuple(claims), paper_ref=str(raw.get("paper_ref", "")),
                      requires=raw.get("requires"), replaceable=bool(raw.get("replaceable", True)),
                      options=dict(raw.get("options") or {}),
                      order=int(raw.get("order", 100)),
                      tier_overrides={str(t): tuple(str(o) for o in v)
                                      for t, v in (raw.get("tier_overrides") or {}).items()})
