"""Joint-space and operational-space dynamics (Eq. 1-4) at a point fixed on the tool.

``J`` is the (6, n) Jacobian ``[linear; angular]`` of the operational point, so that
``[v; w] = J qdot``; its rows may be in world or in tool axes, and ``Lambda`` is then in the
same. The operational-space inertia is ``Lambda = (J M^-1 J^T)^-1`` (Eq. 3);
``Jbar = M^-1 J^T Lambda`` is the dynamically consistent inverse, and torques of the form
``(I - J^T Jbar^T) tau`` produce no acceleration of the operational point.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cabclean.control.frames import cross
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_mat, mat_vec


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
    null_T: np.ndarray  # (n, n) I - J^T Jbar^T; (0, 0) for a non-redundant arm, which has none


@kernel(args(VEC, MAT, MAT, VEC, VEC, VEC))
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
    J_tool = np.empty((6, n))
    J_tool[:3] = mat_mat(R_0N.T, J_0N[:3])
    J_tool[3:] = mat_mat(R_0N.T, J_0N[3:])
    x, y, z = p_N[0], p_N[1], p_N[2]
    for j in range(n):  # v_N + w x p_N, column by column
        wx, wy, wz = J_tool[3, j], J_tool[4, j], J_tool[5, j]
        J_tool[0, j] += wy * z - wz * y
        J_tool[1, j] += wz * x - wx * z
        J_tool[2, j] += wx * y - wy * x
    twist_tool = mat_vec(J_tool, qdot)
    Jdot_qdot_tool = np.empty(6)
    Jdot_qdot_tool[:3] = mat_vec(R_0N.T, Jdot_qdot_0N[:3])
    Jdot_qdot_tool[3:] = mat_vec(R_0N.T, Jdot_qdot_0N[3:])
    w = twist_tool[3:]
    Jdot_qdot_tool[:3] += cross(Jdot_qdot_tool[3:], p_N) + cross(w, cross(w, p_N))
    return PointKinematics(p_0N + mat_vec(R_0N, p_N), R_0N, J_tool, Jdot_qdot_tool, twist_tool)


@kernel(inline=True)
def task_dynamics(M: np.ndarray, J: np.ndarray, damping: float) -> TaskDynamics:
    """``Lambda``, ``Jbar`` and the null-space projector of Eq. 3.

    Near a singular configuration ``A = J M^-1 J^T`` loses rank and its inverse blows up; the
    inverse is damped along its small eigenvalues, ``s / (s^2 + damping)`` in place of ``1 / s``,
    which equals the exact inverse wherever ``s^2 >> damping``. As a matrix function that is
    ``(A^2 + damping I)^-1 A``: two Cholesky solves and no eigendecomposition.
    """
    Minv_JT = cholesky_solve(M, J.T, "the joint-space inertia is not positive definite")
    Lambda_inv = mat_mat(J, Minv_JT)
    damped = mat_mat(Lambda_inv, Lambda_inv)
    for i in range(6):
        damped[i, i] += damping
    Lambda = cholesky_solve(damped, Lambda_inv, "J M^-1 J^T is not a valid mobility")
    Jbar = mat_mat(Minv_JT, Lambda)
    n = M.shape[0]
    if n <= 6:  # no null space: nothing to project, and no n x n products every control step
        return TaskDynamics(Lambda, Jbar, np.zeros((0, 0)))
    null_T = np.eye(n) - mat_mat(J.T, Jbar.T)
    return TaskDynamics(Lambda, Jbar, null_T)


@kernel(inline=True)
def cholesky_solve(A: np.ndarray, B: np.ndarray, not_definite: str) -> np.ndarray:
    """``A^-1 B`` for a symmetric positive definite ``A`` (n, n) and ``B`` (n, m): ``A = L L^T``,
    then ``L Y = B`` and ``L^T X = Y``, all columns of a row at once (the inner loop runs along
    a row of ``X``); LinAlgError(``not_definite``) if ``A`` is not positive definite (or not a
    number)."""
    n, m = B.shape
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i != j:
                L[i, j] = s / L[j, j]
            elif s > 0.0:
                L[i, i] = math.sqrt(s)
            else:
                raise np.linalg.LinAlgError(not_definite)
    X = B.copy()
    for i in range(n):
        for k in range(i):
            for c in range(m):
                X[i, c] -= L[i, k] * X[k, c]
        for c in range(m):
            X[i, c] /= L[i, i]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            for c in range(m):
                X[i, c] -= L[k, i] * X[k, c]
        for c in range(m):
            X[i, c] /= L[i, i]
    return X


@kernel(args(MAT, VEC))
def least_norm_solution(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The least-norm ``x`` of ``J x = v`` for a ``J`` (m, n) of full row rank,
    ``J^T (J J^T)^-1 v``, by a Cholesky solve; LinAlgError where ``J J^T`` is not positive
    definite (a J that has lost rank)."""
    y = cholesky_solve(mat_mat(J, J.T), v.reshape((v.size, 1)), "J J^T is not positive definite")
    return mat_vec(J.T, y[:, 0])


def operational_bias(
    Jbar: np.ndarray, Lambda: np.ndarray, bias_q: np.ndarray, Jdot_qdot: np.ndarray
) -> np.ndarray:
    """``mu + p = Jbar^T (C + g) - Lambda Jdot qdot``: the Coriolis and gravity terms of Eq. 3."""
    return Jbar.T @ bias_q - Lambda @ Jdot_qdot
