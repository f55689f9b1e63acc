"""Where a goal-aware driver parks: its aim as a fraction of rho_G, from how crowded the goal is.

``driving_herd_goal`` was distilled from P2P's driving for a goal of ``aim_fraction * rho_G``
(0.7): it pushes a target from behind until it is inside that smaller disk and parks on its ray
inside the goal. Told a goal radius ``r``, it behaves as P2P would for ``aim_fraction * r``, so
telling it ``rho_G * aim / aim_fraction`` makes it aim at ``aim * rho_G`` with the same weights.

How deep to park depends on the crowding of the gathered herd, ``M / (pi rho_G^2)`` targets per
m^2 (docs/scaling.md, "Where the driver parks"; measured on held-out episodes, seed 5). In a
sparse goal (0.16 per m^2, the scaling presets' defaults) a deep aim holds the herd and is
fastest; in a packed one (0.64 per m^2: 50 targets in 5 m, 100 in 7.07 m) herders parked deep
push their neighbours out of the far side, and parking at the rim, as P2P does, holds more of
them; at 0.28 per m^2 the aim made no difference. The rule keeps the driver's own aim up to
:data:`SPARSE`, parks at the rim from :data:`PACKED`, and ramps linearly between; both are
round numbers between the measured crowdings, not fitted.
"""

from __future__ import annotations

import math

SPARSE = 0.2  # targets per m^2 of goal at or below which the driver keeps its distilled aim
PACKED = 0.6  # targets per m^2 at or above which it parks at the rim (aim 1)


def crowding(n_targets: int, goal_radius: float) -> float:
    """Targets per m^2 of goal disk once all are inside: ``M / (pi rho_G^2)``."""
    return n_targets / (math.pi * goal_radius ** 2)


def crowded_aim(n_targets: int, goal_radius: float, base: float) -> float:
    """The aim (fraction of rho_G) for ``n_targets`` in a goal of ``goal_radius`` (m): ``base`` (the
    driver's distilled aim) up to :data:`SPARSE` targets per m^2, 1 from :data:`PACKED`, linear between."""
    c = crowding(n_targets, goal_radius)
    w = min(1.0, max(0.0, (c - SPARSE) / (PACKED - SPARSE)))
    return base + w * (1.0 - base)


def driver_goal_radius(driver, n_targets: int, goal_radius: float, aim: float | None = None,
                       key: str = "controller.driver_aim") -> float:
    """The goal radius (m) to tell ``driver`` so that it aims at ``aim * goal_radius``.

    ``aim`` None: :func:`crowded_aim` for a goal-aware driver that records its distilled aim
    (``driver.aim_fraction``), else ``goal_radius`` itself; the rule's radius is kept within the
    radii the driver learned. An explicit ``aim`` in (0, 1] needs such a driver, and a radius
    within those it learned: anything else is a ``ValueError`` that names ``key``.
    """
    base = getattr(driver, "aim_fraction", None) if getattr(driver, "goal_aware", False) else None
    radii = getattr(driver, "goal_radii", None)
    explicit = aim is not None
    if explicit:
        if not 0.0 < aim <= 1.0:
            raise ValueError(f"{key}={aim} is out of range: allowed (0, 1], the fraction of rho_G the driver aims at")
        if base is None:
            raise ValueError(f"{key}={aim} needs a goal-aware driver distilled with an aim (driving_herd_goal); "
                             f"this one records none: leave {key} unset")
    elif base is None:
        return float(goal_radius)
    else:
        aim = crowded_aim(n_targets, goal_radius, base)
    if aim == base:  # exactly the radius as given: runs where the aim does not move are unchanged
        return float(goal_radius)
    r = goal_radius * aim / base
    if radii and not radii[0] <= r <= radii[1]:
        if not explicit:  # the rule stays within the radii the driver learned
            return min(max(r, radii[0]), radii[1])
        lo, hi = radii[0] * base / goal_radius, min(1.0, radii[1] * base / goal_radius)
        raise ValueError(f"{key}={aim} would tell the driver a goal of {r:.2f} m, outside the {radii[0]:g}-"
                         f"{radii[1]:g} m it was distilled at: allowed {lo:.3f} to {hi:.3f} at rho_G = {goal_radius:g} m")
    return r
