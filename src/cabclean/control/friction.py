"""Joint friction compensation (issue 31): a friction model fed forward, a momentum observer of
what the model lacks, or both, added to the joint torques of Eq. 7 with the bias forces.

The model is each joint's Coulomb friction, its sign smoothed over ``SMOOTHING_RAD_S``, and
viscous friction: ``tau_ff = c tanh(qdot_ref / v_s) + b qdot_ref``, at the joint rates of the
reference's own motion, not the measured ones: fed forward, it closes no loop that latency
could destabilise (at the measured rates, with RTDE's 2 ms each way, it stopped the patch at
first contact, the torques saturated).

The observer (``control.momentum``) follows the joint torques nothing else accounts for
(friction, what the model gets wrong). The torques known besides the applied ones are put in:
the contact's, ``J^T (-wrench)`` from the F/T estimate, so that ``r`` leaves the contact to the
force loops, and the friction model's, ``-tau_ff``, so that with both ``r`` is what the model
misses. The torque fed back is ``-r``.
"""

from __future__ import annotations

import numpy as np

from cabclean.control.momentum import MomentumObserver

SMOOTHING_RAD_S = 0.01  # the Coulomb term's tanh reaches 76 % of its torque at this joint rate


class FrictionCompensation:
    """The torques a step adds against joint friction: the model's, less the observer's."""

    def __init__(
        self, coulomb_nm: np.ndarray, viscous_nm_s: np.ndarray, observer_hz: float, dt_s: float,
        delay_steps: int = 0,
    ) -> None:  # fmt: skip
        """``coulomb_nm``, ``viscous_nm_s`` (n,): the model's friction per joint;
        ``observer_hz``: the observer's bandwidth (0: none); ``delay_steps``: the control
        steps from a torque sent to the torque applied, as the observer assumes them."""
        self.coulomb_nm = np.asarray(coulomb_nm, dtype=float)
        self.viscous_nm_s = np.asarray(viscous_nm_s, dtype=float)
        self.model = bool(self.coulomb_nm.any() or self.viscous_nm_s.any())
        self.observer = observer_hz > 0
        self._observer = MomentumObserver(self.coulomb_nm.size, observer_hz, dt_s, delay_steps)

    @property
    def active(self) -> bool:
        return self.model or self.observer

    def feedforward_nm(self, qdot_rad_s: np.ndarray) -> np.ndarray:
        """The model's torques that cancel the friction at the joint rates ``qdot_rad_s``."""
        return self.coulomb_nm * np.tanh(qdot_rad_s / SMOOTHING_RAD_S) + (
            self.viscous_nm_s * qdot_rad_s
        )

    def torque_nm(
        self, M: np.ndarray, bias_q: np.ndarray, qdot_rad_s: np.ndarray,
        qdot_ref_rad_s: np.ndarray, applied_tau_nm: np.ndarray, contact_tau_nm: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """The torques this step adds: the model's feed-forward at the reference's joint
        rates ``qdot_ref_rad_s`` less the observer's ``r``; ``contact_tau_nm`` the contact's
        torques on the joints now."""
        tau = self.feedforward_nm(qdot_ref_rad_s) if self.model else np.zeros(qdot_rad_s.size)
        if self.observer:
            tau -= self._observer(M, bias_q, qdot_rad_s, applied_tau_nm, contact_tau_nm - tau)
        return tau
