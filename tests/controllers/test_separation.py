"""The herder-herder separation filter (tasks/separation.py): what it removes, what it keeps,
and that two herders driven at each other never come within the short-range cut-off."""

from __future__ import annotations

import math

import torch

from shepherd.tasks.separation import separate

V_H = 12.0


def test_far_apart_herders_keep_their_velocities() -> None:
    herders = torch.tensor([[[0.0, 0.0], [3.0, 0.0]]])
    u = torch.tensor([[[5.0, 1.0], [-5.0, 2.0]]])  # closing in, but 3 m apart
    assert torch.equal(separate(herders, u, 1.0, V_H), u)


def test_off_and_single_herder_are_identity() -> None:
    herders = torch.tensor([[[0.0, 0.0], [0.5, 0.0]]])
    u = torch.tensor([[[5.0, 1.0], [-5.0, 2.0]]])
    assert separate(herders, u, 0.0, V_H) is u
    one, u_one = herders[:, :1], u[:, :1]
    assert separate(one, u_one, 1.0, V_H) is u_one


def test_closing_component_is_removed_and_the_tangential_one_kept() -> None:
    herders = torch.tensor([[[0.0, 0.0], [0.6, 0.0]]])  # herder 1 is 0.6 m to the right of herder 0
    u = torch.tensor([[[5.0, 3.0], [-2.0, -4.0]]])
    out = separate(herders, u, 1.0, V_H)
    # herder 0 moved +x (towards 1) at 5 m/s: that goes, its y stays; herder 1 moved -x at 2 m/s: same
    torch.testing.assert_close(out, torch.tensor([[[0.0, 3.0], [0.0, -4.0]]]))


def test_moving_apart_is_left_alone() -> None:
    herders = torch.tensor([[[0.0, 0.0], [0.6, 0.0]]])
    u = torch.tensor([[[-5.0, 3.0], [2.0, -4.0]]])
    assert torch.equal(separate(herders, u, 1.0, V_H), u)


def test_oblique_approach_keeps_the_component_along_the_contact_tangent() -> None:
    herders = torch.tensor([[[0.0, 0.0], [0.3, 0.4]]])  # 0.5 m apart along (0.6, 0.8)
    u = torch.tensor([[[6.0, 8.0], [0.0, 0.0]]])  # herder 0 heads straight at herder 1 at 10 m/s
    out = separate(herders, u, 1.0, V_H)
    torch.testing.assert_close(out[0, 0], torch.zeros(2), atol=1e-6, rtol=0)
    u = torch.tensor([[[8.0, 0.0], [0.0, 0.0]]])  # 4.8 m/s of it towards, 6.4 m/s along the tangent (0.8, -0.6)
    out = separate(herders, u, 1.0, V_H)
    torch.testing.assert_close(out[0, 0], 6.4 * torch.tensor([0.8, -0.6]))


def test_a_filtered_velocity_over_the_bound_is_scaled_not_clipped() -> None:
    """Removing the closing part can push a component past v_H. Scaling the result keeps it
    tangential; clipping each component would give (12, -10.08), which closes in at 0.86 m/s."""
    herders = torch.tensor([[[0.0, 0.0], [0.3, 0.4]]])  # 0.5 m apart along (0.6, 0.8)
    u = torch.tensor([[[0.0, 0.0], [12.0, -12.0]]])  # herder 1: 2.4 m/s of it towards herder 0
    out = separate(herders, u, 1.0, V_H)[0, 1]
    # filtered: (12, -12) + 2.4 (0.6, 0.8) = (13.44, -10.08); scaled by 12 / 13.44
    torch.testing.assert_close(out, torch.tensor([12.0, -9.0]))
    assert float(out @ torch.tensor([0.6, 0.8])) >= -1e-5  # not towards herder 0


def test_batched_over_environments_and_herders() -> None:
    """Each environment is filtered on its own: the batch gives what each environment alone gives."""
    g = torch.Generator().manual_seed(0)
    herders = torch.rand(16, 5, 2, generator=g) * 2.0  # crowded: many pairs within 1 m
    u = (torch.rand(16, 5, 2, generator=g) * 2 - 1) * V_H
    out = separate(herders, u, 1.0, V_H)
    for b in range(16):
        torch.testing.assert_close(out[b:b + 1], separate(herders[b:b + 1], u[b:b + 1], 1.0, V_H))
    assert out.abs().max() <= V_H


def test_two_herders_driven_at_each_other_never_meet() -> None:
    """Both head for the same point at full speed; with the filter their distance stops falling
    within one Euler step of ``distance``, so it never reaches the 0.1 m cut-off."""
    dt, distance = 0.01, 0.5
    herders = torch.tensor([[[-3.0, 0.01], [3.0, -0.01]]])
    closest = math.inf
    for _ in range(400):
        u = (torch.zeros(1, 2, 2) - herders).clamp(-V_H, V_H) * 100  # towards the origin, saturated
        u = separate(herders, u.clamp(-V_H, V_H), distance, V_H)
        herders = herders + dt * u
        closest = min(closest, float((herders[0, 0] - herders[0, 1]).norm()))
    assert closest >= distance - 2 * math.sqrt(2) * V_H * dt
    assert closest > 0.1
    # without the filter they do meet
    herders = torch.tensor([[[-3.0, 0.01], [3.0, -0.01]]])
    closest = math.inf
    for _ in range(400):
        herders = herders + dt * ((torch.zeros(1, 2, 2) - herders) * 100).clamp(-V_H, V_H)
        closest = min(closest, float((herders[0, 0] - herders[0, 1]).norm()))
    assert closest < 0.1


def test_check_separation_refuses_negative_and_non_finite_distances_by_key() -> None:
    import pytest

    from shepherd.tasks.separation import check_separation

    assert check_separation(0) == 0.0 and check_separation(2) == 2.0
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^algo.herder_separation=.* allowed a finite number >= 0"):
            check_separation(bad, "algo.herder_separation")
