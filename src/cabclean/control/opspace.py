"""Joint-space and operational-space dynamics (Eq. 1-4) at a point fixed on the tool.

``J`` is the (6, n) Jacobian ``[linear; angular]`` of the operational point, so that
``[v; w] = J qdot``; its rows may be in world or in tool axes, and ``Lambda`` is then in the
same. The operational-space inertia is ``Lambda = (J M^-1 J^T)^-1`` (Eq. 3);
``Jbar = M^-1 J^T Lambda`` is the dynamically consistent inverse, and torques of the form
``(I - J^T Jbar^T) tau`` produce no acceleration of the operational point.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from cabclean.control.frames import skew

EYE_6 = np.eye(6)


class PointKinematics(NamedTuple):
    """Kinematics of a point fixed on the flange: its pose in the world, its rates in tool axes.

    Tool axes are the flange's (N, F and S share them); there the selection of Eq. 15 is a
    constant diagonal, and the paper states the wrenches there too.
    """

    p_0: np.ndarray  # (3,) position in the world
    R_0: np.ndarray  # (3, 3) orientation in the world (that of the flange)
    J_tool: np.ndarray  # (6, n) Jacobian [linear; angular], rows in tool axes
    Jdot_qdot_tool: np.ndarray  # (6,) bias acceleration [linear; angular], tool axes
    twist_tool: np.ndarray  # (6,) [v; w], tool axes


class TaskDynamics(NamedTuple):
    Lambda: np.ndarray  # (6, 6) operational-space inertia
    Jbar: np.ndarray  # (n, 6) dynamically consistent inverse
    null_T: np.ndarray | None  # (n, n) I - J^T Jbar^T, None for a non-redundant arm


def offset_point(
    p_0N: np.ndarray,
    R_0N: np.ndarray,
    J_0N: np.ndarray,
    Jdot_qdot_0N: np.ndarray,
    qdot: np.ndarray,
    p_N: np.ndarray,
) -> PointKinematics:
    """Kinematics of the point ``p_N`` (flange coordinates) from the flange's, in tool axes.

    The flange's world-frame rows turn into tool axes (``blockdiag(R^T, R^T)``, Eq. 9), then
    rigid-body transport by ``p_N``: ``v = v_N + w x p_N`` and
    ``a_bias = a_N + alpha_bias x p_N + w x (w x p_N)``.
    """
    n = J_0N.shape[1]
    J_tool = (R_0N.T @ J_0N.reshape(2, 3, n)).reshape(6, n)
    J_tool[:3] -= skew(p_N) @ J_tool[3:]
    twist_tool = J_tool @ qdot
    Jdot_qdot_tool = (Jdot_qdot_0N.reshape(2, 3) @ R_0N).ravel()  # R^T a, both halves
    Jdot_qdot_tool[:3] += _transport_bias(Jdot_qdot_tool[3:], twist_tool[3:], p_N)
    return PointKinematics(p_0N + R_0N @ p_N, R_0N, J_tool, Jdot_qdot_tool, twist_tool)


def _transport_bias(alpha: np.ndarray, w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``alpha x r + w x (w x r)`` in scalar arithmetic (NumPy costs more on 3-vectors)."""
    ax, ay, az = alpha.tolist()
    wx, wy, wz = w.tolist()
    rx, ry, rz = r.tolist()
    cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx  # w x r
    return np.array(
        [
            ay * rz - az * ry + wy * cz - wz * cy,
            az * rx - ax * rz + wz * cx - wx * cz,
            ax * ry - ay * rx + wx * cy - wy * cx,
        ]
    )


def task_dynamics(M: np.ndarray, J: np.ndarray, damping: float) -> TaskDynamics:
    """``Lambda``, ``Jbar`` and the null-space projector of Eq. 3.

    Near a singular configuration ``A = J M^-1 J^T`` loses rank and its inverse blows up; the
    inverse is damped along its small eigenvalues, ``s / (s^2 + damping)`` in place of ``1 / s``,
    which equals the exact inverse wherever ``s^2 >> damping``. As a matrix function that is
    ``(A^2 + damping I)^-1 A``: two Cholesky solves and no eigendecomposition. LAPACK is called
    directly; NumPy's wrappers cost more than the 6x6 algebra.
    """
    _, Minv_JT, info = lapack.dposv(M, J.T)
    if info != 0:
        raise np.linalg.LinAlgError(f"the joint-space inertia is not positive definite ({info})")
    Lambda_inv = J @ Minv_JT
    _, Lambda, info = lapack.dposv(Lambda_inv @ Lambda_inv + damping * EYE_6, Lambda_inv)
    if info != 0:
        raise np.linalg.LinAlgError(f"J M^-1 J^T is not a valid mobility ({info})")
    Jbar = Minv_JT @ Lambda
    n = M.shape[0]
    null_T = np.eye(n) - J.T @ Jbar.T if n > 6 else None
    return TaskDynamics(Lambda, Jbar, null_T)


def operational_bias(
    Jbar: np.ndarray, Lambda: np.ndarray, bias_q: np.ndarray, Jdot_qdot: np.ndarray
) -> np.ndarray:
    """``mu + p = Jbar^T (C + g) - Lambda Jdot qdot``: the Coriolis and gravity terms of Eq. 3."""
    return Jbar.T @ bias_q - Lambda @ Jdot_qdot
