"""The terms of Eq. 1 read from a MuJoCo model of the arm: M, C + g, the flange's pose, Jacobian
and bias acceleration.

The simulated world (``sim.arm.MujocoArm``) reads them from the cell it steps; the robot's own
model (``arm.model.MujocoArmModel``) from the arm and tool alone, at a state a driver reports.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cabclean.arm.mjcf import ArmIndex
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.robot import ArmDynamics


def address_block(addresses: np.ndarray) -> slice | np.ndarray:
    """A slice when the addresses are contiguous (cheaper to index with), else the addresses."""
    first = int(addresses[0])
    contiguous = bool(np.all(np.diff(addresses) == 1))
    return slice(first, first + len(addresses)) if contiguous else addresses


class MujocoDynamics:
    """The arm's terms of Eq. 1 at the state held in ``data``.

    Call ``dynamics()`` once the state's positions and velocities are propagated (between
    ``mj_step1`` and ``mj_step2`` in a simulation, after ``mj_forward`` on a model alone).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: ArmIndex) -> None:
        self.model = model
        self.data = data
        self.index = index
        self._M_full = np.zeros((model.nv, model.nv))
        self._jac = np.zeros((6, model.nv))
        self._jac_dot = np.zeros((6, model.nv))
        # Views of the buffers read every step, made once: MjData's arrays never move, and
        # each attribute access would make a new view.
        site = index.flange_site
        self._jac_rows = (self._jac[:3], self._jac[3:], self._jac_dot[:3], self._jac_dot[3:])
        self._qvel = data.qvel
        self._qfrc_bias = data.qfrc_bias
        self._site_xpos, self._site_xmat = data.site_xpos[site], data.site_xmat[site]
        self._site_body = int(model.site_bodyid[site])
        self._dofs = np.ascontiguousarray(index.dof_adr, dtype=np.int64)

    def dynamics(self) -> ArmDynamics:
        m, d = self.model, self.data
        jacp, jacr, jacp_dot, jacr_dot = self._jac_rows
        mujoco.mj_fullM(m, d, self._M_full)
        mujoco.mj_jacSite(m, d, jacp, jacr, self.index.flange_site)
        mujoco.mj_jacDot(m, d, jacp_dot, jacr_dot, self._site_xpos, self._site_body)
        M, bias_q, R_0N, J_0N, Jdot_qdot_0N = arm_terms(
            self._M_full, self._jac, self._jac_dot, self._qvel, self._qfrc_bias,
            self._site_xmat, self._dofs,
        )  # fmt: skip
        return ArmDynamics(M, bias_q, self._site_xpos.copy(), R_0N, J_0N, Jdot_qdot_0N)


@kernel(args(MAT, MAT, MAT, VEC, VEC, VEC, "int64[::1]"))
def arm_terms(
    M_full: np.ndarray, jac: np.ndarray, jac_dot: np.ndarray, qvel: np.ndarray,
    qfrc_bias: np.ndarray, site_xmat: np.ndarray, dofs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The arm's own rows and columns of the model's terms (``dofs``): M, C + g, the flange's
    orientation (from its row-major ``site_xmat``), its Jacobian and its ``Jdot qdot``."""
    n = dofs.size
    M = np.empty((n, n))
    J = np.empty((6, n))
    Jdot_qdot = np.zeros(6)
    bias_q = np.empty(n)
    for a in range(n):
        i = dofs[a]
        bias_q[a] = qfrc_bias[i]
        for b in range(n):
            M[a, b] = M_full[i, dofs[b]]
        for r in range(6):
            J[r, a] = jac[r, i]
            Jdot_qdot[r] += jac_dot[r, i] * qvel[i]
    return M, bias_q, site_xmat.reshape(3, 3).copy(), J, Jdot_qdot
