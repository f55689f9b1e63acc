"""Tests for shepherd.viz.render: frame content, animation files, trajectory plots."""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import pytest
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from shepherd.viz import render
from shepherd.viz.render import plot_trajectory, render_frame, write_animation

SIZE = 480
EXTENT = 30.0


def expected_pixel(x: float, y: float, extent: float = EXTENT, size: int = SIZE) -> tuple[int, int]:
    """(row, col) of data point (x, y) for a view centred on the origin."""
    left, bottom, width, height = render._AXES_RECT
    col = (left + width * (x + extent) / (2 * extent)) * size
    row = size - (bottom + height * (y + extent) / (2 * extent)) * size
    return int(round(row)), int(round(col))


def is_blue(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (b > 150) & (r < 110) & (g < 140)


def is_magenta(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 150) & (b > 150) & (g < 110)


def window(mask: np.ndarray, row: int, col: int, half: int = 6) -> np.ndarray:
    return mask[row - half: row + half + 1, col - half: col + half + 1]


def test_render_frame_shape_and_dtype():
    img = render_frame(np.zeros((2, 2)), np.ones((5, 2)), np.zeros(2), 5.0, time=1.5)
    assert img.shape == (SIZE, SIZE, 3)
    assert img.dtype == np.uint8
    small = render_frame(np.zeros((1, 2)), np.ones((3, 2)), np.zeros(2), 5.0, size_px=250)
    assert small.shape == (250, 250, 3)


def test_render_frame_places_agents_and_goal():
    herder, target = (15.0, -10.0), (-12.0, 18.0)
    img = render_frame(torch.tensor([herder]), torch.tensor([target]), torch.zeros(2), 5.0)

    blue = is_blue(img)
    row, col = expected_pixel(*herder)
    assert window(blue, row, col).sum() > 10
    rows, cols = np.nonzero(blue)
    assert abs(rows.mean() - row) < 3 and abs(cols.mean() - col) < 3
    # nothing blue at the mirror image of the herder
    mrow, mcol = expected_pixel(-herder[0], -herder[1])
    assert window(blue, mrow, mcol).sum() == 0

    magenta = is_magenta(img)
    row, col = expected_pixel(*target)
    assert window(magenta, row, col).sum() > 5

    r, g, b = img[expected_pixel(0.0, 0.0)].astype(int)
    assert g > r + 20 and g > b + 20  # goal disk is green at the centre
    r, g, b = img[expected_pixel(0.0, 25.0)].astype(int)
    assert min(r, g, b) > 240  # and the background outside it is white


def test_render_frame_follows_goal_outside_view():
    # goal far outside [-30, 30]^2: the view re-centres on it, so it appears at the image centre
    img = render_frame(np.zeros((1, 2)), np.zeros((1, 2)), np.array([60.0, 0.0]), 5.0)
    r, g, b = img[expected_pixel(0.0, 0.0)].astype(int)
    assert g > r + 20 and g > b + 20


def test_render_frame_selection_and_trails_run():
    h = np.array([[10.0, 0.0], [-10.0, 0.0]])
    t = np.array([[10.0, 10.0], [-10.0, -10.0], [0.0, 20.0]])
    trail_h = np.linspace(h - 5.0, h, 20)
    trail_t = np.linspace(t - 1.0, t, 20)
    img = render_frame(h, t, np.zeros(2), 5.0, time=3.0, selected=np.array([0, -1]),
                       trail_herders=trail_h, trail_targets=trail_t)
    plain = render_frame(h, t, np.zeros(2), 5.0, time=3.0)
    assert img.shape == plain.shape
    # link from herder 0 (10, 0) to target 0 (10, 10): its midpoint is drawn only with selection
    row, col = expected_pixel(10.0, 5.0)
    assert window(img, row, col, 1).min() < 200
    assert window(plain, row, col, 1).min() > 240


def _episode(n_states: int, n: int = 2, m: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    herders = np.cumsum(rng.normal(scale=0.1, size=(n_states, n, 2)), axis=0) + 10.0
    targets = np.cumsum(rng.normal(scale=0.05, size=(n_states, m, 2)), axis=0) - 5.0
    return herders, targets


def test_write_animation_gif_frames(tmp_path):
    herders, targets = _episode(101)
    selected = np.tile(np.array([0, -1]), (101, 1))
    # dt = 0.01 s at 20 fps -> every 5th state: states 0, 5, ..., 100 -> 21 frames
    path = write_animation(tmp_path / "clip.gif", herders, targets, np.zeros(2), 5.0, dt=0.01, fps=20,
                           selected=selected, size_px=160)
    assert path == tmp_path / "clip.gif"
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 21
        assert im.size == (160, 160)
        assert im.info["duration"] == 50


def test_write_animation_keeps_last_state_and_caps_frames(tmp_path):
    herders, targets = _episode(1000)
    centers = np.linspace([0.0, 0.0], [5.0, 5.0], 1000)
    path = write_animation(tmp_path / "a.gif", herders[:12], targets[:12], centers[:12], 5.0, dt=0.1, every=5,
                           size_px=96)
    with Image.open(path) as im:
        assert im.n_frames == 4  # states 0, 5, 10 and the last one, 11
    path = write_animation(tmp_path / "b.gif", herders, targets, centers, 5.0, dt=0.01, every=1, max_frames=40,
                           size_px=96)
    with Image.open(path) as im:
        assert 2 <= im.n_frames <= 40


def test_write_animation_mp4_falls_back_to_gif(tmp_path):
    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        pytest.skip("an ffmpeg writer is available; the fallback is not exercised")
    herders, targets = _episode(20)
    with pytest.warns(RuntimeWarning, match="ffmpeg"):
        path = write_animation(tmp_path / "clip.mp4", herders, targets, np.zeros(2), 5.0, dt=0.05, size_px=96)
    assert path.suffix == ".gif" and path.exists()
    with Image.open(path) as im:
        assert im.format == "GIF"


def test_write_animation_rejects_bad_input(tmp_path):
    herders, targets = _episode(10)
    with pytest.raises(ValueError):
        write_animation(tmp_path / "x.avi", herders, targets, np.zeros(2), 5.0, dt=0.01)
    with pytest.raises(ValueError):
        write_animation(tmp_path / "x.gif", herders, targets[:5], np.zeros(2), 5.0, dt=0.01)


@pytest.mark.parametrize("moving", [False, True])
def test_plot_trajectory_on_agg_figure(moving):
    herders, targets = _episode(300)
    centers = np.linspace([0.0, 0.0], [4.0, 3.0], 300) if moving else np.zeros(2)
    fig = Figure(figsize=(4, 4), dpi=60)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = plot_trajectory(ax, torch.as_tensor(herders), targets, centers, 5.0, title="run")
    assert out is ax
    assert len(ax.collections) == herders.shape[1] + targets.shape[1]  # one gradient path per agent
    assert len(ax.patches) == (2 if moving else 1)  # goal disk(s)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())
    assert img.shape[2] == 4 and (img[..., :3] < 250).any()
