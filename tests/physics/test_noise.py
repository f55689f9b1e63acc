"""Counter-based noise: a pure function of (key, step, index), standard normal, and the hash is
the published lowbias32 computed with wrapping int32 arithmetic."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics.noise import MAX_ABS_NORMAL, counter_normal, episode_keys, hash32
from shepherd.physics.simulator import ScenarioParams, ShepherdSim


def lowbias32(x: int) -> int:
    """Wellons' lowbias32 in plain unsigned Python arithmetic (the reference)."""
    x ^= x >> 16
    x = (x * 0x7FEB352D) & 0xFFFFFFFF
    x ^= x >> 15
    x = (x * 0x846CA68B) & 0xFFFFFFFF
    return x ^ (x >> 16)


def test_hash32_is_lowbias32_bit_for_bit():
    values = [0, 1, 2, 12345, 0x7FFFFFFF, 0x80000000, 0xDEADBEEF, 0xFFFFFFFF]
    signed = torch.tensor([v - (1 << 32) if v >= 1 << 31 else v for v in values], dtype=torch.int32)
    got = [int(v) & 0xFFFFFFFF for v in hash32(signed)]
    assert got == [lowbias32(v) for v in values]


def test_draws_depend_only_on_key_step_and_index():
    keys = episode_keys(3, torch.arange(50))
    steps = torch.arange(50) * 7
    full = counter_normal(keys, steps, (5, 2))
    # any subset, in any order, gets the same draws
    pick = torch.tensor([49, 3, 17, 17, 0])
    assert torch.equal(counter_normal(keys[pick], steps[pick], (5, 2)), full[pick])
    # a different step or seed gives different draws
    assert not torch.equal(counter_normal(keys, steps + 1, (5, 2)), full)
    assert not torch.equal(counter_normal(episode_keys(4, torch.arange(50)), steps, (5, 2)), full)


def test_draws_are_standard_normal_and_uncorrelated():
    keys = episode_keys(0, torch.arange(400))
    z = torch.stack([counter_normal(keys, torch.full((400,), s), (5, 2)) for s in range(100)], dim=1)  # [E, S, 5, 2]
    x = z.flatten().double()
    n = x.numel()  # 400k draws: the standard error of the mean is 1.6e-3
    assert abs(float(x.mean())) < 5 / math.sqrt(n)
    assert float(x.std()) == pytest.approx(1.0, abs=0.01)
    assert float(((x - x.mean()) ** 4).mean() / x.var() ** 2) == pytest.approx(3.0, abs=0.05)
    assert float((x.abs() > 3).double().mean()) == pytest.approx(0.0027, abs=0.0005)
    assert float(x.abs().max()) <= MAX_ABS_NORMAL
    for a, b in ((z[:, 1:], z[:, :-1]), (z[1:], z[:-1]), (z[..., 0], z[..., 1])):  # steps, episodes, coords
        assert abs(float(torch.corrcoef(torch.stack([a.flatten(), b.flatten()]))[0, 1])) < 0.01


def test_odd_draw_count_is_refused():
    with pytest.raises(ValueError, match="even number"):
        counter_normal(episode_keys(0, torch.arange(2)), torch.zeros(2), (3,))


def test_simulator_noise_follows_the_episode_not_the_batch():
    """Episode 7 stepped alone and inside a batch of 20, and after keep() drops the others."""
    scenario = ScenarioParams()

    def run(ids: list[int], drop_at: int | None = None) -> torch.Tensor:
        sim = ShepherdSim(scenario, len(ids))
        ids_t = torch.tensor(ids)
        start = torch.zeros(len(ids), scenario.n_herders + scenario.n_targets, 2) + ids_t.view(-1, 1, 1)
        sim.reset(None, herders=start[:, :2], targets=start[:, 2:], noise_keys=episode_keys(0, ids_t))
        for k in range(40):  # more than two noise blocks
            if k == drop_at:
                sim.keep((ids_t == 7).nonzero().squeeze(-1))
                ids_t = ids_t[ids_t == 7]
            sim.step(torch.zeros(sim.batch_size, 2, 2))
        return sim.targets[(ids_t == 7).nonzero().squeeze(-1)]

    alone = run([7])
    assert torch.equal(run(list(range(20))), alone)
    assert torch.equal(run(list(range(20)), drop_at=23), alone)


def test_reset_without_keys_after_keys_is_refused():
    sim = ShepherdSim(ScenarioParams(), 2)
    sim.reset(None, noise_keys=episode_keys(0, torch.arange(2)))
    with pytest.raises(ValueError, match="noise_keys"):
        sim.reset(torch.tensor([True, False]))
