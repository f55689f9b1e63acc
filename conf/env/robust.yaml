# The paper's robustness analysis: validation physics, but every episode draws its own sigma, zeta
# and beta from a Gaussian around the nominal value with a standard deviation of 20% of it
# (independently; floored at 5% of nominal). evaluate.py draws them from (seed, episode index), so
# every controller sees the same perturbed episodes; the draws go into episodes.csv.
# python evaluate.py env=robust                              the shipped hierarchy (mappo) against P2P
defaults:
  - validation
  - _self_
perturbation:
  scale: 0.2
