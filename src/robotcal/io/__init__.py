"""Files in and out: YAML, URDF and MJCF descriptions, CSV and native measurement files (and the registry
of each measurement type's file columns; a CSV points file streamed in chunks), result folders, built-in
robots (layer 5)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.io._builtin import (
        builtin_models,
        builtin_path,
        load_builtin,
        load_builtin_as_built,
        resolve_model_path,
    )
    from robotcal.io._columns import (
        Column,
        FileColumns,
    )
    from robotcal.io._datafiles import (
        npz_arrays,
        read_csv,
        read_measurements,
        write_csv,
    )
    from robotcal.io._drive_terms import (
        format_losses,
        motor_tendons,
        nonnegative_drive,
    )
    from robotcal.io._files import (
        OutputError,
        check_derived_file,
        check_output_file,
        check_output_folder,
        folder_lock,
        holds_result,
        json_bytes,
        npz_bytes,
        read_folder,
        read_member,
        strict_json,
        verify_folder,
        write_folder,
        write_json_atomic,
        write_npz_atomic,
        write_text_atomic,
    )
    from robotcal.io._inertia import (
        checked_inertia,
    )
    from robotcal.io._loading import (
        load_robot,
    )
    from robotcal.io._mjcf import (
        mjcf_string,
        read_mjcf,
    )
    from robotcal.io._mjcf_writer import (
        ServoSettings,
        build_spec,
        mjcf_xml,
        spec_xml,
    )
    from robotcal.io._native import (
        read_native,
        write_native,
    )
    from robotcal.io._poses import (
        read_poses,
        write_poses,
    )
    from robotcal.io._registry import (
        columns_of,
        register_columns,
        registered_columns,
        unregister_columns,
    )
    from robotcal.io._stream import STREAM_ROWS, CsvStream, stream_csv
    from robotcal.io._targets import Targets, read_targets
    from robotcal.io._torques import (
        TIME_UNITS,
        read_torque_log,
        read_trajectory_header,
        write_torque_log,
        write_trajectory,
    )
    from robotcal.io._urdf import (
        MAX_LENGTH,
        UNLIMITED,
        read_urdf,
        urdf_string,
    )
    from robotcal.io._xml import (
        GRIPPER_WORDS,
        merge_inertials,
        move_inertial,
        parse_xml,
    )
    from robotcal.io._yaml import (
        gains_listed,
        load_as_built,
        load_model,
        model_from_bytes,
        model_to_dict,
        save_model,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "TIME_UNITS",
    "read_torque_log",
    "read_trajectory_header",
    "write_torque_log",
    "write_trajectory",
    "strict_json",
    "gains_listed",
    "format_losses",
    "nonnegative_drive",
    "motor_tendons",
    "model_from_bytes",
    "read_member",
    "npz_arrays",
    "Column",
    "FileColumns",
    "GRIPPER_WORDS",
    "MAX_LENGTH",
    "OutputError",
    "ServoSettings",
    "UNLIMITED",
    "build_spec",
    "builtin_models",
    "builtin_path",
    "check_derived_file",
    "check_output_file",
    "check_output_folder",
    "checked_inertia",
    "columns_of",
    "folder_lock",
    "holds_result",
    "json_bytes",
    "load_as_built",
    "load_builtin",
    "load_builtin_as_built",
    "load_model",
    "load_robot",
    "merge_inertials",
    "mjcf_string",
    "mjcf_xml",
    "model_to_dict",
    "move_inertial",
    "npz_bytes",
    "parse_xml",
    "read_csv",
    "read_folder",
    "read_measurements",
    "read_mjcf",
    "read_native",
    "read_poses",
    "read_targets",
    "STREAM_ROWS",
    "CsvStream",
    "stream_csv",
    "Targets",
    "read_urdf",
    "register_columns",
    "registered_columns",
    "resolve_model_path",
    "save_model",
    "spec_xml",
    "unregister_columns",
    "urdf_string",
    "verify_folder",
    "write_csv",
    "write_folder",
    "write_json_atomic",
    "write_native",
    "write_npz_atomic",
    "write_poses",
    "write_text_atomic",
]
