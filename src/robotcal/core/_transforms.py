"""Small rigid-transform helpers (homogeneous 4x4 matrices, roll-pitch-yaw angles).

Conventions: ``rpy = (roll, pitch, yaw)`` in radians with ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``
(the URDF convention). All functions are pure and return new arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def rot_x(angle: float) -> NDArray[np.float64]:
    """Rotation matrix about x, shape (3, 3); ``angle`` in rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> NDArray[np.float64]:
    """Rotation matrix about y, shape (3, 3); ``angle`` in rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> NDArray[np.float64]:
    """Rotation matrix about z, shape (3, 3); ``angle`` in rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)``, shape (3, 3), from ``rpy`` (3,) in rad."""
    r, p, y = np.asarray(rpy, dtype=float)
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_to_rpy(R: ArrayLike) -> NDArray[np.float64]:
    """Roll, pitch, yaw (3,) in rad of a rotation matrix (3, 3); inverse of :func:`rpy_to_matrix`.

    At pitch = +-90 deg (gimbal lock) roll is set to 0 and yaw carries the whole rotation.
    """
    R = np.asarray(R, dtype=float)
    sy = np.hypot(R[0, 0], R[1, 0])
    if sy > 1e-12:
        roll = np.arctan2(R[2, 1], R[2, 2])
        pitch = np.arctan2(-R[2, 0], sy)
        yaw = np.arctan2(R[1, 0], R[0, 0])
    else:
        roll = 0.0
        pitch = np.arctan2(-R[2, 0], sy)
        yaw = np.arctan2(-R[0, 1], R[1, 1])
    return np.array([roll, pitch, yaw])


def xyz_rpy_to_matrix(xyz: ArrayLike, rpy: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous transform (4, 4) from a translation ``xyz`` (3,) in m and ``rpy`` (3,) in rad."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def rotation_angle(R: ArrayLike) -> NDArray[np.float64]:
    """Angle (rad) of rotation matrices ``R``, shape (..., 3, 3) -> (...).

    Uses ``atan2(|vee(R - R^T)| / 2, (trace - 1) / 2)``, accurate for small and large angles.
    """
    R = np.asarray(R, dtype=float)
    w = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    s = 0.5 * np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(s, c)


def axis_angle_matrix(axis: ArrayLike, angle: float) -> NDArray[np.float64]:
    """Rotation (3, 3) by ``angle`` (rad) about the unit vector ``axis`` (3,) (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def align_z(axis: ArrayLike) -> NDArray[np.float64]:
    """A rotation (3, 3) that maps the z axis onto the unit vector ``axis`` (3,)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    c = float(a[2])
    if c > 1.0 - 1e-15:
        return np.eye(3)
    if c < -1.0 + 1e-15:
        return rot_x(np.pi)
    k = np.cross([0.0, 0.0, 1.0], a)
    return axis_angle_matrix(k, np.arctan2(np.linalg.norm(k), c))
