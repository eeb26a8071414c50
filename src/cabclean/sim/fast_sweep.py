"""The steady sweep compiled end to end (issue 14): many control steps in one kernel call.

In the sweep, once the force has ramped up and while nothing is about to change, every control
step of ``TrialLoop.step`` is the same sequence: the cells' planes, MuJoCo's first half step
(then, with ``sim.cell_contact: penalty``, the cells' penalty forces: ``sim.penalty``), the F/T
reading, the arm's terms (the world's, or the controller's own model's at the measured
state: ``sim.own_model``), the estimator (Eq. 8-11), S's kinematics, the supervisor's safety
checks, the raster's clock, its sample and its projection (Sec. 3.2), the edge watch's pace
(``planning.pace``: a pass slowed near an edge felt before, its rate ramping), the gap feel's
centre of pressure, the hybrid law (Eq. 7), the touch map, MuJoCo's second half step (and the
penalty forces' sensors), the soil and the log row.
``FastSweep.run`` does up to a chunk of such steps in one compiled kernel that calls MuJoCo
through ``jit.void_call`` on the model's and data's addresses, and the same kernels the Python
path calls, in the same order. Python runs only between chunks. The parts of a step that are
not the sweep's own (``first_half``, ``sensed``, ``second_half``, ``true_columns``) are also
those of the supervisor's compiled line moves (``sim.fast_moves``).

A step that would be anything else (a limit broken, the contact lost, the raster's end, a gap
felt under the pad's leading cells or ground felt rising ahead (``planning.gap_feel``), the
time budget spent, a state MuJoCo found bad) is handed back before the kernel changes any state
but the cells' planes, MuJoCo's first half step and the penalty forces, which
``TrialLoop.step(begun=True)`` then goes on from. The log, the soil and the touch map come out
the same to the last digit (``tests/test_fast_sweep.py``). The
Python path stays the reference and the readable form; this module is its compiled twin for
the steady sweep.

A step is the kernel's when the loop (``SweepLoop.steady_step``: no sensor fault or delay, the
rail at rest; below 1 kHz of control the kernel takes the held physics steps too) and the
stack (``CleaningStack.steady_step``, which asks the supervisor, the estimator and the
controller: no learned surface fed forward, the set point's ramp done, the raster not slowed
for the torques or a gap) each say so, and hand over the state it runs on: their own arrays,
which it advances in place (the raster's clock among them), and their scalars, which
``FastSweep`` hands back once a chunk has run (``steady_steps_taken``). Under the viewer or a
video the chunks end at each frame's step (``TrialRun.run``). ``MjModel._address`` and
``MjData._address``, the structs' addresses, are private to MuJoCo's Python bindings, which
give them under no public name.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import mujoco
import numpy as np

from cabclean.arm.dynamics import arm_terms
from cabclean.control.hybrid import HybridLawState, hybrid_law
from cabclean.control.opspace import offset_point
from cabclean.control.sensing import EstimatorState, estimate_wrench, inertia_removed
from cabclean.jit import kernel, void_call
from cabclean.log import LogWriter
from cabclean.planning.gap_feel import cop_behind_m, gap_under_pad
from cabclean.planning.pace import (
    CLOCK_RATE,
    CLOCK_RATE_DOT,
    advance_clock,
    edge_near,
    felt_lag_s,
    paced_rates,
)
from cabclean.planning.raster import segment_sample
from cabclean.planning.supervisor import Breach, Phase, first_breach, pad_top_m, projected_target
from cabclean.planning.touch_map import fuse_felt
from cabclean.prior import ReferencePlane
from cabclean.sim.arm import MujocoArm, mujoco_reading
from cabclean.sim.contact import contact_top_m, links_force_n, tangent_planes
from cabclean.sim.penalty import no_penalty, penalty_forces, penalty_sensed
from cabclean.sim.soil import SOIL_EVERY, SoilMap, distances_m, sites_on_plane_uv, wipe
from cabclean.stack import CleaningStack, SteadyStep, fill_row

if TYPE_CHECKING:
    from cabclean.config import TrialConfig
    from cabclean.sim.scene import Cell

CHUNK_STEPS = 500  # the most control steps between two returns to Python (0.5 s at 1 kHz)


class MujocoCalls(NamedTuple):
    """The addresses of the functions of libmujoco the kernel calls (``jit.void_call``)."""

    step1: int
    step2: int
    fullM: int
    jacSite: int
    jacDot: int
    kinematics: int  # then the controller's own model's ``arm.model.propagate``
    comPos: int
    makeM: int
    comVel: int
    rne: int


def mujoco_calls() -> MujocoCalls:
    """Where the functions of ``MujocoCalls`` (``mj_step1`` ...) are in the libmujoco that
    the ``mujoco`` package loaded."""
    library = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
    names = (
        "mj_step1", "mj_step2", "mj_fullM", "mj_jacSite", "mj_jacDot", "mj_kinematics",
        "mj_comPos", "mj_makeM", "mj_comVel", "mj_rne",
    )  # fmt: skip
    addresses = (ctypes.cast(getattr(library, name), ctypes.c_void_p).value for name in names)
    return MujocoCalls(*(int(address or 0) for address in addresses))


class LoopState(NamedTuple):
    """The trial loop's part of a steady sweep step (``SweepLoop.steady_step``)."""

    cells_uv_prev: np.ndarray  # (cells, 2) the pad's cells on the soil's plane at the last
    # wipe, which the kernel moves on in place
    touch_sites: np.ndarray  # (cells,) int64 the sites at the cells' spheres
    cell_area_m2: float  # a cell's face, which its touch sensor's force presses on
    log_plane: ReferencePlane  # the patch's, which the log's ``pos_*`` lie on
    first_pass_index: int  # the patch's first pass's index in the job
    true_force_column: int  # the log's ``true_fx_n``
    true_top_column: int  # the log's ``true_contact_top_m``
    true_link_column: int  # the log's ``true_link_force_n``
    row_width: int  # the log's columns
    physics_per_control: int  # physics steps a control step, the torques held after the first


class SweepLoop(Protocol):
    """The trial loop whose steady sweep ``FastSweep`` runs (``sim.trial.TrialLoop``)."""

    config: TrialConfig
    cell: Cell
    model: mujoco.MjModel
    data: mujoco.MjData
    robot: MujocoArm  # whose own model, if any, the controller's terms come from
    stack: CleaningStack
    soil: SoilMap
    steps: int  # control steps so far
    physics_steps: int

    def steady_step(self, rail_moving: bool = False) -> LoopState | None:
        """The loop's part of its next step if that can be the kernel's, else None;
        ``rail_moving``: the rail may move (the line moves' kernel sets its servo)."""
        ...

    def rail_controls(self, times_s: np.ndarray) -> np.ndarray:
        """The rail servo's control at each of ``times_s`` (none without a rail)."""
        ...

    def sweep_state(self) -> LoopState:
        """The same whatever the next step, for compiling the kernel ahead of a run."""
        ...


# The entries of the kernel's scalar state (``FastSweep`` writes them back to their objects),
# also the first of the line moves' kernel's (``sim.fast_moves``) ...
LAST_T_S, SATURATED_S, WAS_SATURATED, STEPS, PHYSICS_STEPS, TARGET_RATE, TIME_S = range(7)
SLOWED_S = 7  # ... but this, the sweep's own: its time below the plan's speed
# The entries of its constants.
(_PACE_SPEED_M_S, _PACE_ACCEL_M_S2, _RAMP_FROM_N, _RAMP_T0_S, _RAMP_S, _TASK_FORCE_N, _LOST_N,
 _THRESHOLD_N, _EDGE_ACTIVE, _EDGE_BEHIND_M, _EDGE_AHEAD_M, _EDGE_ACROSS_M, _EDGE_LAG_S,
 _OWN_PASS_S, _EDGE_SPEED_M_S, _EDGE_LAG_ACCEL_M_S2, _PATCH_T0_S, _MAX_DURATION_S,
 _STIFFNESS_N_M, _CELL_AREA_M2, _CELL_SIDE_M, _LOG_EVERY, _FIRST_PASS, _PATCH, _FORCE_N,
 _SOIL_EVERY, _POSITION_KD, _DAMPING,
 _POSTURE_KP, _POSTURE_KD, _SOIL_CELL_M, _SOIL_THRESHOLD_PA, _SOIL_REMOVAL,
 _PLAN_DURATION_S, _TIMESTEP_S, _TRUE_F_COLUMN, _CONTACT_RADIUS_M,
 _TRUE_TOP_COLUMN, _TOOL_MASS_KG, _CONTROL_DT_S, _PAD_HALF_WIDTH_M,
 _TRUE_LINK_COLUMN, _GAP_ACTIVE, _GAP_OFFSET_M, _GAP_LEAST_N, _GAP_REACH_M,
 _PENALTY, _PACE_JERK_M_S3, _SLOW_RATE, _HELD_STEPS) = range(50)  # fmt: skip
_SWEEP = int(Phase.SWEEP)


class FastSweep:
    """The steady sweep of one trial loop, run in chunks by a compiled kernel."""

    def __init__(self, loop: SweepLoop, bad_state_warnings: tuple[int, ...]) -> None:
        """``bad_state_warnings``: MuJoCo's warnings that it reset a bad state."""
        self.loop = loop
        self.calls = mujoco_calls()
        self.model_address = int(loop.model._address)
        self.data_address = int(loop.data._address)
        self.steps_run = 0  # control steps the kernel has run
        self._bad_warnings = np.array(bad_state_warnings, dtype=np.int64)
        index = loop.cell.arm
        self._dofs = np.ascontiguousarray(index.dof_adr, dtype=np.int64)
        self._qpos_adr = np.ascontiguousarray(index.qpos_adr, dtype=np.int64)
        self._actuators = np.ascontiguousarray(index.actuator_ids, dtype=np.int64)
        # The model the controller's terms of Eq. 1 come from: the world's, or its own.
        own = loop.robot.own
        self._own = own is not None
        self._dyn_model = loop.model if own is None else own.model
        self._dyn_data = loop.data if own is None else own.data
        self._dyn_index = index if own is None else own.index
        self._dyn_addresses = (int(self._dyn_model._address), int(self._dyn_data._address))
        nv = self._dyn_model.nv
        self._M_full = np.zeros((nv, nv))
        self._jac = np.zeros((6, nv))
        self._jac_dot = np.zeros((6, nv))
        self._dyn_dofs = np.ascontiguousarray(self._dyn_index.dof_adr, dtype=np.int64)
        self._dyn_qpos_adr = np.ascontiguousarray(self._dyn_index.qpos_adr, dtype=np.int64)

    def run(self, writer: LogWriter, max_steps: int = CHUNK_STEPS) -> tuple[int, bool]:
        """Up to ``max_steps`` control steps (fewer if the log's buffer fills, none if the next
        is not one of the steady sweep's: see the module), their rows in ``writer``: how many
        ran, and whether the next step is begun (its cells' planes placed and MuJoCo's first
        half step taken) for ``TrialLoop.step(begun=True)`` to finish."""
        steady = self._steady()
        if steady is None:
            return 0, False
        loop = self.loop
        log_every = loop.config.sim.log_every
        rows_out = writer.free_rows()
        room = len(rows_out) * log_every - loop.steps % log_every
        args, scalars = self._arguments(min(max_steps, room), rows_out, *steady)
        steps, rows, begun = _sweep_steps(*args)
        self._write_back(scalars, steps)
        writer.commit(rows)
        self.steps_run += steps
        return steps, begun

    def kernel_arguments(self) -> tuple[Any, tuple[Any, ...]]:
        """The kernel and arguments of a call that runs no step, for compiling it ahead of a
        run (``jit.compile_for``)."""
        world = self.loop.sweep_state()
        rows_out = np.zeros((1, world.row_width))
        args, _ = self._arguments(0, rows_out, world, self.loop.stack.sweep_state())
        return _sweep_steps, args

    def _steady(self) -> tuple[LoopState, SteadyStep] | None:
        """The loop's and the stack's state for the next step, if both say it is steady."""
        world = self.loop.steady_step()
        if world is None:
            return None
        stack = self.loop.stack.steady_step(self.loop.data.time)
        return None if stack is None else (world, stack)

    def _arguments(
        self, max_steps: int, rows_out: np.ndarray, world: LoopState, stack: SteadyStep
    ) -> tuple[tuple[Any, ...], Any]:
        loop = self.loop
        m, cell, soil = loop.model, loop.cell, loop.soil.grids
        sup, est, law = stack.supervisor, stack.estimator, stack.law
        edges, plan = sup.edges, sup.plan
        scalars = np.array([
            sup.last_t_s, sup.saturated_s, float(law.saturated), loop.steps, loop.physics_steps,
            sup.target_rate, loop.data.time, sup.slowed_s,
        ])  # fmt: skip
        edge_active = edges is not None and edges.active
        gap = sup.gap_feel
        constants = np.array([
            *sup.clock_bounds[:2], sup.ramp_from_n, sup.ramp_t0_s, sup.ramp_s,
            sup.force_n, sup.contact_lost_n, stack.contact_threshold_n, float(edge_active),
            edges.behind_m if edges is not None else 0.0,
            edges.ahead_m if edges is not None else 0.0,
            edges.across_m if edges is not None else 0.0,
            edges.lag_limit_s if edges is not None else 0.0,
            edges.own_pass_s if edges is not None else 0.0, stack.edge_speed_m_s,
            stack.edge_lag_accel_m_s2,
            stack.patch_started_s, loop.config.safety.max_duration_s, stack.pad_stiffness_n_m,
            world.cell_area_m2, cell.pad.cell_side_m, loop.config.sim.log_every,
            world.first_pass_index, stack.patch_index, stack.force_n, SOIL_EVERY,
            law.position_kd, law.singular_damping, law.posture_kp, law.posture_kd, soil.cell_m,
            soil.pressure_threshold_pa, soil.removal_per_pa_m, plan.duration_s,
            m.opt.timestep, world.true_force_column, cell.pad.contact_radius_m,
            world.true_top_column, est.mass_kg, est.dt_s, sup.pad_half_width_m,
            world.true_link_column, float(gap is not None),
            gap.offset_m if gap is not None else 0.0, gap.least_force_n if gap is not None else 0.0,
            gap.reach_m if gap is not None else 0.0, float(cell.cell_penalty is not None),
            sup.clock_bounds[2], edges.slow_rate if edges is not None else 1.0,
            world.physics_per_control - 1,
        ])  # fmt: skip
        world_io, arm, dynamics, estimator, hybrid, soil_io, row = self.shared_arguments(
            world, est, law, stack.joint_range_rad, rows_out
        )
        supervisor = (
            sup.plane.origin_m, sup.plane.R_0P, sup.R_work, sup.limits, plan.vertices_uv_m,
            plan.segment_start_s, plan.segment_duration_s, plan.segment_speed_m_s,
            plan.segment_ramp_s, plan.segment_pass, sup.clock,
        )  # fmt: skip
        args = (
            max_steps, self.calls, self.model_address, self.data_address, scalars,
            constants, world_io, arm, dynamics, estimator, hybrid, supervisor,
            tuple(stack.touch), soil_io, row,
        )  # fmt: skip
        return args, scalars

    def shared_arguments(
        self, world: LoopState, est: EstimatorState, law: HybridLawState,
        joint_range_rad: np.ndarray, rows_out: np.ndarray,
    ) -> tuple[tuple[Any, ...], ...]:  # fmt: skip
        """The arguments the compiled steps' kernels share (``first_half``, ``sensed``,
        ``second_half``, ``true_columns``, the law's): the world's, the arm's, the
        controller's model's, the estimator's, the law's, the soil's and the log row's."""
        loop = self.loop
        d, cell, soil = loop.data, loop.cell, loop.soil.grids
        planes, penalty = cell.cell_planes, cell.cell_penalty
        if planes is not None:
            surface, pressed = planes.arrays(d), no_penalty(d)
        else:
            assert penalty is not None, "only with the cells' planes or penalty contact"
            surface, pressed = penalty.surface_arrays(d), penalty.arrays(d)
        dm, dd = self._dyn_model, self._dyn_data
        site = self._dyn_index.flange_site
        soil_plane, row_plane = cell.surface.plane, world.log_plane
        world_io = (
            *surface, d.sensordata, cell.force_adr, cell.torque_adr, d.warning.number,
            self._bad_warnings, cell.contact_force_adr, d.site_xpos, d.site_xmat,
            cell.link_force_adr, tuple(pressed),
        )  # fmt: skip
        arm = (d.qpos, d.qvel, d.ctrl, self._dofs, self._qpos_adr, self._actuators, joint_range_rad)
        dynamics = (
            self._own, *self._dyn_addresses, self._M_full, self._jac, self._jac_dot, site,
            int(dm.site_bodyid[site]), dd.site_xpos[site], dd.site_xmat[site], dd.qpos, dd.qvel,
            dd.qfrc_bias, self._dyn_dofs, self._dyn_qpos_adr,
        )  # fmt: skip
        estimator = (
            est.gravity_map_F, est.shift_SF, est.filter_step, est.filter_state, est.offset_S,
            est.mean_S, est.mean_rate, est.unfiltered_S, est.last_S, est.p_N_com,
            est.com_velocity_0, est.force_S, est.bias_F,
        )  # fmt: skip
        hybrid = (
            law.p_NS, *law.gains, law.integral, law.posture_q_rad, law.torque_limit_nm,
            law.last_tau_nm,
        )  # fmt: skip
        soil_io = (
            soil.removed, soil.pressed, soil.uv_at_index0_m, world.touch_sites,
            soil_plane.origin_m, soil_plane.R_0P, world.cells_uv_prev, cell.touch_adr,
        )  # fmt: skip
        row = (row_plane.origin_m, row_plane.R_0P, rows_out)
        return world_io, arm, dynamics, estimator, hybrid, soil_io, row

    def _write_back(self, scalars: np.ndarray, steps: int) -> None:
        if steps == 0:
            return
        loop = self.loop
        loop.stack.steady_steps_taken(
            float(scalars[LAST_T_S]), float(scalars[SATURATED_S]),
            bool(scalars[WAS_SATURATED]), float(scalars[TARGET_RATE]), float(scalars[SLOWED_S]),
        )  # fmt: skip
        loop.steps = int(scalars[STEPS])
        loop.physics_steps = int(scalars[PHYSICS_STEPS])


@kernel(inline=True)
def stopped(warnings: np.ndarray, bad_warnings: np.ndarray, t_s: float, patch_t0_s: float,
            max_duration_s: float) -> bool:  # fmt: skip
    """Whether the next step is the Python path's to stop: the time budget spent or a state
    MuJoCo found bad (``TrialLoop._abort_reason`` words either)."""
    bad = t_s - patch_t0_s > max_duration_s
    for w in bad_warnings:
        bad = bad or warnings[w] > 0
    return bad


@kernel(inline=True)
def first_half(calls: MujocoCalls, model: int, data: int, world: Any, penalty: bool) -> np.ndarray:
    """The world's first half step (``TrialLoop.step``): the cells' planes or, after MuJoCo's
    ``mj_step1``, their penalty forces; the F/T sensor's reading then, force and torque."""
    (geom_xpos, spheres, p_0H, R_0H, heights_m, dx_m, dy_m, reach_m, mocap_pos, mocap_quat,
     sensordata, force_adr, torque_adr, _, _, _, _, _, _, pressed) = world  # fmt: skip
    (cell_bodies, cell_roots, xipos, subtree_com, cvel, penalty_law, xfrc_applied, cell_force_0,
     cell_normal_n) = pressed  # fmt: skip
    if not penalty:
        tangent_planes(geom_xpos, spheres, p_0H, R_0H, heights_m, dx_m, dy_m, reach_m,
                       mocap_pos, mocap_quat)  # fmt: skip
    void_call(calls.step1, (model, data))
    if penalty:
        penalty_forces(geom_xpos, spheres, p_0H, R_0H, heights_m, dx_m, dy_m, reach_m,
                       cell_bodies, cell_roots, xipos, subtree_com, cvel, penalty_law,
                       xfrc_applied, cell_force_0, cell_normal_n)  # fmt: skip
    return mujoco_reading(sensordata, force_adr, torque_adr)


@kernel(inline=True)
def sensed(
    reading_F: np.ndarray, calls: MujocoCalls, arm: Any, dyn: Any, est: Any, load: Any,
    tool_mass_kg: float, control_dt_s: float, saved: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """The robot's signals of a step (``MujocoArm``), the controller's terms of Eq. 1, the
    estimate (Eq. 8-11, ``ContactWrenchEstimator``; its state first copied into ``saved`` for
    ``undo_estimate``) and S's kinematics: q, qdot, M, the bias forces, R_0N, J_0N, the wrench
    about S, the unfiltered force, and S's pose, Jacobian, its rate's term and twist. ``load``:
    what the pad's load places, the estimator's gravity map and shift (Eq. 10) and S on the
    flange."""
    qpos, qvel, _, dofs, qpos_adr, _, _ = arm
    (own, dyn_model, dyn_data, M_full, jac, jac_dot, site, body, site_xpos, site_xmat, dyn_qpos,
     dyn_qvel, qfrc_bias, dyn_dofs, dyn_qpos_adr) = dyn  # fmt: skip
    (_, _, filter_step, filter_state, offset_S, mean_S, mean_rate, unfiltered_S, _, p_N_com,
     com_velocity_0, force_S, bias_F) = est  # fmt: skip
    gravity_map_F, shift_SF, p_NS = load
    fresh_reading = bool(True)  # noqa: UP018  (a literal is a type of its own: see the kernel)
    for k in range(6):
        reading_F[k] -= bias_F[k]  # the sensor's as identified (``ContactWrenchEstimator``)
    n = dofs.size
    q_rad = np.empty(n)
    qdot_rad_s = np.empty(n)
    for a in range(n):
        q_rad[a] = qpos[qpos_adr[a]]
        qdot_rad_s[a] = qvel[dofs[a]]
    if own:  # the controller's model at the measured state (``arm.model.propagate``)
        for a in range(n):
            dyn_qpos[dyn_qpos_adr[a]] = q_rad[a]
            dyn_qvel[dyn_dofs[a]] = qdot_rad_s[a]
        void_call(calls.kinematics, (dyn_model, dyn_data))
        void_call(calls.comPos, (dyn_model, dyn_data))
        void_call(calls.makeM, (dyn_model, dyn_data))
        void_call(calls.comVel, (dyn_model, dyn_data))
        void_call(calls.rne, (dyn_model, dyn_data, np.int32(0), qfrc_bias.ctypes.data))
    void_call(calls.fullM, (dyn_model, dyn_data, M_full.ctypes.data))
    void_call(calls.jacSite, (dyn_model, dyn_data, jac.ctypes.data, jac[3:].ctypes.data,
                              np.int32(site)))  # fmt: skip
    void_call(calls.jacDot, (dyn_model, dyn_data, jac_dot.ctypes.data,
                             jac_dot[3:].ctypes.data, site_xpos.ctypes.data,
                             np.int32(body)))  # fmt: skip
    M, bias_q, R_0N, J_0N, Jdot_qdot_0N = arm_terms(
        M_full, jac, jac_dot, dyn_qvel, qfrc_bias, site_xmat, dyn_dofs
    )
    filter_before, mean_before, unfiltered_before, com_velocity_before, force_before = saved
    filter_before[:] = filter_state
    mean_before[:] = mean_S
    unfiltered_before[:] = unfiltered_S
    com_velocity_before[:] = com_velocity_0
    force_before[:] = force_S
    wrench_S = estimate_wrench(
        reading_F, np.ascontiguousarray(R_0N[2]), gravity_map_F, shift_SF, filter_step,
        filter_state, offset_S, mean_S, mean_rate, unfiltered_S,
    )  # fmt: skip
    inertia_removed(
        unfiltered_S, J_0N, qdot_rad_s, R_0N, p_N_com, tool_mass_kg, control_dt_s,
        com_velocity_0, fresh_reading, force_S,
    )  # fmt: skip
    p_0S, R_0S, J_tool, Jdot_qdot_tool, twist_tool = offset_point(
        site_xpos.copy(), R_0N, J_0N, Jdot_qdot_0N, qdot_rad_s, p_NS
    )
    return (q_rad, qdot_rad_s, M, bias_q, wrench_S, force_S, p_0S, R_0S, J_tool,
            Jdot_qdot_tool, twist_tool)  # fmt: skip


@kernel(inline=True)
def undo_estimate(est: Any, saved: Any) -> None:
    """The estimator's state as ``sensed`` found it: the step is handed back to Python."""
    _, _, _, filter_state, _, mean_S, _, unfiltered_S, _, _, com_velocity_0, force_S, _ = est
    filter_before, mean_before, unfiltered_before, com_velocity_before, force_before = saved
    filter_state[:] = filter_before
    mean_S[:] = mean_before
    unfiltered_S[:] = unfiltered_before
    com_velocity_0[:] = com_velocity_before
    force_S[:] = force_before


@kernel(inline=True)
def second_half(
    tau: np.ndarray, calls: MujocoCalls, model: int, data: int, world: Any, arm: Any,
    last_tau: np.ndarray, soil: Any, s: np.ndarray, timestep_s: float, soil_every: int,
    cell_area_m2: float, soil_constants: Any, penalty: bool, held_steps: int, rail: Any,
) -> None:  # fmt: skip
    """The torques applied and the world's second half step, then ``held_steps`` whole
    physics steps with them held (``TrialLoop._physics_step``), each ended by
    ``physics_step_done``; the control step counted. ``rail``: the rail servo's actuator (-1:
    none set), its control at each physics step and this one's first's index there."""
    ctrl, actuators = arm[2], arm[5]
    rail_actuator, rail_controls, rail_index = rail
    for a in range(tau.size):
        ctrl[actuators[a]] = tau[a]
        last_tau[a] = tau[a]
    for held in range(held_steps + 1):  # the control step's own half step, then the held ones
        if rail_actuator >= 0:
            ctrl[rail_actuator] = rail_controls[rail_index + held]
        if held > 0:  # a whole step: ``first_half``, then ``mj_step2`` (``mj_step``, bit for bit)
            first_half(calls, model, data, world, penalty)
        void_call(calls.step2, (model, data))
        physics_step_done(
            world, soil, s, timestep_s, soil_every, cell_area_m2, soil_constants, penalty
        )
    s[STEPS] += 1.0


@kernel(inline=True)
def physics_step_done(
    world: Any, soil: Any, s: np.ndarray, timestep_s: float, soil_every: int,
    cell_area_m2: float, soil_constants: Any, penalty: bool,
) -> None:  # fmt: skip
    """After a physics step: the penalty forces' sensors, the clock (``s[TIME_S]``), and
    every ``soil_every``-th physics step the soil wiped (``SoilMap.apply_pad``)."""
    sensordata = world[10]
    contact_force_adr, all_site_xpos = world[15], world[16]
    cell_force_0, cell_normal_n = world[19][7], world[19][8]
    (removed, pressed, uv_at_index0_m, touch_sites, soil_origin_0, R_0Q, cells_uv_prev,
     touch_adr) = soil  # fmt: skip
    soil_cell_m, cell_side_m, threshold_pa, removal = soil_constants
    if penalty:
        penalty_sensed(sensordata, touch_adr, contact_force_adr, cell_force_0, cell_normal_n)
    s[TIME_S] = s[TIME_S] + timestep_s  # as mj_step2 advances it
    s[PHYSICS_STEPS] += 1.0
    if int(s[PHYSICS_STEPS]) % soil_every == 0:
        cells_uv = sites_on_plane_uv(all_site_xpos, touch_sites, soil_origin_0, R_0Q)
        slide_m = distances_m(cells_uv, cells_uv_prev)
        cells_uv_prev[:] = cells_uv
        pressure_pa = np.empty(touch_adr.size)
        for k in range(touch_adr.size):
            pressure_pa[k] = sensordata[touch_adr[k]] / cell_area_m2
        wipe(
            removed, pressed, cells_uv, pressure_pa, slide_m, uv_at_index0_m, soil_cell_m,
            cell_side_m, threshold_pa, removal,
        )  # fmt: skip


@kernel(inline=True)
def true_columns(row: np.ndarray, world: Any, soil: Any, columns: Any, radius_m: float,
                 half_side_m: float) -> None:  # fmt: skip
    """The log row's true contact force, the pad's true top and the links' force
    (``TrialLoop._fill_row``); ``columns``: where the three go."""
    sensordata, contact_force_adr, all_site_xpos, all_site_xmat = (
        world[10],
        world[15],
        world[16],
        world[17],
    )
    link_force_adr, touch_sites, touch_adr = world[18], soil[3], soil[7]
    force_column, top_column, link_column = columns
    for k in range(3):
        row[force_column + k] = sensordata[contact_force_adr + k]
    row[top_column] = contact_top_m(
        all_site_xpos, all_site_xmat, touch_sites, sensordata, touch_adr, radius_m, half_side_m
    )
    row[link_column] = links_force_n(sensordata, link_force_adr)


@kernel()
def _sweep_steps(
    max_steps: int, calls: MujocoCalls, model: int, data: int, s: np.ndarray, c: np.ndarray,
    world: Any, arm: Any, dyn: Any, est: Any, law: Any, sup: Any, felt: Any, soil: Any,
    row_io: Any,
) -> tuple[int, int, bool]:  # fmt: skip
    """Up to ``max_steps`` steady sweep steps (the module's docstring): the steps run, the log
    rows written, and whether the step handed back is begun (the cells' planes, which depend
    on the positions of the step before, and MuJoCo's first half step, done).
    ``s`` (``LAST_T_S`` ...) is updated in place; ``c`` holds constants."""
    warnings, bad_warnings, joint_range_rad = world[13], world[14], arm[6]
    penalty = c[_PENALTY] > 0.0
    (p_NS, kp, ki_dt, kd, integral_limit, integral, posture_q, torque_limit, last_tau) = law
    (plane_origin_0, R_0P, R_work, limits, vertices_uv_m, seg_start_s, seg_duration_s,
     seg_speed_m_s, seg_ramp_s, seg_pass, clock) = sup  # fmt: skip
    (count, point_sum, normal_sum, last_seen_s, lag_s, map_origin_0, R_0M, u0_m, v0_m,
     map_cell_m) = felt  # fmt: skip
    row_origin_0, R_0R, rows_out = row_io
    # The callees' flags and the phase as a boolean and an integer: a literal (True, 3) is a
    # type of its own, for which Numba would compile the callee again here rather than take
    # the one warm_up compiled (in parallel, before this kernel).
    sweeping, hybrid, prioritise = bool(True), bool(True), bool(False)  # noqa: UP018
    phase = int(_SWEEP)
    log_every = int(c[_LOG_EVERY])
    zero2, no_rail = np.zeros(2), np.zeros(0)
    row = np.empty(rows_out.shape[1])
    row[:] = np.nan
    steps, rows, begun = 0, 0, False
    saved = (np.empty_like(est[3]), np.empty(6), np.empty(6), np.empty(3), np.empty(3))
    clock_next = np.empty_like(clock)  # the raster clock's step, kept if the step is the kernel's
    soil_constants = (c[_SOIL_CELL_M], c[_CELL_SIDE_M], c[_SOIL_THRESHOLD_PA], c[_SOIL_REMOVAL])
    true_at = (int(c[_TRUE_F_COLUMN]), int(c[_TRUE_TOP_COLUMN]), int(c[_TRUE_LINK_COLUMN]))
    load = (est[0], est[1], p_NS)  # the sweep's, held
    while steps < max_steps:
        t_s = s[TIME_S]
        if stopped(warnings, bad_warnings, t_s, c[_PATCH_T0_S], c[_MAX_DURATION_S]):
            break  # the Python path words the stop
        # --- the world's first half step and the robot's signals (TrialLoop.step) ---
        reading_F = first_half(calls, model, data, world, penalty)
        begun = True  # from here a step handed back is the Python path's to finish
        if not math.isfinite(reading_F.sum()):
            break
        # --- the stack (CleaningStack.step): the estimate, on a copy of its state ---
        (q_rad, qdot_rad_s, M, bias_q, wrench_S, force_S, p_0S, R_0S, J_tool, Jdot_qdot_tool,
         twist_tool) = sensed(
            reading_F, calls, arm, dyn, est, load, c[_TOOL_MASS_KG], c[_CONTROL_DT_S], saved
        )  # fmt: skip
        # --- the supervisor (Supervisor.step, _check_safety, _sweep) ---
        dt_s = t_s - s[LAST_T_S]
        saturated_s = s[SATURATED_S] + dt_s if s[WAS_SATURATED] > 0.0 else 0.0
        breach, _, _, _ = first_breach(
            force_S, 0.0, saturated_s, q_rad, qdot_rad_s,
            joint_range_rad, sweeping, -1.0, p_0S, R_0S, plane_origin_0, R_0P, limits,
        )  # fmt: skip
        # --- the raster's clock (RasterClock.advance, paced) and the pace (EdgeWatch.rate) ---
        clock_next[:] = clock
        plan_t_s = advance_clock(
            clock_next, t_s, s[TARGET_RATE], c[_PACE_SPEED_M_S], c[_PACE_ACCEL_M_S2],
            c[_PACE_JERK_M_S3],
        )  # fmt: skip
        hand_back = breach != Breach.NONE or plan_t_s >= c[_PLAN_DURATION_S]
        hand_back = hand_back or wrench_S[2] < c[_LOST_N]
        target_rate = 1.0  # without an edge watch, or with one that cannot slow
        if not hand_back:
            segment, uv_m, uv_dot_m_s, uv_ddot_m_s2 = segment_sample(
                vertices_uv_m, seg_start_s, seg_duration_s, seg_speed_m_s, seg_ramp_s, plan_t_s
            )
            rate = clock_next[CLOCK_RATE]
            if not (rate == 1.0 and clock_next[CLOCK_RATE_DOT] == 0.0):
                paced_rates(uv_dot_m_s, uv_ddot_m_s2, clock_next)
            if c[_EDGE_ACTIVE] > 0.0:
                near = edge_near(
                    lag_s, last_seen_s, u0_m, v0_m, map_cell_m, map_origin_0, R_0M,
                    plane_origin_0, R_0P, uv_m, uv_dot_m_s, c[_EDGE_BEHIND_M],
                    c[_EDGE_AHEAD_M], c[_EDGE_ACROSS_M], c[_EDGE_LAG_S], t_s - c[_OWN_PASS_S],
                )  # fmt: skip
                target_rate = rate if near < 0 else (c[_SLOW_RATE] if near == 1 else 1.0)
            if c[_GAP_ACTIVE] > 0.0:  # a gap felt or reached, or ground
                behind_m = cop_behind_m(wrench_S, uv_dot_m_s, R_0P, R_0S, c[_GAP_LEAST_N])
                hand_back = abs(behind_m) > c[_GAP_OFFSET_M] or gap_under_pad(  # risen: Python's
                    lag_s, u0_m, v0_m, map_cell_m, map_origin_0, R_0M, p_0S, c[_GAP_REACH_M]
                )
        if hand_back:  # the step is the Python path's: undo the estimate
            undo_estimate(est, saved)
            break
        clock[:] = clock_next
        s[TARGET_RATE] = target_rate
        if clock[CLOCK_RATE] < 1.0:
            s[SLOWED_S] += dt_s
        x = min(max((t_s - c[_RAMP_T0_S]) / c[_RAMP_S], 0.0), 1.0)
        ramp = x * x * (3.0 - 2.0 * x)
        force_set_n = c[_RAMP_FROM_N] + (c[_TASK_FORCE_N] - c[_RAMP_FROM_N]) * ramp
        target_p_0, target_v_0, target_a_0, target_R_0 = projected_target(
            plane_origin_0, R_0P, uv_m, uv_dot_m_s, uv_ddot_m_s2, p_0S, R_0S, R_work
        )
        # --- the stack again: the touch map (_feel), the law ---
        measured_n = wrench_S[2]
        if measured_n >= c[_THRESHOLD_N]:
            lag = felt_lag_s(
                wrench_S, target_v_0, target_a_0, c[_EDGE_SPEED_M_S], c[_EDGE_LAG_ACCEL_M_S2]
            )
            fuse_felt(count, point_sum, normal_sum, last_seen_s, lag_s, map_origin_0, R_0M,
                       u0_m, v0_m, map_cell_m, p_0S, R_0S, measured_n, c[_FORCE_N],
                       c[_STIFFNESS_N_M], t_s, lag)  # fmt: skip
        tau, saturated, _ = hybrid_law(
            p_0S, R_0S, J_tool, Jdot_qdot_tool, twist_tool, M, bias_q, q_rad, qdot_rad_s,
            target_p_0, target_v_0, target_a_0, target_R_0, hybrid, wrench_S, force_set_n, zero2,
            kp, ki_dt, kd, integral_limit, integral, not s[WAS_SATURATED] > 0.0,
            c[_POSITION_KD], c[_DAMPING], posture_q, c[_POSTURE_KP], c[_POSTURE_KD],
            torque_limit, prioritise,
        )  # fmt: skip
        est[8][:] = wrench_S  # the estimator's last estimate
        s[LAST_T_S], s[SATURATED_S] = t_s, saturated_s
        s[WAS_SATURATED] = 1.0 if saturated else 0.0
        # --- the world's second half step, the soil, the log row ---
        second_half(
            tau, calls, model, data, world, arm, last_tau, soil, s, c[_TIMESTEP_S],
            int(c[_SOIL_EVERY]), c[_CELL_AREA_M2], soil_constants, penalty, int(c[_HELD_STEPS]),
            (-1, no_rail, 0),  # the rail at rest
        )  # fmt: skip
        steps += 1
        begun = False
        if int(s[STEPS]) % log_every == 0:
            fill_row(
                row, t_s, phase, int(c[_PATCH]), seg_pass[segment] + int(c[_FIRST_PASS]),
                c[_FORCE_N], wrench_S, force_S, p_0S, R_0S,
                pad_top_m(p_0S, R_0S, c[_PAD_HALF_WIDTH_M]), uv_m, row_origin_0, R_0R,
                q_rad, tau,
            )  # fmt: skip
            true_columns(row, world, soil, true_at, c[_CONTACT_RADIUS_M], 0.5 * c[_CELL_SIDE_M])
            rows_out[rows] = row
            rows += 1
    return steps, rows, begun
