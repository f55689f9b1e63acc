# Pierson & Schwager's arc formation: the herders hold an arc behind the herd's centroid and push
# it as one body towards the goal. The model-based baseline for cohesive targets. No learning.
defaults:
  - /controller_schema/pierson_schwager@_here_
  - _self_
name: pierson_schwager
standoff: 3.0        # m, > 0: the arc's radius beyond the herd's spread; beta / (zeta standoff^2) outruns the noise's speed spread
spread_weight: 1.0   # >= 0: how much of the herd's spread the radius adds (0: a fixed radius, standoff)
min_separation: 1.0  # m, >= 0: neighbours on the arc stay this far apart (herders repel within r_c)
gain: 0.5            # 1/s, >= 0: k of the point-offset unicycle law v = k (|x| - l)
offset: 0.5          # m, >= 0: l of that law
k_radial: 8.0        # 1/s, >= 0: radial gain of the polar tracking of a herder's place on the arc
k_angular: 8.0       # 1/s, >= 0: angular gain of that tracking
