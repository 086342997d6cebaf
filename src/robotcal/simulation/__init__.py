"""The MuJoCo multibody simulation that measures an as-built arm from its state (layer 6)."""

from robotcal.simulation._mujoco import (
    SettleError,
    Simulator,
    SineTrajectory,
)

__all__ = [
    "SettleError",
    "Simulator",
    "SineTrajectory",
]
