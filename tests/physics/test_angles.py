"""Angles that do not depend on where an element sits in its tensor (torch.atan2 does, on CPU)."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics.angles import atan2, wrap_angle


def test_atan2_matches_torch_in_every_quadrant_and_on_the_axes():
    g = torch.Generator().manual_seed(0)
    y, x = torch.randn(10_000, generator=g) * 10, torch.randn(10_000, generator=g) * 10
    assert torch.allclose(atan2(y, x), torch.atan2(y, x), atol=1e-6, rtol=0)
    axes_y = torch.tensor([0.0, 1.0, 0.0, -1.0, 0.0, 1e-30, -1e-30])
    axes_x = torch.tensor([1.0, 0.0, -1.0, 0.0, 0.0, -1.0, -1.0])
    assert atan2(axes_y, axes_x).tolist() == pytest.approx([0.0, math.pi / 2, math.pi, -math.pi / 2, 0.0,
                                                            math.pi, -math.pi], abs=1e-6)


@pytest.mark.parametrize("fn", [lambda y, x: atan2(y, x), lambda y, x: wrap_angle(7 * y)])
def test_each_element_is_computed_the_same_whatever_the_tensor_size(fn):
    g = torch.Generator().manual_seed(1)
    y, x = torch.randn(200_000, generator=g), torch.randn(200_000, generator=g)
    full = fn(y, x)
    for n in (1, 5, 7, 16, 17, 33, 1000, 99_999):
        assert torch.equal(fn(y[:n], x[:n]), full[:n]), n
        assert torch.equal(fn(y[-n:], x[-n:]), full[-n:]), n


def test_wrap_angle_range_and_values():
    a = torch.linspace(-20, 20, 4001)
    w = wrap_angle(a)
    assert bool(((w >= -math.pi) & (w < math.pi)).all())
    assert torch.allclose(torch.cos(w), torch.cos(a), atol=1e-5) and torch.allclose(torch.sin(w), torch.sin(a), atol=1e-5)
