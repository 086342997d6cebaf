"""The MuJoCo multibody simulation that measures an as-built arm from its state, and the simulation study
(:func:`study`, ``robotcal simulate`` in Python) (layer 6)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.simulation._as_built import as_built_values, draw_order
    from robotcal.simulation._contacts import (
        TOUCH_TOLERANCE,
        Plane,
        bar_poses,
        contact_starts,
        plane_setup,
        simulate_distances,
        touch_planes,
    )
    from robotcal.simulation._drift import DriftPlan, drifted
    from robotcal.simulation._hold import HOLD_TOLERANCE, HeldPoses, hold
    from robotcal.simulation._mujoco import (
        SettleError,
        Simulator,
        SineTrajectory,
    )
    from robotcal.simulation._study import (
        Noise,
        PointPlan,
        SetPlan,
        Study,
        as_built_truth,
        study,
    )
    from robotcal.simulation._torques import (
        MAX_TORQUE_STEPS,
        DynamicSpread,
        LogFormat,
        SimulatedTorques,
        as_built_dynamics,
        simulate_torques,
    )
    from robotcal.simulation._truthfile import SETUP_COMMENT, truth_marker, truth_setup

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "HOLD_TOLERANCE",
    "HeldPoses",
    "hold",
    "as_built_values",
    "draw_order",
    "Plane",
    "TOUCH_TOLERANCE",
    "bar_poses",
    "contact_starts",
    "plane_setup",
    "simulate_distances",
    "touch_planes",
    "DriftPlan",
    "drifted",
    "SettleError",
    "Simulator",
    "SineTrajectory",
    "SETUP_COMMENT",
    "truth_marker",
    "truth_setup",
    "Noise",
    "PointPlan",
    "SetPlan",
    "Study",
    "as_built_truth",
    "study",
    "MAX_TORQUE_STEPS",
    "DynamicSpread",
    "as_built_dynamics",
    "LogFormat",
    "SimulatedTorques",
    "simulate_torques",
]
