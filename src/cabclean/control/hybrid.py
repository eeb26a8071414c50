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

import mujoco
import numpy as np

from cabclean.config import ControlConfig
from cabclean.control.opspace import PointKinematics, offset_point, task_dynamics
from cabclean.control.tool import ToolModel
from cabclean.robot import ArmDynamics, RobotState

SIGMA_FORCE_MOTION = np.diag([1.0, 1.0, 0.0])  # Eq. 15: motion along tool x, y
SIGMA_MOMENT_MOTION = np.diag([0.0, 0.0, 1.0])  # Eq. 15: motion about tool z
SIGMA_MOTION = np.concatenate([np.diag(SIGMA_FORCE_MOTION), np.diag(SIGMA_MOMENT_MOTION)])
FORCE_AXIS = 2  # tool z: the normal force's loop
MOMENT_AXES = slice(3, 5)  # about tool x, y: the moments' loops
# A learned surface is fed forward in full while the running RMS angle between its normal and
# the tool axis (over about MAP_AGREEMENT_S) stays under MAP_AGREES_RAD, and not at all over
# MAP_DISAGREES_RAD. On the default patch its own map stays within 0.94 deg; the map of another
# surface (a plane for the cab, the cab for a plane) reaches 9-21 deg.
MAP_AGREEMENT_S = 0.3
MAP_AGREES_RAD = math.radians(2.0)
MAP_DISAGREES_RAD = math.radians(4.0)


def motion_selection(R_0N: np.ndarray) -> np.ndarray:
    """``Omega`` of Eq. 14 in the world frame: ``blockdiag(R Sigma_F R^T, R Sigma_M R^T)``."""
    Omega = np.zeros((6, 6))
    Omega[:3, :3] = R_0N @ SIGMA_FORCE_MOTION @ R_0N.T
    Omega[3:, 3:] = R_0N @ SIGMA_MOMENT_MOTION @ R_0N.T
    return Omega


def rotation_error(R_desired: np.ndarray, R_actual: np.ndarray) -> np.ndarray:
    """Rotation vector taking ``R_actual`` to ``R_desired``, in ``R_actual``'s own axes.

    That of ``R_actual^T R_desired``, through a unit quaternion (MuJoCo's ``mju_mat2Quat``,
    ``mju_quat2Vel``; no Euler angles), which stays exact up to and including half a turn.
    In world axes it is ``R_actual @`` this.
    """
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (R_actual.T @ R_desired).ravel())
    error = np.empty(3)
    mujoco.mju_quat2Vel(error, quat, 1.0)
    return error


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
        self._torque_floor_nm = -self.torque_limit_nm
        self.posture_q_rad = np.asarray(posture_q_rad, dtype=float)
        self._motion_gains = AxisGains.motion(gains, dt_s)
        self._hybrid_gains = AxisGains.hybrid(gains, dt_s)
        self._integral = np.zeros(6)  # the loops' integral terms, tool axes
        self._learned_trust_rad = math.radians(gains.learned_normal_trust_deg)
        self._map_disagreement_rad2 = 0.0  # running mean square angle, learned normal to z
        self._map_agreement_rate = dt_s / MAP_AGREEMENT_S
        self._was_saturated = False

    @property
    def saturated(self) -> bool:
        """Whether the last step's torques hit a limit."""
        return self._was_saturated

    def reset_integrators(self) -> None:
        """Start the loops afresh: their integrals, and the learned surface's agreement."""
        self._integral[:] = 0.0
        self._map_disagreement_rad2 = 0.0

    def contact_kinematics(
        self, state: RobotState, dyn: ArmDynamics, force_n: float
    ) -> PointKinematics:
        """Kinematics of S on the pad loaded with ``force_n``."""
        return offset_point(
            dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, state.qdot_rad_s,
            self.tool.p_NS(force_n),
        )  # fmt: skip

    def torque(
        self,
        state: RobotState,
        dyn: ArmDynamics,
        kin: PointKinematics,
        target: MotionTarget,
        wrench_S: np.ndarray | None,
        force_n: float,
    ) -> ControlOutput:
        """Joint torques for one control step, S's kinematics ``kin`` given.

        With ``wrench_S`` (the measured wrench the pad applies about S, tool axes) the law is
        hybrid with the normal force set point ``force_n``; with None it is pure 6-D motion
        control of S.
        """
        R = kin.R_0
        gains = self._motion_gains if wrench_S is None else self._hybrid_gains
        error = np.empty(6)  # per tool axis: m, rad, or N and N m on the force axes
        error[:3] = (target.p_0 - kin.p_0) @ R  # R^T e: the position error in tool axes
        error[3:] = rotation_error(target.R_0, R)
        accel = np.zeros(6)  # the reference's own motion fed forward, a_ref + kd v_ref
        accel[:3] = (target.a_0 + self.gains.position_kd * target.v_0) @ R
        if wrench_S is not None:
            error[FORCE_AXIS] = force_n - wrench_S[FORCE_AXIS]
            error[MOMENT_AXES] = -wrench_S[MOMENT_AXES]
            accel *= SIGMA_MOTION  # the reference drives the motion axes only
            if target.surface is not None:
                accel[MOMENT_AXES] += self._moment_feedforward(target.surface, R)
        if not self._was_saturated:  # anti-windup: no integration while a torque is saturated
            limit = gains.integral_limit
            self._integral = (self._integral + gains.ki_dt * error).clip(-limit, limit)
        accel += gains.kp * error - gains.kd * kin.twist_tool + self._integral

        task = task_dynamics(dyn.M, kin.J_tool, self.gains.singular_damping)
        J = kin.J_tool
        tau = J.T @ (task.Lambda @ (accel - kin.Jdot_qdot_tool)) + dyn.bias_q
        if wrench_S is not None:
            tau += force_n * J[FORCE_AXIS]  # J^T Sf_d, Eq. 13: the set point along tool z
        if task.null_T is not None:
            g = self.gains
            posture_accel = g.posture_kp * (self.posture_q_rad - state.q_rad) - (
                g.posture_kd * state.qdot_rad_s
            )
            tau += task.null_T @ (dyn.M @ posture_accel)
        tau_limited = tau.clip(self._torque_floor_nm, self.torque_limit_nm)
        self._was_saturated = tau_limited.tolist() != tau.tolist()  # cheaper than NumPy on n values
        return ControlOutput(tau_limited, self._was_saturated)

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
