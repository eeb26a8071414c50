"""The steps before and after a sweep compiled (issue 34, item 2): the free move to a patch's
approach start, the approach along n, the contact's force ramp and settle, the lift-off, and a
transfer's park and traverse lines and its wait while the rail rides, many control steps in one
kernel call.

Each of those steps is a pure motion step, or in contact a hybrid one towards the raster's
start: the world's first half step, the F/T reading, the arm's terms, the estimator (Eq. 8-11)
at the step's load, S's kinematics, the phase's check, the law of Eq. 7 towards the phase's
target, MuJoCo's second half step (after the rail servo's control, on a rail), the soil and the
log row. The steps are ``sim.fast_sweep``'s but for the check and the target, and share its
kernels (``first_half``, ``sensed``, ``second_half``, ``true_columns``). The targets are the
supervisor's or the transfer's own, computed in Python for the next steps' times before the
kernel runs (``CleaningStack.steady_line``): any line profile (``task.free_motion``) is
followed, and the kernel computes no reference of its own but the contact's projection of the
raster's start from where S is and, on the rail, the park's end ridden with the base.

The checks are the Python step's:
- a free move or a transfer hands back a step whose force on the tool, less what the sensor
  read in free air (a transfer takes it as read), is over the free move's limit
  (``free_motion_contact``: the Python path stops);
- the approach and the contact hand back a step that breaks a limit (``first_breach``), the
  approach one whose force is over the touch's threshold (the debounce: the Python path's);
- on the rail, the step at which the rail has been in position for its settle (the transfer's
  next stage);
- a lift-off checks nothing, as the Python step does not.
A line's end, the approach's tare and its giving up, and the settle's end are the targets'
end: those steps are the Python path's too. The log, the soil and the touch map come out the
same to the last digit (``tests/test_fast_sweep.py`` runs trials both ways).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from cabclean.control.hybrid import hybrid_law
from cabclean.jit import kernel
from cabclean.planning.supervisor import (
    Breach,
    Phase,
    first_breach,
    pad_top_m,
    projected_target,
)
from cabclean.sim.fast_sweep import (
    LAST_T_S,
    PHYSICS_STEPS,
    SATURATED_S,
    STEPS,
    TIME_S,
    WAS_SATURATED,
    first_half,
    second_half,
    sensed,
    stopped,
    true_columns,
    undo_estimate,
)
from cabclean.sim.soil import SOIL_EVERY
from cabclean.stack import NO_RIDE, SteadyMove, StepLoads, fill_row

if TYPE_CHECKING:
    from cabclean.log import LogWriter
    from cabclean.sim.fast_sweep import FastSweep, LoopState

FIRST_BATCH = 8  # the targets computed for a first try of the kernel, after a step handed back
# (the step after is often handed back too: the approach's debounce), doubled while it runs them
# all up to the chunk's steps

# The entries of the kernel's constants.
(_PHASE, _PATCH_T0_S, _MAX_DURATION_S, _CELL_AREA_M2, _CELL_SIDE_M, _LOG_EVERY, _PATCH,
 _SOIL_EVERY, _POSITION_KD, _DAMPING, _POSTURE_KP, _POSTURE_KD, _SOIL_CELL_M,
 _SOIL_THRESHOLD_PA, _SOIL_REMOVAL, _TIMESTEP_S, _TRUE_F_COLUMN, _CONTACT_RADIUS_M,
 _TRUE_TOP_COLUMN, _TOOL_MASS_KG, _CONTROL_DT_S, _PAD_HALF_WIDTH_M, _TRUE_LINK_COLUMN,
 _PENALTY, _THRESHOLD_N, _FREE_MOVE_LIMIT_N, _RAIL_ACTUATOR, _RAIL_QPOS, _RIDE_FROM_M,
 _RIDE_TO_M, _IN_POSITION_M, _SETTLE_S, _RIDING, _COUNTING, _HELD) = range(35)  # fmt: skip
_IN_POSITION_S = 7  # after the entries shared with ``fast_sweep``'s: the rail in position since
_MOVE, _APPROACH, _CONTACT = int(Phase.MOVE), int(Phase.APPROACH), int(Phase.CONTACT)
_RAIL = int(Phase.RAIL)


class FastMoves:
    """The supervisor's steady line steps of one trial loop, run in chunks by a compiled
    kernel on ``FastSweep``'s arguments (the same loop's)."""

    def __init__(self, sweep: FastSweep) -> None:
        self.sweep = sweep
        self.loop = sweep.loop
        self.steps_run = 0  # control steps the kernel has run
        self._batch = FIRST_BATCH

    def run(self, writer: LogWriter, max_steps: int) -> tuple[int, bool]:
        """Up to ``max_steps`` line steps (fewer if the log's buffer fills, none if the next is
        not one of them: see the module), their rows in ``writer``: how many ran, and whether
        the next step is begun, as ``FastSweep.run``."""
        loop = self.loop
        world = loop.steady_step(rail_moving=True)
        if world is None:
            return 0, False
        log_every = loop.config.sim.log_every
        rows_out = writer.free_rows()
        room = len(rows_out) * log_every - loop.steps % log_every
        count = min(max_steps, room, self._batch)
        if count <= 0:
            return 0, False
        held = world.physics_per_control  # physics steps a control step, the torques held
        physics_times_s = self._times_s(count * held)
        stack = loop.stack.steady_line(physics_times_s[::held])  # the control steps' times
        if stack is None:
            return 0, False
        rail_controls = loop.rail_controls(physics_times_s[: len(stack.supervisor.targets) * held])
        args, scalars = self._arguments(rows_out, world, stack, rail_controls)
        steps, rows, begun = _line_steps(*args)
        targets = len(stack.supervisor.targets)
        self._batch = min(2 * self._batch, max_steps) if steps == targets else FIRST_BATCH
        if steps > 0:
            loop.stack.line_steps_taken(
                stack, steps, float(scalars[LAST_T_S]), float(scalars[SATURATED_S]),
                bool(scalars[WAS_SATURATED]), float(scalars[_IN_POSITION_S]),
            )  # fmt: skip
            loop.steps = int(scalars[STEPS])
            loop.physics_steps = int(scalars[PHYSICS_STEPS])
        writer.commit(rows)
        self.steps_run += steps
        return steps, begun

    def kernel_arguments(self) -> tuple[Any, tuple[Any, ...]]:
        """The kernel and arguments of a call that runs no step, for compiling it ahead of a
        run (``jit.compile_for``)."""
        loop = self.loop
        world = loop.sweep_state()
        stack = loop.stack
        law = stack.controller.sweep_state(motion=True)
        est = stack.estimator.sweep_state()
        line = stack.supervisor.line_state(np.zeros((0, 18)), np.zeros(0))
        loads = StepLoads.of(stack.estimator, stack.controller, [])
        loads = loads._replace(
            gravity_map_F=np.zeros((0, 6, 3)), shift_SF=np.zeros((0, 6, 6)), p_NS=np.zeros((0, 3))
        )  # no step: the tables' shapes alone
        state = SteadyMove(
            line, est, law, stack.patch_index, 0.0, stack.joint_range_rad, loads, NO_RIDE
        )
        args, _ = self._arguments(np.zeros((1, world.row_width)), world, state, np.zeros(0))
        return _line_steps, args

    def _times_s(self, count: int) -> np.ndarray:
        """The next ``count`` physics steps' times, each the last plus the physics step, as
        MuJoCo's clock adds it."""
        t_s, step_s = float(self.loop.data.time), float(self.loop.model.opt.timestep)
        times_s = np.empty(count)
        for k in range(count):
            times_s[k] = t_s
            t_s += step_s
        return times_s

    def _arguments(
        self, rows_out: np.ndarray, world: LoopState, stack: SteadyMove,
        rail_controls: np.ndarray,
    ) -> tuple[tuple[Any, ...], np.ndarray]:  # fmt: skip
        """``rail_controls``: the rail servo's control at each physics step (none: no rail)."""
        loop, sweep = self.loop, self.sweep
        cell, soil = loop.cell, loop.soil.grids
        line, est, law, ride = stack.supervisor, stack.estimator, stack.law, stack.ride
        scalars = np.array([
            line.last_t_s, line.saturated_s, float(law.saturated), loop.steps,
            loop.physics_steps, math.nan, loop.data.time, ride.in_position_s,
        ])  # fmt: skip
        rail = cell.rail
        constants = np.array([
            float(line.phase), stack.patch_started_s, loop.config.safety.max_duration_s,
            world.cell_area_m2, cell.pad.cell_side_m, loop.config.sim.log_every,
            stack.patch_index, SOIL_EVERY, law.position_kd, law.singular_damping,
            law.posture_kp, law.posture_kd, soil.cell_m, soil.pressure_threshold_pa,
            soil.removal_per_pa_m, loop.model.opt.timestep, world.true_force_column,
            cell.pad.contact_radius_m, world.true_top_column, est.mass_kg, est.dt_s,
            line.pad_half_width_m, world.true_link_column,
            float(cell.cell_penalty is not None), line.contact_threshold_n,
            line.free_move_limit_n, -1 if rail is None else rail.actuator_id,
            -1 if rail is None else rail.qpos_adr, ride.from_m, ride.to_m, ride.in_position_m,
            ride.settle_s, float(ride is not NO_RIDE), float(ride.counting),
            world.physics_per_control - 1,
        ])  # fmt: skip
        world_io, arm, dynamics, estimator, hybrid, soil_io, row = sweep.shared_arguments(
            world, est, law, stack.joint_range_rad, rows_out
        )
        loads = stack.loads
        targets = (
            np.ascontiguousarray(line.targets), line.set_points_n, loads.gravity_map_F,
            loads.shift_SF, loads.p_NS, line.free_air_S, line.plane.origin_m, line.plane.R_0P,
            line.limits, line.ref_uv_m, *line.start_sample, line.R_work, rail_controls,
            ride.axis_0,
        )  # fmt: skip
        args = (
            sweep.calls, sweep.model_address, sweep.data_address, scalars, constants, world_io,
            arm, dynamics, estimator, hybrid, targets, soil_io, row,
        )  # fmt: skip
        return args, scalars


@kernel()
def _line_steps(
    calls: Any, model: int, data: int, s: np.ndarray, c: np.ndarray, world: Any, arm: Any,
    dyn: Any, est: Any, law: Any, line: Any, soil: Any, row_io: Any,
) -> tuple[int, int, bool]:  # fmt: skip
    """One steady line step for each of ``line``'s targets, up to the first handed back (the
    module's docstring): the steps run, the log rows written, and whether the step handed
    back is begun (``FastSweep.run``). ``s`` is updated in place; ``c`` holds constants."""
    warnings, bad_warnings, joint_range_rad = world[13], world[14], arm[6]
    penalty = c[_PENALTY] > 0.0
    (_, kp, ki_dt, kd, integral_limit, integral, posture_q, torque_limit, last_tau) = law
    (targets, set_points_n, gravity_maps_F, shifts_SF, points_NS, free_air_S, plane_origin_0,
     R_0P, limits, ref_uv_m, start_uv_m, start_uv_dot_m_s, start_uv_ddot_m_s2, R_work,
     rail_controls, ride_axis_0) = line  # fmt: skip
    qpos = arm[0]
    rail_actuator, rail_qpos = int(c[_RAIL_ACTUATOR]), int(c[_RAIL_QPOS])
    held = int(c[_HELD]) + 1  # physics steps a control step
    row_origin_0, R_0R, rows_out = row_io
    phase, no_pass = int(c[_PHASE]), int(-1)  # noqa: RUF046, UP018  (values: see below)
    # Flags as values, not literals (see ``fast_sweep._sweep_steps``).
    sweeping, prioritise = bool(False), bool(False)  # noqa: UP018
    hybrid = phase == _CONTACT  # the contact's ramp and settle: the hybrid law, else motion's
    near_contact = phase == _APPROACH or hybrid  # ``Supervisor._check_safety``'s phases
    log_every = int(c[_LOG_EVERY])
    no_wrench, zero2 = np.zeros(6), np.zeros(2)
    row = np.empty(rows_out.shape[1])
    row[:] = np.nan
    steps, rows, begun = 0, 0, False
    saved = (np.empty_like(est[3]), np.empty(6), np.empty(6), np.empty(3), np.empty(3))
    soil_constants = (c[_SOIL_CELL_M], c[_CELL_SIDE_M], c[_SOIL_THRESHOLD_PA], c[_SOIL_REMOVAL])
    true_at = (int(c[_TRUE_F_COLUMN]), int(c[_TRUE_TOP_COLUMN]), int(c[_TRUE_LINK_COLUMN]))
    while steps < targets.shape[0]:
        t_s = s[TIME_S]
        if stopped(warnings, bad_warnings, t_s, c[_PATCH_T0_S], c[_MAX_DURATION_S]):
            break  # the Python path words the stop
        reading_F = first_half(calls, model, data, world, penalty)
        begun = True  # from here a step handed back is the Python path's to finish
        if not math.isfinite(reading_F.sum()):
            break
        load = (gravity_maps_F[steps], shifts_SF[steps], points_NS[steps])  # the step's load's
        (q_rad, qdot_rad_s, M, bias_q, wrench_S, force_S, p_0S, R_0S, J_tool, Jdot_qdot_tool,
         twist_tool) = sensed(
            reading_F, calls, arm, dyn, est, load, c[_TOOL_MASS_KG], c[_CONTROL_DT_S], saved
        )  # fmt: skip
        # --- the supervisor's check of the phase (Supervisor.step) ---
        fx, fy, fz = (force_S[0] - free_air_S[0], force_S[1] - free_air_S[1],
                      force_S[2] - free_air_S[2])  # fmt: skip
        saturated_s, in_position_s = s[SATURATED_S], s[_IN_POSITION_S]
        hand_back = False
        if near_contact:
            dt_s = t_s - s[LAST_T_S]
            saturated_s = saturated_s + dt_s if s[WAS_SATURATED] > 0.0 else 0.0
            breach, _, _, _ = first_breach(
                np.array([fx, fy, fz]), 0.0, saturated_s, q_rad, qdot_rad_s, joint_range_rad,
                sweeping, -1.0, p_0S, R_0S, plane_origin_0, R_0P, limits,
            )  # fmt: skip
            hand_back = breach != Breach.NONE
            if phase == _APPROACH:  # a touch: its debounce is the Python path's
                hand_back = hand_back or wrench_S[2] - free_air_S[2] > c[_THRESHOLD_N]
        elif phase in (_MOVE, _RAIL):  # a free move's check; a lift-off has none
            hand_back = math.sqrt(fx * fx + fy * fy + fz * fz) > c[_FREE_MOVE_LIMIT_N]
        if c[_COUNTING] > 0.0:  # the rail's time in position (``_Transfer._rail_settled``)
            near = abs(qpos[rail_qpos] - c[_RIDE_TO_M]) < c[_IN_POSITION_M]
            in_position_s = in_position_s + c[_CONTROL_DT_S] if near else 0.0
            if phase == _RAIL:  # in position long enough: the transfer's next stage is Python's
                hand_back = hand_back or in_position_s >= c[_SETTLE_S]
        if hand_back:  # the step is the Python path's: undo the estimate
            undo_estimate(est, saved)
            break
        if hybrid:  # S's projection of the raster's start (``Supervisor._contact``)
            target_p_0, target_v_0, target_a_0, target_R_0 = projected_target(
                plane_origin_0, R_0P, start_uv_m, start_uv_dot_m_s, start_uv_ddot_m_s2, p_0S,
                R_0S, R_work,
            )  # fmt: skip
        else:
            target_p_0 = targets[steps, 0:3]  # rows of a C-ordered table: contiguous
            target_v_0 = targets[steps, 3:6]
            target_a_0 = targets[steps, 6:9]
            target_R_0 = targets[steps, 9:18].reshape((3, 3))
            if c[_RIDING] > 0.0:  # the target rides with the base (``_Transfer.step``)
                ride_m = qpos[rail_qpos] - c[_RIDE_FROM_M]
                ridden_0 = np.empty(3)
                for k in range(3):
                    ridden_0[k] = target_p_0[k] + ride_m * ride_axis_0[k]
                target_p_0 = ridden_0
        # --- the law (CleaningStack.step, HybridController.torque) ---
        set_point_n = set_points_n[steps]
        tau, saturated, _ = hybrid_law(
            p_0S, R_0S, J_tool, Jdot_qdot_tool, twist_tool, M, bias_q, q_rad, qdot_rad_s,
            target_p_0, target_v_0, target_a_0, target_R_0, hybrid,
            wrench_S if hybrid else no_wrench, set_point_n, zero2, kp, ki_dt, kd,
            integral_limit, integral, not s[WAS_SATURATED] > 0.0, c[_POSITION_KD],
            c[_DAMPING], posture_q, c[_POSTURE_KP], c[_POSTURE_KD], torque_limit, prioritise,
        )  # fmt: skip
        est[8][:] = wrench_S  # the estimator's last estimate
        s[LAST_T_S], s[SATURATED_S] = t_s, saturated_s
        s[WAS_SATURATED] = 1.0 if saturated else 0.0
        s[_IN_POSITION_S] = in_position_s
        # --- the world's second half step and the held ones (the rail's servo first in each),
        # the soil, the log row ---
        second_half(
            tau, calls, model, data, world, arm, last_tau, soil, s, c[_TIMESTEP_S],
            int(c[_SOIL_EVERY]), c[_CELL_AREA_M2], soil_constants, penalty, held - 1,
            (rail_actuator, rail_controls, steps * held),
        )  # fmt: skip
        steps += 1
        begun = False
        if int(s[STEPS]) % log_every == 0:
            fill_row(
                row, t_s, phase, int(c[_PATCH]), no_pass, set_point_n, wrench_S, force_S, p_0S,
                R_0S, pad_top_m(p_0S, R_0S, c[_PAD_HALF_WIDTH_M]), ref_uv_m, row_origin_0, R_0R,
                q_rad, tau,
            )  # fmt: skip
            true_columns(row, world, soil, true_at, c[_CONTACT_RADIUS_M], 0.5 * c[_CELL_SIDE_M])
            rows_out[rows] = row
            rows += 1
    return steps, rows, begun
