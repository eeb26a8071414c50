"""A generalised-momentum observer of the joint torques the model of Eq. 1 does not explain.

The observer of De Luca and Mattone (ICRA 2003) on ``p = M qdot``, whose rate is
``tau + tau_known + C^T qdot - g + tau_ext``, with ``C^T qdot - g = Mdot qdot - (C qdot + g)``:

    r_k = K (p_k - p_0 - sum_j (tau_j + tau_known_j + Mdot_j qdot_j - bias_j + r_j) dt)

``r`` follows ``tau_ext`` (a contact, friction, what the model gets wrong) through a first-order
lag of bandwidth ``K / 2 pi``, from the commanded torques and the measured rates alone: no
acceleration is differentiated. ``Mdot`` is taken from the change of ``M`` over the step. Behind
a link with latency the torque that moved the arm over a step is one sent earlier; the observer
takes the one sent ``delay_steps`` before the last (else it would see each change of the
command as a disturbance).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class MomentumObserver:
    """``r``, the joint torques nothing known accounts for, one step a call."""

    def __init__(self, n_joints: int, bandwidth_hz: float, dt_s: float, delay_steps: int = 0):
        """``bandwidth_hz``: the lag's; ``delay_steps``: the control steps from a torque sent
        to the torque applied, as the observer assumes them."""
        self.gain = 2.0 * math.pi * bandwidth_hz
        self.dt_s = dt_s
        self._momentum_0: np.ndarray | None = None  # p at the observer's start
        self._integral = np.zeros(n_joints)
        self._known = np.zeros(n_joints)  # the last step's known torques on p, applied aside
        self._M_before = np.zeros((n_joints, n_joints))
        self.residual_nm = np.zeros(n_joints)  # r
        self._sent: deque[np.ndarray] = deque(maxlen=delay_steps + 1)  # the last torques sent

    def __call__(
        self, M: np.ndarray, bias_q: np.ndarray, qdot_rad_s: np.ndarray,
        applied_tau_nm: np.ndarray, known_tau_nm: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """One step at the state now (``M``, ``bias_q`` = C qdot + g, ``qdot``):
        ``applied_tau_nm`` the torques sent the step before, ``known_tau_nm`` the other
        torques known on the joints now; returns ``r``."""
        momentum = M @ qdot_rad_s
        self._sent.append(applied_tau_nm.copy())
        applied_tau_nm = self._sent[0]  # the one sent delay_steps before the last
        if self._momentum_0 is None:
            self._momentum_0 = momentum
            self._M_before = M.copy()
        else:
            self._integral += (applied_tau_nm + self._known + self.residual_nm) * self.dt_s
        Mdot_qdot = (M - self._M_before) @ qdot_rad_s / self.dt_s
        self._M_before = M.copy()
        self._known = known_tau_nm + Mdot_qdot - bias_q
        self.residual_nm = self.gain * (momentum - self._momentum_0 - self._integral)
        return self.residual_nm
