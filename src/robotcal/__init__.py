"""robotcal: kinematic calibration and non-linear parameter identification of robot arms.

The flow follows the calibration steps of the paper the project starts from:

1. modelling: :mod:`robotcal.model._robot` (descriptions) and :mod:`robotcal.kinematics._chain`;
2. measurement: :mod:`robotcal.simulation._mujoco` (MuJoCo) produces :mod:`robotcal.measure._measurements`;
3. identification: :mod:`robotcal.identification._solve` (Gauss-Newton);
4. validation: :mod:`robotcal.validation._compare`.

Beyond the paper: :mod:`robotcal.identification._identifiability`, :mod:`robotcal.identification._uncertainty`,
:mod:`robotcal.design._poses` (pose design), :mod:`robotcal.io._datafiles` (measurement files),
:mod:`robotcal.io._urdf` and :mod:`robotcal.io._mjcf`, :mod:`robotcal.identification._registration` and
:mod:`robotcal.workflow._calibrate` (the file-to-calibrated-robot workflow), :mod:`robotcal.workflow._bundle`
(the result folder) and :mod:`robotcal.report._html`.
"""

from robotcal.core._errors import (
    DataError,
    IdentifiabilityError,
    ModelError,
    ParameterError,
    RobotcalError,
    SimulationError,
)
from robotcal.identification._solve import IdentificationResult, identify
from robotcal.io._builtin import builtin_models, load_builtin, load_builtin_as_built
from robotcal.io._datafiles import read_measurements, write_native
from robotcal.io._loading import load_robot
from robotcal.io._yaml import load_model, save_model
from robotcal.kinematics._chain import forward_kinematics, joint_jacobian, link_frames, parameter_jacobian
from robotcal.measure._measurements import Measurements
from robotcal.model._robot import Inertial, Joint, RobotModel
from robotcal.workflow._bundle import read_bundle, write_bundle
from robotcal.workflow._calibrate import CalibrationResult, calibrate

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
