"""Estimation for the LOC function: the fleet's (adaptive) extended Kalman filter."""

from uuvsim.estimation.aekf import (
    AdaptiveEkf,
    AekfSettings,
    AekfStep,
    MeasurementSigmas,
    nees,
    relative_nees,
    state_error,
)
from uuvsim.estimation.models import (
    Measurements,
    displacements,
    measurement_model,
    motion_jacobians,
    predict_poses,
    range_pairs_from_geometry,
    relative_offsets,
    wrap_angle,
)

__all__ = [
    "AdaptiveEkf",
    "AekfSettings",
    "AekfStep",
    "MeasurementSigmas",
    "Measurements",
    "displacements",
    "measurement_model",
    "motion_jacobians",
    "nees",
    "predict_poses",
    "range_pairs_from_geometry",
    "relative_nees",
    "relative_offsets",
    "state_error",
    "wrap_angle",
]
