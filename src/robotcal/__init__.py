"""robotcal: kinematic calibration and non-linear parameter identification of robot arms.

The flow follows the calibration steps of the paper the project starts from:

1. modelling: :mod:`robotcal.robot` (descriptions) and :mod:`robotcal.kinematics`;
2. measurement: :mod:`robotcal.simulation` (MuJoCo) produces :mod:`robotcal.measurements`;
3. identification: :mod:`robotcal.identification` (Gauss-Newton);
4. validation: :mod:`robotcal.validation`.

Beyond the paper: :mod:`robotcal.identifiability`, :mod:`robotcal.uncertainty`,
:mod:`robotcal.design` (pose design), :mod:`robotcal.datafiles` (measurement files),
:mod:`robotcal.urdf` and :mod:`robotcal.mjcf`, :mod:`robotcal.registration` and
:mod:`robotcal.calibration` (the file-to-calibrated-robot workflow), :mod:`robotcal.bundle`
(the result folder) and :mod:`robotcal.report`.
"""

from robotcal.errors import (
    DataError,
    IdentifiabilityError,
    ModelError,
    ParameterError,
    RobotcalError,
    SimulationError,
)
from robotcal.robot import Inertial, Joint, RobotModel, load_model, save_model
from robotcal.builtin import builtin_models, load_builtin, load_builtin_as_built
from robotcal.kinematics import (
    forward_kinematics,
    joint_jacobian,
    link_frames,
    parameter_jacobian,
)
from robotcal.measurements import Measurements
from robotcal.identification import IdentificationResult, identify
from robotcal.calibration import CalibrationResult, calibrate
from robotcal.bundle import read_bundle, write_bundle
from robotcal.datafiles import read_measurements, write_native
from robotcal.loading import load_robot

__version__ = "0.1.0"

__all__ = [
    "CalibrationResult",
    "DataError",
    "IdentifiabilityError",
    "IdentificationResult",
    "Inertial",
    "Joint",
    "Measurements",
    "ModelError",
    "ParameterError",
    "RobotModel",
    "RobotcalError",
    "SimulationError",
    "builtin_models",
    "calibrate",
    "forward_kinematics",
    "identify",
    "joint_jacobian",
    "link_frames",
    "load_builtin",
    "load_builtin_as_built",
    "load_model",
    "load_robot",
    "parameter_jacobian",
    "read_bundle",
    "read_measurements",
    "save_model",
    "write_bundle",
    "write_native",
]
