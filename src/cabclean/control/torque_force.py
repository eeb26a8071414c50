"""A second estimate of the pad's normal force, from the joint torques (Eq. 1), against the F/T's.

The F/T sensor alone closes the force loop: a drift of its reading is held at the set point
while the true force climbs with it (seed 1, trials 518, 625, 727, 796 and 851 of the
1000-trial soak). The joint torques give an estimate that shares nothing with the sensor but
the arm: a momentum observer's (``control.momentum``) external torques, less the friction
model's torques at the measured rates, are the contact's, ``tau_ext = J^T (-w)``; the wrench
``w`` the pad applies about S in tool axes is their least-squares solution through
``J_tool^T`` (its pseudo-inverse), and its z the normal force. Their difference to the sensed
force, low-passed, holds still while both see the same force: a static model error, an untold
payload and the friction the model misses stay in it as an offset, which the supervisor takes
when the contact has settled; a drift of the sensor moves it at the drift's rate.
"""

from __future__ import annotations

import math

import numpy as np

from cabclean.control.friction import FrictionCompensation
from cabclean.control.momentum import MomentumObserver
from cabclean.control.sensing import LowPass

OBSERVER_HZ = 20.0  # the observer's bandwidth: it follows a contact's force within 0.05 s
SETTLE_S = 1.0  # the difference's mean over this first stretch of a sweep is its settled value
PARTING_HZ = 0.2  # the difference's low-pass after it: a drift is slow, friction's jumps are not


class TorqueForce:
    """The normal force the joint torques imply, and its difference to the sensed one, one
    control step a call."""

    def __init__(
        self, n_joints: int, friction: FrictionCompensation, dt_s: float, delay_steps: int = 0
    ) -> None:
        """``friction``: the controller's friction model, whose torques at the measured rates
        are known; ``delay_steps``: the actuation delay the observer assumes (as the
        controller's own, ``control.disturbance_observer_delay_s``)."""
        self.friction = friction
        self._observer = MomentumObserver(n_joints, OBSERVER_HZ, dt_s, delay_steps)
        self.force_n = 0.0  # the normal force from the torques, tool z

    def __call__(
        self, M: np.ndarray, bias_q: np.ndarray, qdot_rad_s: np.ndarray,
        applied_tau_nm: np.ndarray, J_tool: np.ndarray, sensed_n: float,
    ) -> float:  # fmt: skip
        """One step at the state now (``M``, ``bias_q`` = C qdot + g of Eq. 1, ``qdot``):
        ``applied_tau_nm`` the torques sent the step before, ``J_tool`` (6, n) S's Jacobian in
        tool axes, ``sensed_n`` the F/T estimate's normal force; the torques' force less it."""
        known_nm = (
            -self.friction.feedforward_nm(qdot_rad_s)
            if self.friction.model
            else np.zeros(qdot_rad_s.size)
        )  # the friction the model expects, opposing the motion
        external_nm = self._observer(M, bias_q, qdot_rad_s, applied_tau_nm, known_nm)
        # J^T's pseudo-inverse, (J J^T)^-1 J, of a Jacobian of full row rank (6 or 7 joints)
        wrench_S = np.linalg.solve(J_tool @ J_tool.T, J_tool @ -external_nm)
        self.force_n = float(wrench_S[2])
        return self.force_n - sensed_n


class ForceAgreement:
    """How far the difference of the two normal forces has moved, in one sweep, from its
    settled value: its mean over the sweep's first ``SETTLE_S``, then the difference low-passed
    at ``PARTING_HZ`` (from rest on that mean) less it."""

    def __init__(self, dt_s: float) -> None:
        self._low_pass = LowPass(PARTING_HZ, dt_s, 1)
        self._settle_steps = max(round(SETTLE_S / dt_s), 1)
        self._differences_n: list[float] = []
        self.settled_n = math.nan  # the settled difference (NaN: settling)

    def __call__(self, difference_n: float) -> float:
        """The parting after this step's ``difference_n`` (NaN while settling)."""
        if len(self._differences_n) < self._settle_steps:
            self._differences_n.append(difference_n)
            if len(self._differences_n) < self._settle_steps:
                return math.nan
            self.settled_n = float(np.mean(self._differences_n))
            self._low_pass.prime(np.array([self.settled_n]))
            return 0.0
        return float(self._low_pass(np.array([difference_n]))[0]) - self.settled_n
