"""The planar helpers and the physics' cached constants: exact values, and usable by autograd
after an evaluation (inference mode) built them."""

from __future__ import annotations

import torch

from shepherd.physics import PhysicsParams
from shepherd.physics.dynamics import interaction_forces, pair_masks
from shepherd.physics.vectors import _CACHE, mean_last, perpendicular, saturate, scalar, unit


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


def test_a_scalar_tensor_gives_the_bits_of_the_python_number() -> None:
    """Every op the hot paths use it in, at values whose float32 rounding matters (0.1, pi, 1e-9),
    in float32 and float64, including the reversed forms (number * t) and the reciprocal form of
    number / t, which is what torch computes for a Python number over a tensor."""
    g = torch.Generator().manual_seed(1)
    for dtype in (torch.float32, torch.float64):
        x = (torch.randn(257, 3, generator=g) * 30).to(dtype)
        x[0, 0] = 0.0
        for value in (0.1, 0.05, 3.0, -12.0, 1e-9, 3.141592653589793, 0.99, 2.5e-4):
            c = scalar(value, x)
            assert c.dim() == 0 and c.dtype == dtype
            for op in (lambda a, b: a * b, lambda a, b: b * a, lambda a, b: a / b, lambda a, b: a + b,
                       lambda a, b: a - b, lambda a, b: b - a, torch.remainder):
                assert torch.equal(op(x, c), op(x, value))
            for op in (torch.gt, torch.lt, torch.le, torch.ge, torch.eq):
                assert torch.equal(op(x, c), op(x, value))
            assert torch.equal(x.clamp(-c, c), x.clamp(-value, value))
            assert torch.equal(x.abs().clamp_min(1e-3).reciprocal() * c, value / x.abs().clamp_min(1e-3))


def test_a_scalar_tensor_is_built_once_and_a_tensor_passes_through() -> None:
    x = torch.ones(3)
    assert scalar(0.25, x) is scalar(0.25, x)
    assert scalar(0.25, x.double()) is not scalar(0.25, x)  # one per dtype
    per_env = torch.tensor([1.0, 2.0, 3.0])
    assert scalar(per_env, x) is per_env
    # the number itself where a 0-dim tensor would not give its bits, and for a non-finite value
    assert scalar(0.25, x.half()) == 0.25 and isinstance(scalar(0.25, x.half()), float)
    assert isinstance(scalar(float("nan"), x), float) and scalar(float("inf"), x) == float("inf")
    # -0.0 and 0.0 are equal keys of a dict, but not the same constant
    assert scalar(-0.0, x).signbit() and not scalar(0.0, x).signbit()
    with torch.inference_mode():
        c = scalar(0.375, x)
    w = torch.ones(3, requires_grad=True)
    (w * c).sum().backward()  # built outside inference mode: autograd may use it
    assert torch.equal(w.grad, torch.full((3,), 0.375))


def test_mean_last_is_the_mean_to_the_bit() -> None:
    g = torch.Generator().manual_seed(2)
    for m in (1, 2, 5, 7, 41, 50, 100):
        for x in (torch.randn(33, m, generator=g), (torch.rand(33, m, generator=g) > 0.3).float(),
                  torch.randn(4, 6, m, generator=g).double()):
            assert torch.equal(mean_last(x), x.mean(dim=-1)), m
