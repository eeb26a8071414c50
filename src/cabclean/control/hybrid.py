"""Simultaneous force and motion control in operational space (Eq. 5-7, 14-15, Fig. 2).

The operational point is the contact frame S, and the law runs in tool axes, where the
selection of Eq. 15 is a constant diagonal ``Sigma``: motion along tool x, y and about tool z;
force along tool z, and the moments about tool x, y driven to zero, which keeps the pad flat on
the surface. Each tool axis has one PID loop of Fig. 2, on motion or on force as ``Sigma`` says.
With ``J``, ``Lambda`` and the accelerations in tool axes, Eq. 7 in the form docs/design.md gives is

    tau = J^T Lambda (Sigma a_m + (I - Sigma) a_f - Jdot qdot) + J^T Sf_d + (C + g)
          + (I - J^T Jbar^T) tau_posture,    Sf_d = [0, 0, F_d, 0, 0, 0]

which equals the world-frame form with ``Omega = T Sigma T^T`` (Eq. 14, ``motion_selection``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cabclean.config import ControlConfig, per_joint
from cabclean.control.friction import FrictionCompensation
from cabclean.control.opspace import (
    PointKinematics,
    least_norm_solution,
    offset_point,
    task_dynamics,
)
from cabclean.control.tool import ToolModel
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_mat, mat_vec
from cabclean.robot import ArmDynamics, RobotState

SIGMA_FORCE_MOTION = np.diag([1.0, 1.0, 0.0])  # Eq. 15: motion along tool x, y
SIGMA_MOMENT_MOTION = np.diag([0.0, 0.0, 1.0])  # Eq. 15: motion about tool z
SIGMA_MOTION = np.concatenate([np.diag(SIGMA_FORCE_MOTION), np.diag(SIGMA_MOMENT_MOTION)])
FORCE_AXIS = 2  # tool z: the normal force's loop; 3:5, about tool x and y, the moments'
# A learned surface is fed forward in full while the running RMS angle between its normal and
# the tool axis (over about MAP_AGREEMENT_S) stays under MAP_AGREES_RAD, and not at all over
# MAP_DISAGREES_RAD. On the default patch its own map stays within 0.94 deg; the map of another
# surface (a plane for the cab, the cab for a plane) reaches 9-21 deg.
MAP_AGREEMENT_S = 0.3
MAP_AGREES_RAD = math.radians(2.0)
MAP_DISAGREES_RAD = math.radians(4.0)
JOINT_KP = 400.0  # 1/s^2: a joint-space move's position loop (20 rad/s, critically damped) ...
JOINT_KD = 40.0  # 1/s: ... and its rate loop


def motion_selection(R_0N: np.ndarray) -> np.ndarray:
    """``Omega`` of Eq. 14 in the world frame: ``blockdiag(R Sigma_F R^T, R Sigma_M R^T)``."""
    Omega = np.zeros((6, 6))
    Omega[:3, :3] = R_0N @ SIGMA_FORCE_MOTION @ R_0N.T
    Omega[3:, 3:] = R_0N @ SIGMA_MOMENT_MOTION @ R_0N.T
    return Omega


@kernel(inline=True)
def rotation_error(R_desired: np.ndarray, R_actual: np.ndarray) -> np.ndarray:
    """Rotation vector taking ``R_actual`` to ``R_desired``, in ``R_actual``'s own axes.

    That of ``R = R_actual^T R_desired``, through its unit quaternion (no Euler angles), taken
    from the largest of its four squares so that it stays exact up to and including half a
    turn. In world axes it is ``R_actual @`` this.
    """
    R = mat_mat(R_actual.T, R_desired)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    squares = np.array([1.0 + trace, 1.0 + 2.0 * R[0, 0] - trace, 1.0 + 2.0 * R[1, 1] - trace,
                        1.0 + 2.0 * R[2, 2] - trace])  # 4 w^2, 4 x^2, 4 y^2, 4 z^2  # fmt: skip
    largest = np.argmax(squares)
    root = 2.0 * math.sqrt(squares[largest])  # 4 of that component
    differences = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 4 w v
    sums = np.array([R[2, 1] + R[1, 2], R[0, 2] + R[2, 0], R[1, 0] + R[0, 1]])  # 4 yz, 4 zx, 4 xy
    if largest == 0:
        w, v = 0.25 * root, differences / root
    else:
        i = largest - 1
        w, v = differences[i] / root, np.empty(3)
        v[i] = 0.25 * root
        v[(i + 1) % 3] = sums[(i + 2) % 3] / root
        v[(i + 2) % 3] = sums[(i + 1) % 3] / root
    if w < 0.0:  # the short way round: the quaternion with w >= 0
        w, v = -w, -v
    sin_half = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if sin_half < 1e-300:
        return np.zeros(3)
    return v * (2.0 * math.atan2(sin_half, w) / sin_half)


class AxisGains(NamedTuple):
    """The PID loops of Fig. 2, one per tool axis ``[x, y, z, rx, ry, rz]``.

    Units per axis: on motion axes accelerations per m or rad of error; on the force axis m/s^2
    per N, on the moment axes rad/s^2 per N m; ``kd`` always damps the axis's own rate.
    """

    kp: np.ndarray  # (6,)
    ki_dt: np.ndarray  # (6,) the integral gain times the control step
    kd: np.ndarray  # (6,)
    integral_limit: np.ndarray  # (6,) anti-windup clamp, in the units of the acceleration

    @classmethod
    def motion(cls, g: ControlConfig, dt_s: float) -> AxisGains:
        """Pure 6-D motion control of S (free space)."""
        return cls(
            np.array([g.position_kp] * 3 + [g.orientation_kp] * 3),
            np.array([g.position_ki] * 3 + [0.0] * 3) * dt_s,
            np.array([g.position_kd] * 3 + [g.orientation_kd] * 3),
            np.array([g.position_integral_limit_m_s2] * 3 + [0.0] * 3),
        )

    @classmethod
    def hybrid(cls, g: ControlConfig, dt_s: float) -> AxisGains:
        """Motion loops on the axes ``Sigma`` (Eq. 15) gives to motion, force loops elsewhere.

        Each loop is linear in its own error, so ``Sigma a_m + (I - Sigma) a_f`` is the same
        selection applied to the gains.
        """
        motion = cls.motion(g, dt_s)
        force = cls(
            np.array([0.0, 0.0, g.force_kp, g.moment_kp, g.moment_kp, 0.0]),
            np.array([0.0, 0.0, g.force_ki, g.moment_ki, g.moment_ki, 0.0]) * dt_s,
            np.array([0.0, 0.0, g.force_kd, g.moment_kd, g.moment_kd, 0.0]),
            np.array(
                [0.0, 0.0, g.force_integral_limit_m_s2]
                + [g.moment_integral_limit_rad_s2] * 2 + [0.0]
            ),
        )  # fmt: skip
        return cls(
            *(
                SIGMA_MOTION * of_motion + (1.0 - SIGMA_MOTION) * of_force
                for of_motion, of_force in zip(motion, force, strict=True)
            )
        )


class SurfaceMotion(NamedTuple):
    """How the surface under the pad turns as the reference sweeps it, in the world frame.

    The learned surface's normal under the pad, its angular velocity and acceleration, from a
    touch map (``planning.learned_surface``), with ``weight`` in [0, 1]: how well the map knows
    it there. The hybrid law feeds the turn forward on the moment axes (about tool x and y) and
    turns the pad towards the learned normal with ``control.learned_normal_kp``, so its moment
    loops correct only what the map got wrong.
    """

    w_0: np.ndarray  # (3,) rad/s
    alpha_0: np.ndarray  # (3,) rad/s^2
    normal_0: np.ndarray  # (3,) unit, into the surface
    weight: float


class MotionTarget(NamedTuple):
    """Desired state of S in the world frame; ``surface``: the surface's motion, if learned."""

    p_0: np.ndarray  # (3,) m
    v_0: np.ndarray  # (3,) m/s
    a_0: np.ndarray  # (3,) m/s^2
    R_0: np.ndarray  # (3, 3)
    surface: SurfaceMotion | None = None


class ControlOutput(NamedTuple):
    tau_nm: np.ndarray  # (n,) commanded and saturated joint torques
    saturated: bool  # some joint hit its torque limit


class HybridLawState(NamedTuple):
    """The hybrid law's gains and states at one load, for a compiled step that runs
    ``hybrid_law`` on them (``sim.fast_sweep``): the arrays are the controller's own, which the
    step advances in place."""

    p_NS: np.ndarray  # (3,) S on the flange at the load
    gains: AxisGains  # the hybrid law's loops
    integral: np.ndarray  # (6,) their integral terms, tool axes
    saturated: bool  # the last step's torques hit a limit
    position_kd: float
    singular_damping: float
    posture_q_rad: np.ndarray
    posture_kp: float
    posture_kd: float
    torque_limit_nm: np.ndarray
    last_tau_nm: np.ndarray  # (n,) the last step's torques, clipped


class HybridController:
    """PID loops of Fig. 2 on position, orientation and force, and the inverse dynamics of Eq. 7."""

    def __init__(
        self,
        gains: ControlConfig,
        tool: ToolModel,
        torque_limit_nm: np.ndarray,
        posture_q_rad: np.ndarray,
        dt_s: float,
    ) -> None:
        self.gains = gains
        self.tool = tool
        self.torque_limit_nm = np.asarray(torque_limit_nm, dtype=float)
        self.posture_q_rad = np.asarray(posture_q_rad, dtype=float)
        self._motion_gains = AxisGains.motion(gains, dt_s)
        self._hybrid_gains = AxisGains.hybrid(gains, dt_s)
        self._dt_s = dt_s
        self._gain_share = 1.0  # the force and moment loops' kp and ki at this share of theirs
        self._integral = np.zeros(6)  # the loops' integral terms, tool axes
        self._learned_trust_rad = math.radians(gains.learned_normal_trust_deg)
        self._map_disagreement_rad2 = 0.0  # running mean square angle, learned normal to z
        self._map_agreement_rate = dt_s / MAP_AGREEMENT_S
        self._was_saturated = False
        self.motion_scale = 1.0  # the last step's fraction of the motion axes' torques kept
        self.last_tau_nm = np.zeros(self.torque_limit_nm.size)  # the last step's, clipped
        n = self.torque_limit_nm.size
        self.friction = FrictionCompensation(
            np.array(per_joint(gains.friction_comp_nm, n, "control.friction_comp_nm")),
            np.array(
                per_joint(gains.friction_viscous_comp_nm_s, n, "control.friction_viscous_comp_nm_s")
            ),
            gains.disturbance_observer_hz, dt_s, round(gains.disturbance_observer_delay_s / dt_s),
        )  # fmt: skip
        self._p_NS_at = (math.nan, np.zeros(3))  # (load, S on the flange there): loads hold long
        self._dt_s = dt_s
        self._last_set_n: float | None = None  # the last hybrid step's set point (None: motion)
        # N m/rad: a held tilt's error as a moment, so the moment loops drive it as the
        # orientation loop of a free move drives its own (``held_tilt_wrench``)
        self._tilt_stiffness = gains.orientation_kp / gains.moment_kp if gains.moment_kp else 0.0

    def _share_gains(self, share: float) -> None:
        """The hybrid law's force and moment loops at ``share`` of their kp and ki, from now
        (the compiled sweep's too, through ``sweep_state``)."""
        whole = AxisGains.hybrid(self.gains, self._dt_s)
        axes = SIGMA_MOTION + (1.0 - SIGMA_MOTION) * share
        self._hybrid_gains = whole._replace(kp=whole.kp * axes, ki_dt=whole.ki_dt * axes)
        self._gain_share = share

    @property
    def saturated(self) -> bool:
        """Whether the last step's torques hit a limit."""
        return self._was_saturated

    def note_saturated(self, applied_tau_nm: np.ndarray) -> None:
        """The robot clipped the last step's torques further (a driver's own limit) to
        ``applied_tau_nm``: the next step counts them as saturated, for the supervisor (whose
        stop quotes them) and the integrators' anti-windup."""
        self._was_saturated = True
        self.last_tau_nm[:] = applied_tau_nm

    def steady_step(self, force_n: float) -> HybridLawState | None:
        """The state the next step's law runs on if S stays where it was, at the load
        ``force_n``, and no friction is compensated nor the torques prioritised (the compiled
        sweep has neither), else None."""
        if force_n != self._p_NS_at[0] or self.friction.active or self.gains.torque_priority:
            return None
        return self.sweep_state()

    def sweep_state(self, motion: bool = False) -> HybridLawState:
        """The state of ``steady_step`` whatever the next step, for compiling the kernel that
        runs on it ahead of a run; ``motion``: with the pure motion law's gains."""
        g = self.gains
        return HybridLawState(
            self._p_NS_at[1], self._motion_gains if motion else self._hybrid_gains,
            self._integral, self._was_saturated, g.position_kd, g.singular_damping,
            self.posture_q_rad, g.posture_kp, g.posture_kd, self.torque_limit_nm,
            self.last_tau_nm,
        )  # fmt: skip

    def steady_law(self, motion: bool) -> HybridLawState | None:
        """``sweep_state`` of the pure motion law (``motion``: a free move, an approach, a
        lift-off) or of the hybrid law at its whole gains, at any load, if no friction is
        compensated, the torques are not prioritised and the motion axes' were not scaled
        down; else None (a compiled step that changes the load takes S from
        ``contact_point_at``)."""
        if self.friction.active or self.gains.torque_priority or self.motion_scale < 1.0:
            return None
        if not motion and self._gain_share != 1.0:
            return None
        return self.sweep_state(motion)

    @property
    def contact_point(self) -> tuple[float, np.ndarray]:
        """The load of the last step's kinematics and S on the flange there."""
        return self._p_NS_at

    def contact_point_at(self, force_n: float) -> tuple[float, np.ndarray]:
        """The load ``force_n`` and S on the flange there: those held if it is theirs (as
        ``contact_kinematics`` finds them)."""
        return self._p_NS_at if force_n == self._p_NS_at[0] else (force_n, self.tool.p_NS(force_n))

    def loaded(self, contact_point: tuple[float, np.ndarray]) -> None:
        """Steps were taken elsewhere (a compiled step), the last's S at ``contact_point``."""
        self._p_NS_at = contact_point

    def steady_steps_taken(self, saturated: bool) -> None:
        """Steady steps ran the hybrid law on ``steady_step``'s arrays; the last one's torques
        hit a limit if ``saturated``."""
        self._was_saturated = saturated

    def reset_integrators(self) -> None:
        """Start the loops afresh: their integrals, and the learned surface's agreement."""
        self._integral[:] = 0.0
        self._map_disagreement_rad2 = 0.0

    def joint_torque(
        self, state: RobotState, dyn: ArmDynamics, q_rad: np.ndarray, qdot_rad_s: np.ndarray,
        qddot_rad_s2: np.ndarray,
    ) -> ControlOutput:  # fmt: skip
        """Joint torques following a joint-space reference (a reconfiguration move): Eq. 1 with
        the reference's acceleration and PD loops on every joint (``JOINT_KP``, ``JOINT_KD``),
        ``tau = M (qdd_ref + kp (q_ref - q) + kd (qd_ref - qd)) + C + g``, clipped. The
        operational-space loops start afresh after it; a redundant arm's posture target
        becomes the reference's (the new branch's posture)."""
        accel = (
            qddot_rad_s2 + JOINT_KP * (q_rad - state.q_rad)
            + JOINT_KD * (qdot_rad_s - state.qdot_rad_s)
        )  # fmt: skip
        tau = dyn.M @ accel + dyn.bias_q
        saturated = bool(np.any(np.abs(tau) > self.torque_limit_nm))
        tau = np.clip(tau, -self.torque_limit_nm, self.torque_limit_nm)
        self.reset_integrators()
        self.posture_q_rad = np.array(q_rad, dtype=float)
        self._was_saturated, self.motion_scale = saturated, 1.0
        self.last_tau_nm[:] = tau
        return ControlOutput(tau, saturated)

    def contact_kinematics(
        self, state: RobotState, dyn: ArmDynamics, force_n: float
    ) -> PointKinematics:
        """Kinematics of S on the pad loaded with ``force_n``."""
        if force_n != self._p_NS_at[0]:
            self._p_NS_at = (force_n, self.tool.p_NS(force_n))
        return offset_point(
            dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, state.qdot_rad_s, self._p_NS_at[1]
        )

    def torque(
        self,
        state: RobotState,
        dyn: ArmDynamics,
        kin: PointKinematics,
        target: MotionTarget,
        wrench_S: np.ndarray | None,
        force_n: float,
        contact_S: np.ndarray | None = None,
        gain_share: float = 1.0,
        tilt_held: bool = False,
    ) -> ControlOutput:
        """Joint torques for one control step, S's kinematics ``kin`` given.

        With ``wrench_S`` (the measured wrench the pad applies about S, tool axes) the law is
        hybrid with the normal force set point ``force_n``; with None it is pure 6-D motion
        control of S. The friction compensation (``control.friction``) adds to the bias
        forces; its observer takes the contact's torques from ``contact_S``, the unfiltered
        wrench the pad applies about S (none: no contact). ``gain_share``: the force and moment
        loops' kp and ki at this share of theirs (a first contact's, ``planning.first_contact``).
        ``tilt_held``: the moment loops hold the tool's tilt at ``target.R_0`` (a gap crossed,
        ``planning.gap_feel``), through ``held_tilt_wrench``.
        """
        hybrid = wrench_S is not None
        if wrench_S is not None and tilt_held:
            wrench_S = held_tilt_wrench(wrench_S, target.R_0, kin.R_0, self._tilt_stiffness)
        bias_q = dyn.bias_q
        if self.friction.active:
            contact_tau_nm = (
                np.zeros(bias_q.size) if contact_S is None else -(kin.J_tool.T @ contact_S)
            )
            rates = _reference_joint_rates(
                kin, target, hybrid, self._force_axis_rate_m_s(force_n, wrench_S)
            )
            bias_q = bias_q + self.friction.torque_nm(
                dyn.M, dyn.bias_q, state.qdot_rad_s, rates, self.last_tau_nm, contact_tau_nm
            )
        if gain_share != self._gain_share:
            self._share_gains(gain_share)
        gains = self._hybrid_gains if hybrid else self._motion_gains
        if self.motion_scale < 1.0:  # anti-windup: the motion axes' torques were scaled down
            gains = gains._replace(ki_dt=gains.ki_dt * (1.0 - SIGMA_MOTION) if hybrid else _NONE)
        moment_ff = (
            self._moment_feedforward(target.surface, kin.R_0)
            if hybrid and target.surface is not None
            else _NO_MOMENT_FEEDFORWARD
        )
        g = self.gains
        tau, self._was_saturated, self.motion_scale = hybrid_law(
            kin.p_0, kin.R_0, kin.J_tool, kin.Jdot_qdot_tool, kin.twist_tool, dyn.M, bias_q,
            state.q_rad, state.qdot_rad_s, target.p_0, target.v_0, target.a_0, target.R_0,
            hybrid, _NO_WRENCH if wrench_S is None else wrench_S, force_n, moment_ff,
            *gains, self._integral, not self._was_saturated, g.position_kd, g.singular_damping,
            self.posture_q_rad, g.posture_kp, g.posture_kd, self.torque_limit_nm,
            g.torque_priority,
        )  # fmt: skip
        self.last_tau_nm[:] = tau
        return ControlOutput(tau, self._was_saturated)

    def _force_axis_rate_m_s(self, force_n: float, wrench_S: np.ndarray | None) -> float:
        """The force axis's rate along tool z for the friction feed-forward
        (``control.friction_force_axis``): the rate at which the set point's change since the
        last hybrid step squashes the pad, ``dF/dt / k`` (0 on the first), and with ``loop``
        the rate at which the force loop's damping would balance its proportional drive,
        ``kp (F_d - F) / kd``; 0 with ``none`` or out of contact (``wrench_S`` None)."""
        mode = self.gains.friction_force_axis
        last_n, self._last_set_n = self._last_set_n, (None if wrench_S is None else force_n)
        if mode == "none" or wrench_S is None:
            return 0.0
        rate_m_s = 0.0
        if last_n is not None:
            rate_m_s = (force_n - last_n) / (self._dt_s * self.tool.pad_stiffness_n_m)
        g = self._hybrid_gains
        if mode == "loop" and g.kd[FORCE_AXIS] > 0.0:
            error_n = force_n - float(wrench_S[FORCE_AXIS])
            rate_m_s += g.kp[FORCE_AXIS] * error_n / g.kd[FORCE_AXIS]
        return rate_m_s

    def _moment_feedforward(self, surface: SurfaceMotion, R_0S: np.ndarray) -> np.ndarray:
        """About tool x and y: ``alpha + kd w`` of the surface's turn, what the moment axes need
        to follow it with no moment error, and a turn of the tool axis towards the learned
        normal. All of it is scaled by the map's weight and by how near its normal is to the
        tool axis, now (fully trusted along it, not at all ``control.learned_normal_trust_deg``
        off it) and over the last moments (``MAP_AGREES_RAD``): a map of another surface is not
        followed, and the law is the moment loop's alone."""
        g = self.gains
        nx, ny, nz = (surface.normal_0 @ R_0S).tolist()  # z x N in tool axes: (-ny, nx, 0)
        off_rad = math.acos(min(max(nz, -1.0), 1.0))
        if surface.weight > 0.5:  # where the map knows the surface
            mean_rad2 = self._map_disagreement_rad2
            self._map_disagreement_rad2 += self._map_agreement_rate * (off_rad**2 - mean_rad2)
        disagreement_rad = math.sqrt(self._map_disagreement_rad2)
        agreement = (MAP_DISAGREES_RAD - disagreement_rad) / (MAP_DISAGREES_RAD - MAP_AGREES_RAD)
        trust = (
            surface.weight * max(1.0 - off_rad / self._learned_trust_rad, 0.0)
            * min(max(agreement, 0.0), 1.0)
        )  # fmt: skip
        turn = (surface.alpha_0 + g.moment_kd * surface.w_0) @ R_0S[:, :2]
        turn[0] -= g.learned_normal_kp * ny
        turn[1] += g.learned_normal_kp * nx
        return trust * turn


def _reference_joint_rates(
    kin: PointKinematics, target: MotionTarget, hybrid: bool, force_axis_m_s: float = 0.0
) -> np.ndarray:
    """The joint rates that move S at the target's velocity on its motion axes (all three
    linear ones in free motion, tool x and y in contact, and ``force_axis_m_s`` along tool z),
    turning it not: the least-norm solution of ``J_tool qdot = v`` (``least_norm_solution``;
    NumPy's SVD least squares where J has lost rank)."""
    twist_tool = np.zeros(6)
    twist_tool[:3] = kin.R_0.T @ target.v_0
    if hybrid:
        twist_tool[FORCE_AXIS] = force_axis_m_s
    try:
        return least_norm_solution(kin.J_tool, twist_tool)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(kin.J_tool, twist_tool, rcond=None)[0]


_NO_WRENCH = np.zeros(6)  # the pure motion law reads no wrench
_NONE = np.zeros(6)  # no axis integrates
_NO_MOMENT_FEEDFORWARD = np.zeros(2)


_LAW_ARGS = args(
    VEC, MAT, MAT, VEC, VEC,  # S's kinematics
    MAT, VEC, VEC, VEC,  # the arm's M, C + g, q, qdot
    VEC, VEC, VEC, MAT,  # the target
    "boolean", VEC, "float64", VEC,  # the law, the wrench, the set point, the feed-forward
    VEC, VEC, VEC, VEC, VEC, "boolean",  # the loops' gains, their integral, whether it grows
    "float64", "float64", VEC, "float64", "float64", VEC,  # damping, posture, torque limit
    "boolean",  # the prioritised torque
)  # fmt: skip


@kernel(_LAW_ARGS)
def hybrid_law(
    p_0S: np.ndarray, R_0S: np.ndarray, J_tool: np.ndarray, Jdot_qdot_tool: np.ndarray,
    twist_tool: np.ndarray, M: np.ndarray, bias_q: np.ndarray, q_rad: np.ndarray,
    qdot_rad_s: np.ndarray, target_p_0: np.ndarray, target_v_0: np.ndarray,
    target_a_0: np.ndarray, target_R_0: np.ndarray, hybrid: bool, wrench_S: np.ndarray,
    force_n: float, moment_feedforward: np.ndarray, kp: np.ndarray, ki_dt: np.ndarray,
    kd: np.ndarray, integral_limit: np.ndarray, integral: np.ndarray, integrate: bool,
    position_kd: float, singular_damping: float, posture_q_rad: np.ndarray, posture_kp: float,
    posture_kd: float, torque_limit_nm: np.ndarray, prioritise: bool,
) -> tuple[np.ndarray, bool, float]:  # fmt: skip
    """Eq. 7 in tool axes (the module's docstring), saturated: the torques, whether they hit a
    limit, and the fraction of the motion axes' part kept (``prioritised_torque`` when
    ``prioritise``; else 1 and the torques clipped joint by joint). ``integral`` (tool axes) is
    updated in place, when ``integrate``. (At most 30 arguments: CPython passes more to a call
    as one tuple, which Numba cannot inline.)"""
    error = np.empty(6)  # per tool axis: m, rad, or N and N m on the force axes
    error[:3] = mat_vec(R_0S.T, target_p_0 - p_0S)  # the position error in tool axes
    error[3:] = rotation_error(target_R_0, R_0S)
    accel = np.zeros(6)  # the reference's own motion fed forward, a_ref + kd v_ref
    accel[:3] = mat_vec(R_0S.T, target_a_0 + position_kd * target_v_0)
    if hybrid:
        error[FORCE_AXIS] = force_n - wrench_S[FORCE_AXIS]
        error[3:5] = -wrench_S[3:5]  # the moment axes
        accel *= SIGMA_MOTION  # the reference drives the motion axes only
        accel[3:5] += moment_feedforward
    for axis in range(6):  # the PID loops of Fig. 2
        if integrate:  # anti-windup: no integration while a torque is saturated
            grown = integral[axis] + ki_dt[axis] * error[axis]
            limit = integral_limit[axis]
            integral[axis] = np.minimum(np.maximum(grown, -limit), limit)
        accel[axis] += kp[axis] * error[axis] - kd[axis] * twist_tool[axis] + integral[axis]

    task = task_dynamics(M, J_tool, singular_damping)
    tau = mat_vec(J_tool.T, mat_vec(task.Lambda, accel - Jdot_qdot_tool)) + bias_q
    if hybrid:
        tau += force_n * J_tool[FORCE_AXIS]  # J^T Sf_d, Eq. 13: the set point along tool z
    tau_posture = np.zeros(tau.size)
    if task.null_T.size > 0:  # a redundant arm holds its posture in the null space
        posture_accel = posture_kp * (posture_q_rad - q_rad) - posture_kd * qdot_rad_s
        tau_posture = mat_vec(task.null_T, mat_vec(M, posture_accel))
        tau += tau_posture
    motion_scale = 1.0
    if prioritise and not within_limits(tau, torque_limit_nm):
        motion_axes = accel * SIGMA_MOTION if hybrid else accel
        tau_motion = mat_vec(J_tool.T, mat_vec(task.Lambda, motion_axes))
        tau_kept = tau - tau_motion - tau_posture
        tau, motion_scale = prioritised_torque(tau_kept, tau_motion, tau_posture, torque_limit_nm)
        saturated = not within_limits(tau_kept, torque_limit_nm)
        clip_torques(tau, torque_limit_nm)  # what rounding leaves over, or the kept part's own
        return tau, saturated, motion_scale
    return tau, clip_torques(tau, torque_limit_nm), motion_scale


def held_tilt_wrench(
    wrench_S: np.ndarray, R_held_0: np.ndarray, R_0S: np.ndarray, stiffness_nm_rad: float
) -> np.ndarray:
    """The wrench the moment loops see while they hold the tool's tilt at ``R_held_0``: its
    moments about tool x, y replaced by the tilt's error as a moment, ``-K theta``. The loops,
    which drive the moments to zero, then drive the tilt to the held one, with ``K =
    orientation_kp / moment_kp`` as stiff as the orientation loop of a free move; the force and
    the motion axes are as measured. Over a gap the pad then stays as it lay before its leading
    cells lost their support, rather than tilting them into the gap to null the moment."""
    held = wrench_S.copy()
    held[3:5] = -stiffness_nm_rad * rotation_error(R_held_0, R_0S)[:2]
    return held


@kernel(inline=True)
def clip_torques(tau_nm: np.ndarray, limit_nm: np.ndarray) -> bool:
    """Each joint's torque clipped to its limit in place (np.minimum keeps a NaN a NaN); whether
    one was."""
    saturated = False
    for j in range(tau_nm.size):
        limited = np.minimum(np.maximum(tau_nm[j], -limit_nm[j]), limit_nm[j])
        saturated = saturated or limited != tau_nm[j]
        tau_nm[j] = limited
    return saturated


@kernel(inline=True)
def within_limits(tau_nm: np.ndarray, limit_nm: np.ndarray) -> bool:
    """Every joint's torque within its limit (a NaN is not)."""
    within = True
    for j in range(tau_nm.size):
        within = within and abs(tau_nm[j]) <= limit_nm[j]
    return within


@kernel(inline=True)
def largest_fraction(kept_nm: np.ndarray, scaled_nm: np.ndarray, limit_nm: np.ndarray) -> float:
    """The largest s in [0, 1] with ``|kept + s scaled| <= limit`` on every joint (0 where the
    kept torques alone pass a limit that the scaled ones push further)."""
    s = 1.0
    for j in range(kept_nm.size):
        if scaled_nm[j] > 0.0:
            s = min(s, max((limit_nm[j] - kept_nm[j]) / scaled_nm[j], 0.0))
        elif scaled_nm[j] < 0.0:
            s = min(s, max((-limit_nm[j] - kept_nm[j]) / scaled_nm[j], 0.0))
    return s


@kernel(inline=True)
def prioritised_torque(
    kept_nm: np.ndarray, motion_nm: np.ndarray, posture_nm: np.ndarray, limit_nm: np.ndarray
) -> tuple[np.ndarray, float]:
    """Torques within the limits that give up the least important part first: the null-space
    posture, then the motion axes' (tool x, y and about z: the speed along the surface), and
    never the kept part (the bias forces, the force and moment axes: the normal force and the
    pad's tilt). Each part is scaled by the largest fraction in [0, 1] that fits
    (``largest_fraction``); the torques, and the fraction of the motion part kept."""
    full_nm = kept_nm + motion_nm
    if within_limits(full_nm, limit_nm):
        return full_nm + largest_fraction(full_nm, posture_nm, limit_nm) * posture_nm, 1.0
    motion_scale = largest_fraction(kept_nm, motion_nm, limit_nm)
    return kept_nm + motion_scale * motion_nm, motion_scale
