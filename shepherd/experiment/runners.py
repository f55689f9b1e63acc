"""What one training iteration is, for each kind of learner: a ``Collector`` batch and an
``update`` (:class:`CollectorRunner`), or one differentiable window (:class:`GradientRunner`).
Both yield :class:`Iteration` records, so the trainer's loop is the same for every algorithm."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterator

from tensordict import TensorDictBase
from torchrl.collectors import Collector

from shepherd.algorithms import CollectorLearner, GradientLearner
from shepherd.experiment.builders import EPISODE_RETURN


@dataclass
class Iteration:
    frames: int
    episodes: dict[str, float] = field(default_factory=dict)  # returns and outcomes of episodes that ended
    stats: dict[str, float] = field(default_factory=dict)  # the learner's scalars
    collect_s: float = 0.0
    update_s: float = 0.0


def episode_stats(batch: TensorDictBase, containment_time: float) -> dict[str, float]:
    """Returns (``RewardSum``'s running return at each done step, summed over herders) and
    outcomes of the training episodes that ended in ``batch [B, T]``."""
    done = batch.get(("next", "done")).squeeze(-1)
    if not bool(done.any()):
        return {}
    returns = batch.get(("next", *EPISODE_RETURN)).sum(dim=(-2, -1))[done]
    terminated = batch.get(("next", "terminated")).squeeze(-1)
    settle = batch.get(("next", "time")).squeeze(-1)[done & terminated] - containment_time
    out = {"episode_return": float(returns.mean()), "train_success": float(terminated[done].float().mean()),
           "episodes_ended": int(returns.numel())}
    if settle.numel():
        out["train_settling_time"] = float(settle.mean())
    return out


class CollectorRunner:
    """TorchRL's ``Collector`` over the env feeds the learner's ``update``.

    With ``extra_envs`` (``algo.train_sizes``: the same task at other herd sizes) there is one
    collector per env and iteration ``k`` (counted from ``first_iteration``, which a resumed run
    sets to the iterations it has done) takes its batch from env ``k mod (1 + len(extra_envs))``:
    the level's size, then each other size in turn, each at its own goal radius
    (:meth:`~shepherd.algorithms.mappo.MAPPO.set_goal_radius`)."""

    def __init__(self, env, learner: CollectorLearner, frames_per_batch: int, containment_time: float,
                 extra_envs: tuple = (), first_iteration: int = 0):
        self.learner, self.containment_time = learner, containment_time
        # no policy here needs a transform the env lacks (InitTracker is for recurrent policies):
        # say so explicitly, so torchrl 0.16's automatic registration changes nothing
        self.collectors = [Collector(e, learner.policy, frames_per_batch=frames_per_batch, total_frames=-1,
                                     auto_register_policy_transforms=False) for e in (env, *extra_envs)]
        self.iteration = int(first_iteration)
        self._closed_carriers: list | None = None
        # over several sizes a set network reads each target's distance outside the goal's edge:
        # it collects and learns at each size with that size's goal radius (m), then returns to the
        # level's, which validation, checkpoints and the exported policy's arch read
        self.goal_radii = [float(e.base_env.sim.scenario.goal_radius) for e in (env, *extra_envs)] \
            if extra_envs else []

    def __iter__(self) -> Iterator[Iteration]:
        streams = [iter(c) for c in self.collectors]
        t_last = time.perf_counter()
        while True:
            which = self.iteration % len(streams)
            if self.goal_radii:
                self.learner.set_goal_radius(self.goal_radii[which])
            batch = next(streams[which])
            t_collect = time.perf_counter() - t_last
            episodes = episode_stats(batch, self.containment_time)
            t0 = time.perf_counter()
            stats = self.learner.update(batch)
            t_update = time.perf_counter() - t0
            if self.goal_radii:
                self.learner.set_goal_radius(self.goal_radii[0])
            if len(streams) > 1:  # which size this iteration trained on: 0 the level's, i the i-th of algo.train_sizes
                stats["train_size"] = float(which)
            self.iteration += 1
            yield Iteration(batch.numel(), episodes, stats, t_collect, t_update)
            t_last = time.perf_counter()  # the trainer's validation and checkpoints are not collection time

    def carrier_states(self) -> list[dict] | None:
        """Every collector's carrier (the current step's observation and running returns) as
        ``{nested key: tensor}``, for a checkpoint; after :meth:`close`, the carriers they had then."""
        carriers = [getattr(c, "_carrier", None) for c in self.collectors]  # torchrl drops it on shutdown
        if any(c is None for c in carriers):
            return self._closed_carriers
        return [{key: value.clone() for key, value in c.items(include_nested=True, leaves_only=True)}
                for c in carriers]

    def load_carrier(self, state: dict, which: int = 0) -> None:
        """Write one of :meth:`carrier_states`' ``state``s into collector ``which``'s freshly reset carrier
        (which already has the nested batch sizes), so its next batch continues the checkpointed episodes."""
        for key, value in state.items():
            self.collectors[which]._carrier.set(key, value)

    def close(self) -> None:
        self._closed_carriers = self.carrier_states()
        for c in self.collectors:
            c.shutdown()


class GradientRunner:
    """Iterations of a learner that rolls the differentiable physics itself."""

    def __init__(self, learner: GradientLearner):
        self.learner = learner

    def __iter__(self) -> Iterator[Iteration]:
        while True:
            t0 = time.perf_counter()
            stats = self.learner.train_iteration()
            frames, ended = stats.pop("frames"), stats.pop("episodes_ended")
            yield Iteration(frames, {"episodes_ended": ended}, stats, 0.0, time.perf_counter() - t0)

    def close(self) -> None:
        pass
