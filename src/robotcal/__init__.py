"""robotcal: kinematic calibration and non-linear parameter identification of robot arms.

The subpackages follow the calibration steps of the paper the project starts from, lowest layer
first; a module imports only from its own layer or a lower one:

- :mod:`robotcal.core`: errors, rigid transforms, bounds on untrusted input;
- :mod:`robotcal.model`: robot descriptions (joints, links, frames);
- :mod:`robotcal.params`: the parameter vector, its groups and patterns;
- :mod:`robotcal.kinematics`: batched forward kinematics and analytic Jacobians;
- :mod:`robotcal.measure`: measurement data and checks of readings;
- :mod:`robotcal.io`: YAML, URDF, MJCF, CSV and native files, result folders, built-in robots;
- :mod:`robotcal.simulation`: the MuJoCo simulation that measures an as-built arm;
- :mod:`robotcal.identification`: Gauss-Newton and Levenberg-Marquardt, identifiability, registration, covariance;
- :mod:`robotcal.design`: pose design;
- :mod:`robotcal.validation`: held-out comparisons;
- :mod:`robotcal.workflow`: file-to-calibrated-robot calibration and the result bundle;
- :mod:`robotcal.report`: the HTML report and figures;
- :mod:`robotcal.apps`: the command line and the paper demo.

The names below are the top-level API. They are imported on first use (PEP 562, see
:mod:`robotcal.core._lazy`), and so are every subpackage's: ``import robotcal`` loads almost
nothing, and no name of the core install loads MuJoCo or matplotlib (the ``[sim]`` and ``[report]``
extras).
"""

from robotcal.core._lazy import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.core._errors import (
        DataError,
        IdentifiabilityError,
        ImplausibleError,
        MissingExtraError,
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
    from robotcal.workflow._calibrate import calibrate
    from robotcal.workflow._result import CalibrationResult
    from robotcal.workflow._validate import validate

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__version__ = "0.1.0"

__all__ = [
    "CalibrationResult",
    "DataError",
    "IdentifiabilityError",
    "ImplausibleError",
    "IdentificationResult",
    "Inertial",
    "Joint",
    "Measurements",
    "MissingExtraError",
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
    "validate",
    "write_bundle",
    "write_native",
]
