"""The robot's software stack: F/T estimate, supervisor and controller, one step a call (Sec. 3).

Robot-agnostic: each control step it takes the ``Robot`` protocol's signals (``RobotState`` with
the raw F/T reading, ``ArmDynamics``) and an abort request, and returns the joint torques with
what a log needs. The simulator's loop (``sim/trial.py``) drives it between ``mj_step1`` and
``mj_step2``; a hardware driver would drive the same object. It sits above ``control/`` and
``planning/``, which it composes, and never sees the world, the judge or the report.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cabclean.config import ControlConfig, SafetyConfig, TaskConfig
from cabclean.control.hybrid import ControlOutput, HybridController
from cabclean.control.sensing import ContactWrenchEstimator
from cabclean.control.tool import ToolModel
from cabclean.planning.raster import RasterPlan
from cabclean.planning.supervisor import ArmLimits, Command, Observation, Supervisor
from cabclean.prior import PriorKnowledge
from cabclean.robot import ArmDynamics, RobotState


class StackStep(NamedTuple):
    """One control step's result: the torques to apply and what the log records."""

    command: Command  # the supervisor's phase, target, force set point and raster reference
    wrench_S: np.ndarray  # (6,) filtered wrench the pad applies, about S, tool axes
    p_0S: np.ndarray  # (3,) contact frame S, placed by the last step's set point
    R_0S: np.ndarray  # (3, 3)
    control: ControlOutput  # the saturated joint torques to apply, and whether they saturated


class CleaningStack:
    """Estimator (Eq. 8-11), supervisor (Sec. 3.3) and hybrid controller (Eq. 5-7) as one."""

    def __init__(
        self,
        prior: PriorKnowledge,
        plan: RasterPlan,
        *,
        task: TaskConfig,
        control: ControlConfig,
        safety: SafetyConfig,
        tool: ToolModel,
        arm: ArmLimits,
        torque_limit_nm: np.ndarray,
        joint_range_rad: np.ndarray,
        start_q_rad: np.ndarray,
        dt_s: float,
    ) -> None:
        """``torque_limit_nm`` and ``joint_range_rad`` (n, 2) are the robot's; the controller
        keeps ``safety.torque_limit_fraction`` of the torques and the start posture as the
        posture target of a redundant arm."""
        self.supervisor = Supervisor(prior, plan, task, safety, arm)
        self.controller = HybridController(
            control, tool, torque_limit_nm * safety.torque_limit_fraction, start_q_rad, dt_s
        )
        self.estimator = ContactWrenchEstimator(tool, control.filter_cutoff_hz, dt_s)
        self.joint_range_rad = joint_range_rad
        self.force_n = 0.0  # the set point commanded last: it places S (the pad's squash)
        self._last_force_n: float | None = None  # None: the last law was pure motion

    def step(self, state: RobotState, dyn: ArmDynamics, abort_reason: str | None) -> StackStep:
        """One control step; with ``abort_reason`` the supervisor stops and retracts (once)."""
        wrench_S = self.estimator(state.reading_F, dyn.R_0N, self.force_n)
        kin = self.controller.contact_kinematics(state, dyn, self.force_n)
        obs = Observation(
            state.t_s, kin.p_0, kin.R_0, wrench_S, self.estimator.unfiltered_S[:3],
            self.estimator.stale_s,
            self.controller.saturated, state.q_rad, state.qdot_rad_s, self.joint_range_rad,
        )  # fmt: skip
        if abort_reason is not None:
            self.supervisor.request_abort(abort_reason, obs)
        command = self.supervisor.step(obs)
        if command.tare:
            self.estimator.tare()
        force_n = command.force_n
        if (force_n is None) != (self._last_force_n is None):
            self.controller.reset_integrators()  # a change of law starts its loops afresh
        self._last_force_n = force_n
        output = self.controller.torque(
            state, dyn, kin, command.target, None if force_n is None else wrench_S,
            0.0 if force_n is None else force_n,
        )  # fmt: skip
        self.force_n = 0.0 if force_n is None else force_n
        return StackStep(command, wrench_S, kin.p_0, kin.R_0, output)
