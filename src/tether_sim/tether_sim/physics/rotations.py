"""Quaternion and rotation-vector helpers shared by the kernels.

Quaternions are stored scalar-first, ``(w, x, y, z)``, unit norm, and map body-frame
vectors to the world frame: ``v_world = R(q) @ v_body``. Orientation is never held as
Euler angles; roll/pitch/yaw are computed for output only (:func:`ros_rpy`).

Small vectors, quaternions and 3x3 matrices (tuples of rows) travel as tuples inside the
numba kernels, in registers: no heap allocation and no array view per body per residual
evaluation (a view per body and joint made the assembly 2.3 times slower). :func:`row3`,
:func:`row4`, :func:`row6`, :func:`mat3` read them from rows of the per-body arrays;
:func:`add_row3`, :func:`set_row3` and :func:`set_mat3` write them back.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SERIES_ANGLE = 0.02  # Below this rotation angle [rad] Taylor series replace the exact forms.


@njit(cache=True, inline='always')
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline='always')
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline='always')
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline='always')
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline='always')
def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(cache=True, inline='always')
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, inline='always')
def rot(R, v):
    """R @ v for a 3x3 matrix R given as a tuple of rows."""
    return (
        R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
        R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
        R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2],
    )


@njit(cache=True, inline='always')
def rot_t(R, v):
    """R.T @ v for a 3x3 matrix R given as a tuple of rows."""
    return (
        R[0][0] * v[0] + R[1][0] * v[1] + R[2][0] * v[2],
        R[0][1] * v[0] + R[1][1] * v[1] + R[2][1] * v[2],
        R[0][2] * v[0] + R[1][2] * v[1] + R[2][2] * v[2],
    )


@njit(cache=True, inline='always')
def column(R, k):
    """Column ``k`` of a tuple matrix (a body axis in the world frame)."""
    return (R[0][k], R[1][k], R[2][k])


IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
QUAT_IDENTITY = (1.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline='always')
def row3(a, i):
    """Row ``i`` of an (n, 3+) array as a 3-tuple."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(cache=True, inline='always')
def row4(a, i):
    """Row ``i`` of an (n, 4+) array as a 4-tuple (a quaternion)."""
    return (a[i, 0], a[i, 1], a[i, 2], a[i, 3])


@njit(cache=True, inline='always')
def row6(a, i):
    """Row ``i`` of an (n, 6+) array as a 6-tuple."""
    return (a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5])


@njit(cache=True, inline='always')
def add_row3(a, i, v):
    """``a[i, 0:3] += v`` for a 3-tuple ``v``."""
    a[i, 0] += v[0]
    a[i, 1] += v[1]
    a[i, 2] += v[2]


@njit(cache=True, inline='always')
def set_row3(a, i, v, offset=0):
    """``a[i, offset:offset + 3] = v`` for a 3-tuple ``v``."""
    a[i, offset] = v[0]
    a[i, offset + 1] = v[1]
    a[i, offset + 2] = v[2]


@njit(cache=True, inline='always')
def mat3(a, i):
    """``a[i]`` of an (n, 3, 3) array as a tuple matrix (a tuple of rows)."""
    return (
        (a[i, 0, 0], a[i, 0, 1], a[i, 0, 2]),
        (a[i, 1, 0], a[i, 1, 1], a[i, 1, 2]),
        (a[i, 2, 0], a[i, 2, 1], a[i, 2, 2]),
    )


@njit(cache=True, inline='always')
def set_mat3(a, i, R):
    """``a[i] = R`` for an (n, 3, 3) array and a tuple matrix ``R``."""
    for r in range(3):
        for c in range(3):
            a[i, r, c] = R[r][c]


@njit(cache=True, inline='always')
def quat_matrix(q):
    """Rotation matrix (a tuple of rows) of the unit quaternion ``q`` (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@njit(cache=True)
def quat_mul(a, b):
    """Hamilton product a * b of two quaternions given as 4-tuples/arrays."""
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@njit(cache=True)
def quat_exp(v):
    """Unit quaternion of the rotation vector ``v`` [rad].

    Below ``SERIES_ANGLE`` the Taylor series of ``cos(th/2)`` and ``sin(th/2) / th``
    (exact to double precision there) replace the trigonometric functions.
    """
    t2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if t2 < SERIES_ANGLE * SERIES_ANGLE:
        s = 0.5 + t2 * (-1.0 / 48.0 + t2 * (1.0 / 3840.0 + t2 * (-1.0 / 645120.0)))
        c = 1.0 + t2 * (-1.0 / 8.0 + t2 * (1.0 / 384.0 + t2 * (-1.0 / 46080.0)))
    else:
        th = math.sqrt(t2)
        s = math.sin(0.5 * th) / th
        c = math.cos(0.5 * th)
    return (c, v[0] * s, v[1] * s, v[2] * s)


@njit(cache=True)
def quat_log(q):
    """Rotation vector [rad] of unit quaternion ``q``, angle in [0, pi].

    ``2 atan2(s, w) / s`` with ``s = |(x, y, z)|``; for ``s / w < SERIES_ANGLE`` its
    Taylor series in ``s / w`` (exact to double precision there) replaces ``atan2``.
    """
    w = q[0]
    x, y, z = q[1], q[2], q[3]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s2 = x * x + y * y + z * z
    if s2 < (SERIES_ANGLE * SERIES_ANGLE) * (w * w):
        iw = 1.0 / w
        u = s2 * iw * iw
        f = 2.0 * iw * (1.0 + u * (-1.0 / 3.0 + u * (0.2 + u * (-1.0 / 7.0 + u * (1.0 / 9.0)))))
    else:
        sn = math.sqrt(s2)
        f = 2.0 * math.atan2(sn, w) / sn
    return (x * f, y * f, z * f)


@njit(cache=True)
def quat_conj(q):
    return (q[0], -q[1], -q[2], -q[3])


@njit(cache=True)
def right_jacobian_inv_apply(phi, u):
    """J_r(phi)^-1 @ u, the inverse right Jacobian of SO(3).

    .. math:: J_r^{-1} = I + \\tfrac12 \\hat\\phi
              + \\left(\\frac{1}{\\theta^2} - \\frac{1+\\cos\\theta}{2\\theta\\sin\\theta}\\right)
              \\hat\\phi^2
    """
    t2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if t2 < (5.0 * SERIES_ANGLE) ** 2:  # the series, exact to double precision there
        c2 = 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 * (1.0 / 1209600.0)))
    else:
        th = math.sqrt(t2)
        c2 = 1.0 / t2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    pu = cross(phi, u)
    ppu = cross(phi, pu)
    return (
        u[0] + 0.5 * pu[0] + c2 * ppu[0],
        u[1] + 0.5 * pu[1] + c2 * ppu[1],
        u[2] + 0.5 * pu[2] + c2 * ppu[2],
    )


def quat_to_matrix_np(q: np.ndarray) -> np.ndarray:
    """Rotation matrices for quaternions ``q`` of shape (..., 4) (numpy, for outputs)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


@njit(cache=True)
def ros_rpy(q):
    """Roll, pitch, yaw [rad] (REP 103, intrinsic Z-Y-X) of one unit quaternion (w, x, y, z).

    Compiled, so the statistics of a batch run and the snapshot share one definition."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_yaw(yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` [rad] about world z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quat_mul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of two quaternions (numpy)."""
    return np.array(quat_mul(np.asarray(a, float), np.asarray(b, float)))
