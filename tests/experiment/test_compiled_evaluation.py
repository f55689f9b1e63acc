"""``env.compile=true`` through ``evaluate.py``'s job gives the eager results, episode by episode,
within float tolerance.

Compiling the physics (``ShepherdSim(compile_physics=True)``) fuses its arithmetic and so changes last
bits (docs/benchmarks.md). On the main job's episodes (N=2, M=5, each run to its end) the
compiled and eager runs take every decision alike: the same success, episode length, t_g and t*
(to the step), and path lengths within 1e-5 relative. At the scaling commands of docs/scaling.md
(``level=scaling controller=mappo env.compile=true``, N=5, M=50) the same holds over the first
10 s; over 30 s two of the 50 targets end on the other side of the goal's edge (the herd's choices
amplify the last bits), so that case is cut at 10 s. Checked by hand that the comparison is tight
enough to matter: eager against ``env.physics.sigma=3.0001`` (3e-5 relative) fails it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from shepherd.experiment.evaluate_job import run

QUIET = ["workers=1", "video=false", "plots=false", "progress=false"]
TIMES = ("length", "gathering_time", "settling_time")  # s, multiples of dt: the same step
PATHS = ("path_length_gathering", "path_length_final")  # m, sums of thousands of steps


@pytest.fixture
def compile_calls(monkeypatch: pytest.MonkeyPatch) -> list:
    """Every ``torch.compile`` call, so that the compiled run is known to have compiled the physics."""
    calls, real = [], torch.compile

    def spy(fn, *args, **kwargs):
        calls.append(getattr(fn, "__name__", repr(fn)))
        return real(fn, *args, **kwargs)

    monkeypatch.setattr(torch, "compile", spy)
    return calls


def assert_same_episodes(eager, compiled) -> None:
    assert [r.name for r in eager] == [r.name for r in compiled]
    for a, b in zip(eager, compiled):
        assert a.per_episode.keys() == b.per_episode.keys(), a.name
        for key, x in a.per_episode.items():
            y = b.per_episode[key]
            where = f"{a.name} {key}"
            assert torch.equal(x.isnan(), y.isnan()), where
            x, y = x[~x.isnan()].double(), y[~y.isnan()].double()
            if key in PATHS:
                torch.testing.assert_close(y, x, rtol=1e-4, atol=1e-3, msg=where)
            elif key in TIMES:
                torch.testing.assert_close(y, x, rtol=0, atol=1e-6, msg=where)
            else:  # success, jumps, cooperation, chi: counts and fractions of the same decisions
                torch.testing.assert_close(y, x, rtol=0, atol=1e-5, msg=where)


@pytest.mark.slow  # torch.compile, then 4 episodes of each controller twice
@pytest.mark.parametrize("overrides", [
    pytest.param(["episodes=4"], id="main_job"),
    pytest.param(["level=scaling", "controller=mappo", "episodes=2", "level.horizon=10"], id="scaling_set"),
])
def test_compiled_physics_gives_the_eager_results(overrides, compose, compile_calls, tmp_path: Path) -> None:
    eager = run(compose("evaluate", [*overrides, *QUIET, "env.compile=false"]), tmp_path / "eager")
    assert compile_calls == []
    compiled = run(compose("evaluate", [*overrides, *QUIET, "env.compile=true"]), tmp_path / "compiled")
    assert "dynamics_step" in compile_calls, compile_calls
    assert_same_episodes(eager, compiled)
    assert all(bool(r.per_episode["path_length_final"].gt(10.0).all()) for r in eager)  # the herders moved
