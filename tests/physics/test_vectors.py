"""The planar helpers and the physics' cached constants: exact values, and usable by autograd
after an evaluation (inference mode) built them."""

from __future__ import annotations

import torch

from shepherd.physics import PhysicsParams
from shepherd.physics.dynamics import interaction_forces, pair_masks
from shepherd.physics.vectors import _CACHE, perpendicular, saturate, unit


def test_unit_with_and_without_a_given_norm_and_at_zero() -> None:
    x = torch.tensor([[3.0, 4.0], [0.0, 0.0], [-1e-12, 0.0]])
    expected = torch.tensor([[0.6, 0.8], [1.0, 0.0], [1.0, 0.0]])  # zero (and below eps) -> +x
    assert torch.equal(unit(x), expected)
    assert torch.equal(unit(x, norm=x.norm(dim=-1, keepdim=True)), expected)


def test_perpendicular_is_the_exact_quarter_turn() -> None:
    x = torch.randn(64, 3, 2, generator=torch.Generator().manual_seed(0))
    assert torch.equal(perpendicular(x), torch.stack([-x[..., 1], x[..., 0]], dim=-1))
    for x, turned in (([1.0, 0.0], [-0.0, 1.0]), ([-1.0, -0.0], [0.0, -1.0]), ([0.0, 2.0], [-2.0, 0.0])):
        out = perpendicular(torch.tensor(x))
        # torch.equal does not see the sign of a zero: the signs are compared on their own
        assert torch.equal(out, torch.tensor(turned)) and torch.equal(out.signbit(), torch.tensor(turned).signbit())


def test_saturate_scales_the_whole_vector() -> None:
    assert torch.equal(saturate(torch.tensor([24.0, -6.0]), 12.0), torch.tensor([12.0, -3.0]))
    assert torch.equal(saturate(torch.tensor([3.0, -6.0]), 12.0), torch.tensor([3.0, -6.0]))  # within: unchanged


def test_pair_masks_mark_target_rows_and_herder_columns() -> None:
    rows, long_mask = pair_masks(4, 3, torch.float32, torch.device("cpu"))  # 3 targets, 1 herder
    assert rows.tolist() == [True, True, True, False]
    assert long_mask.tolist() == [[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 0]]


def test_physics_constants_built_under_inference_mode_serve_autograd_later() -> None:
    _CACHE.clear()
    p = PhysicsParams()
    g = torch.Generator().manual_seed(1)
    targets, herders = torch.randn(16, 5, 2, generator=g) * 3, torch.randn(16, 2, 2, generator=g) * 3
    with torch.inference_mode():  # an evaluation builds the cached masks first
        ref_t, ref_h = interaction_forces(targets, herders, p)
    masks = [v for k, v in _CACHE.items() if k[0] == "pair_masks"]
    assert masks and not any(t.is_inference() for pair in masks for t in pair)
    t = targets.clone().requires_grad_()
    force_t, force_h = interaction_forces(t, herders, p)  # APG differentiates through the same pass
    (force_t.square().sum() + force_h.square().sum()).backward()
    assert torch.equal(force_t.detach(), ref_t) and torch.equal(force_h.detach(), ref_h)
    assert t.grad is not None and bool(torch.isfinite(t.grad).all())
