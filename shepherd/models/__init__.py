"""Network builders and the driving-policy modules that ship in ``shepherd/pretrained``."""

from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor, QDrivingNet, velocity_grid
from shepherd.models.mlp import mlp

__all__ = ["mlp", "DrivingFeatures", "DrivingPolicy", "GaussianDrivingActor", "QDrivingNet", "velocity_grid"]
