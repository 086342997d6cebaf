"""robotcal: kinematic calibration and non-linear parameter identification of robot arms.

The flow follows the calibration steps of the paper the project starts from:

1. modelling: :mod:`robotcal.robot` (descriptions) and :mod:`robotcal.kinematics`;
2. measurement: :mod:`robotcal.simulation` (MuJoCo) produces :mod:`robotcal.measurements`;
3. identification: :mod:`robotcal.identification` (Gauss-Newton);
4. validation: :mod:`robotcal.validation`.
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

__version__ = "0.1.0"

__all__ = [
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
    "forward_kinematics",
    "identify",
    "joint_jacobian",
    "link_frames",
    "load_builtin",
    "load_builtin_as_built",
    "load_model",
    "parameter_jacobian",
    "save_model",
]
