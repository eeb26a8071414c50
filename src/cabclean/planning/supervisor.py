"""The phases of a trial and the safety monitor (Sec. 3.3).

move -> approach -> contact -> sweep -> retract -> done, or -> abort (a retract with a reason),
for one patch; between the patches of two stations the job (``cabclean.stack``) adds ``rail``.
The approach is position controlled along the plane normal at a bounded speed until the filtered
force crosses a threshold for a debounce time; then the law switches to hybrid force/motion
control and the force set point ramps up smoothly before the sweep starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from cabclean.config import SafetyConfig, TaskConfig
from cabclean.control.frames import cross
from cabclean.control.hybrid import MotionTarget, SurfaceMotion
from cabclean.control.torque_force import ForceAgreement
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import dot, mat_vec
from cabclean.planning.first_contact import FirstContact
from cabclean.planning.free_motion import (
    FreeLine,
    free_line,
    retract_line,
    rotation_angle_rad,
    smoothstep,
)
from cabclean.planning.gap_feel import GapFeel
from cabclean.planning.learned_surface import SurfaceAhead
from cabclean.planning.pace import EdgeWatch, RasterClock
from cabclean.planning.projection import project_reference
from cabclean.planning.raster import RasterPlan, RasterSample
from cabclean.prior import PriorKnowledge, ReferencePlane

UNFILTERED = "(F/T, unfiltered)"  # the force limits' signal: the log's sensor_raw_* columns
NO_CONTACT_TRAVEL_M = 0.25  # approach this far past the expected surface before giving up
SATURATION_LIMIT_S = 0.05  # torques pinned at their limits this long: the arm is overwhelmed
TORQUE_SLOW_RATE = 0.5  # the raster's pace while the torques give up speed (torque_priority) ...
TORQUE_SLOW_HOLD_S = 0.5  # ... and this long after they last did
JOINT_LIMIT_MARGIN_RAD = 0.02
# An abort's retract first lets go of the surface: its line starts this far back along the tool
# axis, a step the motion loop closes at once (position_kp x 1 cm = 16 m/s^2) where the line's
# own start is gentle. The true force then falls under 1 N in 30-54 ms rather than 59-124 ms
# (the 3 cm gap; seed 1, trials 143 and 166 of the soak), and stays over the limit for 4 ms
# after the stop rather than 7 (trial 166), 8 rather than 16 (trial 143).
ABORT_RELEASE_M = 0.01
APPROACH_HOLD_S = 0.4  # the approach first holds the tool still, so the sensor can be zeroed
APPROACH_RAMP_S = 0.2  # then ramps up to the approach speed
TARE_AT_S = 0.35  # zero the sensor this far into the hold, once the move's transient is gone
SEARCH_DEPTH_M = 0.03  # a lost contact is searched for this far past where it was lost


class Phase(IntEnum):
    """Values index ``cabclean.log.PHASES``."""

    MOVE = 0
    APPROACH = 1
    CONTACT = 2
    SWEEP = 3
    RETRACT = 4
    DONE = 5
    ABORT = 6
    RAIL = 7  # between stations: the base rides its rail, the tool held off the surface


class Observation(NamedTuple):
    """What the supervisor sees each step: the robot's own signals only."""

    t_s: float
    p_0S: np.ndarray  # (3,) contact frame origin
    R_0S: np.ndarray  # (3, 3)
    wrench_S: np.ndarray  # (6,) filtered wrench the pad applies, about S, tool axes
    force_unfiltered_S: np.ndarray  # (3,) its force before the low-pass and less the tool's
    # inertial force (``ContactWrenchEstimator.contact_force_S``), for the force limits
    sensor_stale_s: float  # how long the F/T sensor has given no finite value or new sample
    saturated: bool  # the last step's torques hit a limit
    q_rad: np.ndarray
    qdot_rad_s: np.ndarray
    joint_range_rad: np.ndarray  # (n, 2)
    tau_nm: np.ndarray  # (n,) the torques the last step commanded, clipped to their limits
    torque_limit_nm: np.ndarray  # (n,) the limits they are held to
    motion_scale: float = 1.0  # the fraction of the motion axes' torques the last step kept
    # The normal force the joint torques imply less the sensed one (``control.torque_force``;
    # NaN: not estimated)
    force_difference_n: float = math.nan


class StopPoint(NamedTuple):
    """Where a stop came: its phase, the raster's time then (0 before the sweep) and S."""

    phase: Phase
    plan_t_s: float
    p_0S: np.ndarray  # (3,)


class ArmLimits(NamedTuple):
    """What the safety monitor knows of the arm: its joints' names and their top speed."""

    joint_names: tuple[str, ...]
    max_joint_speed_rad_s: float


class Command(NamedTuple):
    phase: Phase
    target: MotionTarget
    force_n: float | None  # None: pure motion control
    pass_index: int
    ref_uv_m: np.ndarray  # (2,) the raster reference (the start point outside the sweep)
    tare: bool = False  # zero the F/T estimate now (the tool is at rest, facing the surface)
    gain_share: float = 1.0  # the force and moment loops' kp and ki at this share of theirs
    tilt_held: bool = False  # the moment loops hold the pad's tilt at ``target.R_0`` (a gap)


class Turn:
    """The rotation from ``R_a`` to ``R_b`` about one fixed axis, at any share of the way (a
    free move's, ``Supervisor._move_target``): its angle and axis found once, not at each of
    the move's steps."""

    def __init__(self, R_a: np.ndarray, R_b: np.ndarray) -> None:
        self.R_a, self.R_b = R_a, R_b
        R_rel = R_b @ R_a.T
        self.angle_rad = np.arccos(np.clip(0.5 * (np.trace(R_rel) - 1.0), -1.0, 1.0))
        axis = np.array(
            [R_rel[2, 1] - R_rel[1, 2], R_rel[0, 2] - R_rel[2, 0], R_rel[1, 0] - R_rel[0, 1]]
        )
        norm = np.linalg.norm(axis)
        self._turns = self.angle_rad >= 1e-9 and norm > 0.0  # none: R_b at once (R_a ~ R_b)
        self._K = _skew(axis / norm) if self._turns else np.zeros((3, 3))

    def at(self, share: float) -> np.ndarray:
        """The rotation ``share`` (0 to 1) of the way from ``R_a`` (Rodrigues' formula)."""
        if not self._turns:
            return self.R_b.copy()
        K, a = self._K, share * self.angle_rad
        return (np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K) @ self.R_a


def line_targets(
    times_s: np.ndarray, target_at: Callable[[float], tuple[MotionTarget, float] | None]
) -> tuple[np.ndarray, np.ndarray] | None:
    """``target_at``'s targets and set points at ``times_s`` up to the first it gives none
    for, a row each (``SteadyLine.targets``: p, v, a, R_0 by rows; ``set_points_n``); None if
    it gives none for the first."""
    targets = np.empty((times_s.size, 18))
    set_points_n = np.empty(times_s.size)
    k = 0
    for t_s in times_s.tolist():
        at = target_at(t_s)
        if at is None:
            break
        target, set_points_n[k] = at
        targets[k] = np.concatenate([target.p_0, target.v_0, target.a_0, target.R_0.ravel()])
        k += 1
    return None if k == 0 else (targets[:k], set_points_n[:k])


# The contact's target is S's projection of the raster's start, made in the step from where S
# is (``Supervisor._projected``): a compiled step (``sim.fast_moves``) projects it there.
_PROJECTED_IN_STEP = MotionTarget(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((3, 3)))


def free_motion_contact(force_S: np.ndarray, limit_n: float) -> str | None:
    """Why a free move must stop: a force on the tool (``force_S``, tool axes) above the limit
    (it has hit something)."""
    fx, fy, fz = force_S.tolist()
    force_n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if force_n > limit_n:
        return f"a force of {force_n:.1f} N on the tool during a free move (limit {limit_n:.1f} N)"
    return None


def facing_orientation(plane: ReferencePlane) -> np.ndarray:
    """Tool axes facing a reference plane: z along n, x down the plane, y across."""
    R = plane.R_0P
    return np.column_stack([-R[:, 1], R[:, 0], R[:, 2]])


def facing_normal(R_0: np.ndarray, normal_0: np.ndarray) -> np.ndarray:
    """``R_0`` turned the least way (about ``z x normal``) so its z is the unit ``normal_0``."""
    z_0 = R_0[:, 2]
    axis = np.cross(z_0, normal_0)
    sin_a, cos_a = float(np.linalg.norm(axis)), float(z_0 @ normal_0)
    if sin_a < 1e-12:
        return R_0.copy()
    K = _skew(axis / sin_a)
    return (np.eye(3) + sin_a * K + (1.0 - cos_a) * K @ K) @ R_0


def approach_orientation(
    R_work: np.ndarray, normal_0: np.ndarray | None, facing: str
) -> np.ndarray:
    """The pad's orientation on the approach (``task.approach_facing``): ``R_work`` facing the
    plane; or turned to face the coarse shape's normal ``normal_0`` under the first vertex,
    wholly (``normal``) or only its lean, its part in the plane of the tool's x and z axes
    (``lean``: turned about the tool's y, level across the front). No normal: ``R_work``."""
    if facing == "plane" or normal_0 is None:
        return R_work
    if facing == "lean":
        normal_0 = normal_0 - float(normal_0 @ R_work[:, 1]) * R_work[:, 1]
        normal_0 = normal_0 / np.linalg.norm(normal_0)
    return facing_normal(R_work, normal_0)


def deeper_for_top_m(
    R_plan: np.ndarray, R_0: np.ndarray, normal_0: np.ndarray, half_width_m: float
) -> float:
    """How much deeper along ``normal_0`` S must be for the pad's highest corner
    (``pad_top_m``) at the orientation ``R_0`` to be no higher than at ``R_plan``, the one the
    plan kept under the wash line: the corner's rise over the fall of S per metre of depth;
    0 where it does not rise or the normal does not point down (a front leaning back)."""
    rise_m = half_width_m * (
        abs(R_0[2, 0]) + abs(R_0[2, 1]) - abs(R_plan[2, 0]) - abs(R_plan[2, 1])
    )
    fall = -float(normal_0[2])
    return rise_m / fall if rise_m > 0.0 and fall > 0.0 else 0.0


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class SteadySweep(NamedTuple):
    """The supervisor's part of a steady sweep step (``Supervisor.steady_step``): what a
    compiled step (``sim.fast_sweep``) runs ``first_breach``, the raster's clock and sample,
    the edge watch's pace, the gap feel's ``cop_behind_m`` and ``projected_target`` on, and
    the set point's ramp."""

    last_t_s: float  # the last step's time
    saturated_s: float  # how long the torques have been at their limits
    clock: np.ndarray  # the raster clock's state (``RasterClock.state``), advanced in place
    target_rate: float  # the rate the clock heads for at the next step (1: the plan's speed)
    slowed_s: float  # sweep time spent below the plan's speed so far
    clock_bounds: tuple[float, float, float]  # its ramps': the plan's speed, accel, jerk
    ramp_from_n: float  # the set point's ramp (the sweep's, from a re-acquired contact) ...
    ramp_t0_s: float
    ramp_s: float
    force_n: float  # ... to the task's set point
    held_force_n: float  # the set point at the ramp's end, which the sweep holds
    contact_lost_n: float  # a filtered force under this starts a search
    plan: RasterPlan
    plane: ReferencePlane  # the patch's
    R_work: np.ndarray  # (3, 3)
    limits: np.ndarray  # ``safety_limits``
    pad_half_width_m: float  # for ``pad_top_m``
    edges: EdgeWatch | None
    gap_feel: GapFeel | None


class SteadyLine(NamedTuple):
    """The supervisor's part of a steady line step (``Supervisor.steady_line``): a free move
    to the approach's start, the approach or a lift-off, each under pure motion control, for a
    compiled step (``sim.fast_moves``) that follows ``targets`` and hands back the first step
    a check of the phase would act on."""

    phase: Phase  # MOVE, APPROACH, CONTACT or RETRACT
    targets: np.ndarray  # (k, 18) S's target at the next k steps: p, v, a (world), R_0 by rows
    # (the contact's: none, projected from ``start_sample`` in the step)
    set_points_n: np.ndarray  # (k,) the normal force's at those steps (0: none, pure motion)
    last_t_s: float  # the last step's time
    saturated_s: float  # how long the torques have been at their limits (the approach's)
    free_air_S: np.ndarray  # (3,) what the sensor read in free air (``_untared``)
    free_move_limit_n: float  # a free move's force limit (``free_motion_contact``)
    contact_threshold_n: float  # the approach's touch, over free air (debounced in Python)
    plane: ReferencePlane  # the patch's, for ``first_breach``
    limits: np.ndarray  # ``safety_limits``
    pad_half_width_m: float  # for ``pad_top_m``
    ref_uv_m: np.ndarray  # (2,) the log's reference: the raster's start
    start_sample: tuple[np.ndarray, np.ndarray, np.ndarray]  # the raster's at 0: uv, its rates
    R_work: np.ndarray  # (3, 3) for ``projected_target``


class Supervisor:
    """Turns the plan and the robot's signals into one command per control step."""

    def __init__(
        self,
        prior: PriorKnowledge,
        plan: RasterPlan,
        task: TaskConfig,
        safety: SafetyConfig,
        arm: ArmLimits,
        pad_width_m: float,
        ahead: SurfaceAhead | None = None,
        edges: EdgeWatch | None = None,
        pad_stiffness_n_m: float | None = None,
        gap_feel: GapFeel | None = None,
        agreement: ForceAgreement | None = None,
    ) -> None:
        """``pad_width_m``: the side of the square pad, whose upper edge stays under the wash
        line; ``ahead``: the learned surface's motion along the raster, fed forward in the
        sweep; ``edges``: where the raster slows for edges felt before (``planning.pace``);
        ``pad_stiffness_n_m``: the pad's, which ``task.adaptive_contact`` weighs the stiffness
        felt at the first contact against (``planning.first_contact``; None: not adapted);
        ``gap_feel``: the feel for gaps reached (``planning.gap_feel``; None: not felt);
        ``agreement``: the sweep's check of the joint torques' normal force against the
        sensor's (``control.torque_force``, ``safety.force_disagreement_factor``; None: none)."""
        self.prior = prior
        self.ahead = ahead
        self.edges = edges
        self.gap_feel = gap_feel
        self.arm = arm
        self.plan = plan
        self.task = task
        self.safety = safety
        self.phase = Phase.MOVE
        self.finished = False
        self.abort_reason: str | None = None
        self.stop: StopPoint | None = None  # where the stop of ``abort_reason`` came
        self.contact_loss_events = 0
        self.contact_lost_s = 0.0
        self._tared = False
        # What the sensor reads in free air until the approach zeroes it (``_untared``).
        self._free_air_S: np.ndarray | None = None
        self._search: tuple[float, float, np.ndarray] | None = None  # depth, start, orientation
        self._ramp_t0_s = -np.inf  # a re-acquired contact ramps its set point up from here
        self.R_work = facing_orientation(prior.plane)
        self.R_approach = approach_orientation(
            self.R_work, prior.start_normal_0, task.approach_facing
        )  # the pad's orientation on the free move and the approach
        start_uv = plan.vertices_uv_m[0]
        self.start_uv_m = start_uv.copy()
        approach_depth_m = (
            prior.expected_start_depth_m
            - task.standoff_m
            + deeper_for_top_m(self.R_work, self.R_approach, prior.plane.normal, 0.5 * pad_width_m)
        )
        self.p_start_0 = prior.plane.to_world(start_uv[0], start_uv[1], approach_depth_m)
        self._line: FreeLine | None = None
        self._R_from = self.R_work
        self._turn: Turn | None = None  # a free move's, made as it starts (``_move``)
        self._phase_t0_s = 0.0
        self._above_threshold_s = 0.0
        self._saturated_s = 0.0
        self._ramp_from_n = 0.0
        self._hold_0 = self.p_start_0
        self._last_t_s: float | None = None
        self._limits = safety_limits(prior, task, safety, arm, pad_width_m)
        self.clock = RasterClock(0.0, task)  # the raster's time, from the sweep's start
        self._target_rate = 1.0
        self._torque_slow_until_s = -math.inf  # the raster slowed for the torques until then
        self.slowed_s = 0.0  # sweep time spent below the plan's speed
        self.first_contact = (
            FirstContact(pad_stiffness_n_m, task.contact_threshold_n)
            if task.adaptive_contact and pad_stiffness_n_m is not None
            else None
        )
        self._touched_at: tuple[float, float] | None = None  # the last step's, from the touch
        self._ramp_s = task.force_ramp_s  # the contact's force ramp
        self.agreement = agreement
        self.force_parting_n = math.nan  # the last step's, of ``agreement`` (NaN: not judged)

    def request_abort(self, reason: str, obs: Observation) -> None:
        """Stop: retract from where the tool is and end the trial with ``reason``."""
        if self.abort_reason is None:
            self.abort_reason = reason
            plan_t_s = self.clock.plan_t_s if self.phase == Phase.SWEEP else 0.0
            self.stop = StopPoint(self.phase, plan_t_s, obs.p_0S.copy())
            self._start_retract(obs, Phase.ABORT)

    def hand_over_stop(self) -> None:
        """The stop's retract has ended and the job recovers from it (``planning.recovery``):
        this supervisor is done, as after a lift-off, and its stop no longer the job's."""
        assert self.finished and self.phase == Phase.ABORT, "a stop retracted from"
        self.phase = Phase.DONE
        self.abort_reason = None

    def steady_step(self, t_s: float) -> SteadySweep | None:
        """The state of the step at ``t_s`` if it is one of the steady sweep's: in contact, no
        learned surface fed forward and no stop asked, the raster not slowed for the torques
        nor for a gap and the set point's ramp done; else None. Safety, the raster's end, a
        lost contact and a gap felt are the step's own to find (``first_breach``, ...), and the
        pace over edges felt before its own to keep (``planning.pace``)."""
        if self.phase != Phase.SWEEP or self._search is not None:
            return None
        if self.ahead is not None or self.abort_reason is not None:
            return None
        if self.gap_feel is not None and not self.gap_feel.steady_at(t_s):
            return None
        if t_s < self._torque_slow_until_s:
            return None
        if t_s - self._ramp_t0_s < 0.5 * self.task.force_ramp_s:
            return None
        return self.sweep_state()

    def sweep_state(self) -> SteadySweep:
        """The state of ``steady_step`` whatever the next step, for compiling the kernel that
        runs on it ahead of a run."""
        task, plane = self.task, self.prior.plane
        return SteadySweep(
            self._last_t_s or 0.0, self._saturated_s, self.clock.state, self._target_rate,
            self.slowed_s, self.clock.bounds,
            self._ramp_from_n, self._ramp_t0_s, 0.5 * task.force_ramp_s, task.force_n,
            self._ramp_from_n + (task.force_n - self._ramp_from_n),  # ``_sweep``'s at ramp 1
            self.safety.contact_lost_n, self.plan, plane, self.R_work, self._limits,
            float(self._limits[_PAD_HALF_WIDTH_M]), self.edges, self.gap_feel,
        )  # fmt: skip

    def steady_steps_taken(
        self, t_s: float, saturated_s: float, target_rate: float, slowed_s: float
    ) -> None:
        """Steady sweep steps were taken elsewhere (a compiled sweep, which advanced the
        raster's clock), the last at ``t_s``: the torques then at their limits for
        ``saturated_s``, the clock heading for ``target_rate``, ``slowed_s`` spent slowed."""
        self._last_t_s = t_s
        self._saturated_s = saturated_s
        self._target_rate = target_rate
        self.slowed_s = slowed_s

    def steady_line(self, times_s: np.ndarray) -> SteadyLine | None:
        """The state of the steps at ``times_s`` (the next steps' times, in order) if the first
        is a steady line step: a free move under way, the approach (before its tare, within
        its travel), the contact's force ramp and settle or a lift-off, the first contact not
        adapted (``task.adaptive_contact``) and no stop asked; else None. Its targets end
        before the first step that ends the line or the contact's settle, tares or gives up."""
        if self.abort_reason is not None or self._free_air_S is None or self._last_t_s is None:
            return None
        if self.phase in (Phase.MOVE, Phase.RETRACT) and self._line is None:
            return None
        if self.phase in (Phase.APPROACH, Phase.CONTACT) and self.first_contact is not None:
            return None
        if self.phase not in (Phase.MOVE, Phase.APPROACH, Phase.CONTACT, Phase.RETRACT):
            return None
        table = line_targets(times_s, self._line_target)
        return None if table is None else self.line_state(*table)

    def line_state(self, targets: np.ndarray, set_points_n: np.ndarray) -> SteadyLine:
        """The state of ``steady_line`` with ``targets`` and ``set_points_n``, whatever the
        phase (for compiling the kernel that runs on it ahead of a run)."""
        free_air_S = np.zeros(3) if self._free_air_S is None else self._free_air_S
        start = self.plan.sample(0.0)
        return SteadyLine(
            self.phase, targets, set_points_n, self._last_t_s or 0.0, self._saturated_s,
            free_air_S, self.safety.force_limit_factor * self.task.force_n,
            self.task.contact_threshold_n, self.prior.plane, self._limits,
            float(self._limits[_PAD_HALF_WIDTH_M]), self.start_uv_m,
            (start.uv_m, start.uv_dot_m_s, start.uv_ddot_m_s2), self.R_work,
        )  # fmt: skip

    def _line_target(self, t_s: float) -> tuple[MotionTarget, float] | None:
        """The target and the force's set point of ``steady_line``'s phase at ``t_s``, as its
        step would give them; None where that step does more (the line or the settle ends,
        the approach tares or gives up)."""
        if self.phase == Phase.MOVE:
            target, done = self._move_target(t_s)
            return None if done else (target, 0.0)
        if self.phase == Phase.APPROACH:
            elapsed_s, travel_m, speed = self._approach_travel(t_s)
            if self._tares_at(elapsed_s) or self._approach_gives_up(travel_m):
                return None
            n = self.prior.plane.normal
            p = self.p_start_0 + travel_m * n
            return MotionTarget(p, speed * n, np.zeros(3), self.R_approach), 0.0
        if self.phase == Phase.CONTACT:
            elapsed_s, force_n, transition_s = self._contact_ramp(t_s)
            return None if elapsed_s >= transition_s else (_PROJECTED_IN_STEP, force_n)
        assert self._line is not None, "a retract starts with its line"
        p, v, a, done = self._line.at(t_s)
        return None if done else (MotionTarget(p, v, a, self._R_from), 0.0)

    def line_steps_taken(self, t_s: float, saturated_s: float) -> None:
        """Steady line steps were taken elsewhere (``sim.fast_moves``), the last at ``t_s``;
        in contact or near it (the approach, the contact) the torques were then at their
        limits for ``saturated_s``, and on the approach its force under the touch's
        threshold."""
        self._last_t_s = t_s
        if self.phase in (Phase.APPROACH, Phase.CONTACT):
            self._saturated_s = saturated_s
        if self.phase == Phase.APPROACH:
            self._above_threshold_s = 0.0

    def step(self, obs: Observation) -> Command:
        dt = 0.0 if self._last_t_s is None else obs.t_s - self._last_t_s
        self._last_t_s = obs.t_s
        if self._free_air_S is None:  # the tool at rest where the job or a retract left it
            self._free_air_S = obs.wrench_S[:3].copy()
        if self.phase in (Phase.APPROACH, Phase.CONTACT, Phase.SWEEP):
            self._check_safety(obs, dt)
        elif self.phase == Phase.MOVE:
            limit_n = self.safety.force_limit_factor * self.task.force_n
            reason = free_motion_contact(self._untared(obs), limit_n)
            if reason is not None:
                self.request_abort(reason, obs)
        if self.phase == Phase.MOVE:
            return self._move(obs)
        if self.phase == Phase.APPROACH:
            return self._approach(obs, dt)
        if self.phase == Phase.CONTACT:
            return self._contact(obs)
        if self.phase == Phase.SWEEP:
            return self._sweep(obs, dt)
        return self._retract(obs)

    # --- phases -----------------------------------------------------------------------------

    def _move(self, obs: Observation) -> Command:
        if self._line is None:
            turn_rad = rotation_angle_rad(obs.R_0S, self.R_approach)
            self._line = free_line(obs.p_0S, self.p_start_0, obs.t_s, self.task, turn_rad)
            self._R_from = obs.R_0S.copy()
            self._turn = Turn(self._R_from, self.R_approach)
        target, done = self._move_target(obs.t_s)
        if done:
            self._enter(Phase.APPROACH, obs.t_s)
            self._free_air_S = obs.wrench_S[:3].copy()  # at rest facing the surface
        return Command(Phase.MOVE, target, None, -1, self.start_uv_m)

    def _move_target(self, t_s: float) -> tuple[MotionTarget, bool]:
        """The free move's target at ``t_s`` on its line, and whether the line has ended."""
        assert self._line is not None, "a free move starts with its line"
        p, v, a, done = self._line.at(t_s)
        assert self._turn is not None, "a free move starts with its turn"
        R = self._turn.at(self._line.fraction(t_s))
        return MotionTarget(p, v, a, R), done

    def _approach_travel(self, t_s: float) -> tuple[float, float, float]:
        """The approach's time in its phase at ``t_s``, its planned travel along n and its
        speed: a hold, a smoothstep ramp up to ``task.approach_speed_m_s``, then a cruise."""
        elapsed_s = t_s - self._phase_t0_s
        x = min(max((elapsed_s - APPROACH_HOLD_S) / APPROACH_RAMP_S, 0.0), 1.0)
        moving_s = max(elapsed_s - APPROACH_HOLD_S - APPROACH_RAMP_S, 0.0)
        speed = self.task.approach_speed_m_s * smoothstep(x)
        travel_m = self.task.approach_speed_m_s * (
            APPROACH_RAMP_S * (x**3 - 0.5 * x**4) + moving_s
        )  # the integral of the smoothstep ramp, then cruise
        return elapsed_s, travel_m, speed

    def _approach(self, obs: Observation, dt: float) -> Command:
        n = self.prior.plane.normal
        elapsed_s, travel_m, speed = self._approach_travel(obs.t_s)
        if self.first_contact is not None:
            travel_m, speed = self._felt_approach(obs, travel_m, speed)
        p = self.p_start_0 + travel_m * n
        if self._approach_gives_up(travel_m):
            self.request_abort(
                f"no contact within {self.task.standoff_m + NO_CONTACT_TRAVEL_M:.2f} m of the "
                "approach start",
                obs,
            )
            return self._retract(obs)
        assert self._free_air_S is not None, "taken at the first step"
        # Until the tare, a contact is a force beyond what the sensor read in free air: an
        # untared bias over the threshold is none (seed 1, trials 684 and 733 of the 1000: a
        # bias of -2.0 and -2.1 N read as a touch at once, the force loop then drove the pad
        # through free air into a stiff surface at 0.17 m/s, 1.17x and 1.14x the limit).
        if obs.wrench_S[2] - self._free_air_S[2] > self.task.contact_threshold_n:
            self._above_threshold_s += dt
        else:
            self._above_threshold_s = 0.0
        if self._above_threshold_s >= self.task.contact_debounce_s:
            self._ramp_from_n = float(obs.wrench_S[2])
            self._hold_0 = obs.p_0S.copy()
            self._free_air_S = np.zeros(3)  # in contact the limits judge the force as read
            if self.first_contact is not None:
                self._ramp_s = self.first_contact.ramp_s(self.task.force_ramp_s)
            self._enter(Phase.CONTACT, obs.t_s)
            return self._contact(obs)
        target = MotionTarget(p, speed * n, np.zeros(3), self.R_approach)
        tare = self._tares_at(elapsed_s)
        self._tared = self._tared or tare
        if tare:
            self._free_air_S = np.zeros(3)  # the next reading is zeroed
        return Command(Phase.APPROACH, target, None, -1, self.start_uv_m, tare)

    def _felt_approach(
        self, obs: Observation, travel_m: float, speed: float
    ) -> tuple[float, float]:
        """The approach's travel and speed from the touch on, at the first contact's share of
        the speed (``planning.first_contact``), and the stiffness felt meanwhile."""
        first = self.first_contact
        assert first is not None, "with task.adaptive_contact"
        if self._touched_at is not None:  # the share of the speed the ramp has reached
            t0_s, travel_0_m = self._touched_at
            speed = speed * first.speed_share
            travel_m = travel_0_m + speed * (obs.t_s - t0_s)
            self._touched_at = (obs.t_s, travel_m)
        if self._tared:  # an untared force is no touch
            first.felt(float(obs.wrench_S[2]), travel_m)
        if first.touched and self._touched_at is None:
            self._touched_at = (obs.t_s, travel_m)
        return travel_m, speed

    def _contact_ramp(self, t_s: float) -> tuple[float, float, float]:
        """The contact's time in its phase at ``t_s``, its set point on the ramp from the force
        at the touch to the task's, and the ramp's and the settle's length."""
        elapsed_s = t_s - self._phase_t0_s
        ramp = smoothstep(elapsed_s / self._ramp_s)
        force_n = self._ramp_from_n + (self.task.force_n - self._ramp_from_n) * ramp
        return elapsed_s, force_n, self._ramp_s + self.task.settle_s

    def _contact(self, obs: Observation) -> Command:
        elapsed_s, force_n, transition_s = self._contact_ramp(obs.t_s)
        if elapsed_s >= transition_s:
            self._enter(Phase.SWEEP, obs.t_s)
        target = self._projected(self.plan.sample(0.0), obs)
        share = 1.0
        if self.first_contact is not None:
            moment_nm = math.hypot(float(obs.wrench_S[3]), float(obs.wrench_S[4]))
            progress = smoothstep(elapsed_s / transition_s)
            share = self.first_contact.gain_share(progress, obs.t_s, moment_nm)
        return Command(Phase.CONTACT, target, force_n, -1, self.start_uv_m, gain_share=share)

    def _sweep(self, obs: Observation, dt: float) -> Command:
        """Follow the raster under hybrid control; where contact is lost, search for it.

        A search holds the tool's orientation and moves it along the raster under motion
        control, advancing along n at the approach speed for at most ``SEARCH_DEPTH_M`` past
        where contact was lost, until the force crosses the contact threshold again; the set
        point then ramps up from there.
        """
        plan_t_s = self.clock.advance(obs.t_s, self._target_rate)
        sample = self.clock.paced(self.plan.sample(plan_t_s))
        if self.edges is not None:
            self._target_rate = self.edges.rate(sample, self.clock.rate, obs.t_s)
        if obs.motion_scale < 1.0:  # the torques gave up speed (control.torque_priority)
            self._torque_slow_until_s = obs.t_s + TORQUE_SLOW_HOLD_S
        if obs.t_s < self._torque_slow_until_s:
            self._target_rate = min(self._target_rate, TORQUE_SLOW_RATE)
        elif self.edges is None:
            self._target_rate = 1.0
        if self.gap_feel is not None and self._search is None:
            self._feel_gap(obs, sample)
        if self.clock.rate < 1.0:
            self.slowed_s += dt
        if sample.finished:
            self._start_retract(obs, Phase.RETRACT)
            return self._retract(obs)
        force_n = float(obs.wrench_S[2])
        if self._search is None and force_n < self.safety.contact_lost_n:
            depth_m = float(self.prior.plane.to_plane(obs.p_0S)[2])
            self._search = (depth_m, obs.t_s, obs.R_0S.copy())
            self.contact_loss_events += 1
        elif self._search is not None and force_n > self.task.contact_threshold_n:
            self._search = None
            self._ramp_from_n, self._ramp_t0_s = force_n, obs.t_s
        if self._search is not None:
            self.contact_lost_s += dt
            return self._searching(sample, obs, self._search)
        ramp = smoothstep((obs.t_s - self._ramp_t0_s) / (0.5 * self.task.force_ramp_s))
        force_set_n = self._ramp_from_n + (self.task.force_n - self._ramp_from_n) * ramp
        if self.gap_feel is not None:
            force_set_n *= self.gap_feel.share(obs.t_s)
        target = self._projected(sample, obs)
        if self.ahead is not None:
            target = target._replace(surface=self._surface_ahead(plan_t_s))
        share = 1.0 if self.first_contact is None else self.first_contact.ceiling
        held = self.gap_feel is not None and self.gap_feel.crossing
        if held:
            assert self.gap_feel is not None and self.gap_feel.R_held_0 is not None, "crossing"
            target = target._replace(R_0=self.gap_feel.R_held_0)
        return Command(
            Phase.SWEEP, target, force_set_n, sample.pass_index, sample.uv_m, False, share, held
        )

    def _feel_gap(self, obs: Observation, sample: RasterSample) -> None:
        """A gap reached brakes the raster to the edge speed (``planning.gap_feel``); while the
        pad crosses it, the raster heads for no more."""
        gap = self.gap_feel
        assert gap is not None, "with task.gap_feel"
        R_0P = self.prior.plane.R_0P
        begins = gap.step(obs.t_s, obs.wrench_S, sample.uv_dot_m_s, R_0P, obs.p_0S, obs.R_0S)
        if begins and self.clock.rate > gap.slow_rate:
            self.clock.brake(gap.slow_rate, gap.brake_s)
        if gap.crossing:
            self._target_rate = min(self._target_rate, gap.slow_rate)

    def _searching(
        self, sample: RasterSample, obs: Observation, search: tuple[float, float, np.ndarray]
    ) -> Command:
        depth_m, t0_s, R_hold = search
        n = self.prior.plane.normal
        advance_m = min(self.task.approach_speed_m_s * (obs.t_s - t0_s), SEARCH_DEPTH_M)
        plane = self.prior.plane
        p = plane.to_world(sample.uv_m[0], sample.uv_m[1], depth_m + advance_m)
        speed_n = self.task.approach_speed_m_s if advance_m < SEARCH_DEPTH_M else 0.0
        v = plane.R_0P[:, :2] @ sample.uv_dot_m_s + speed_n * n
        a = plane.R_0P[:, :2] @ sample.uv_ddot_m_s2
        target = MotionTarget(p, v, a, R_hold)
        return Command(Phase.SWEEP, target, None, sample.pass_index, sample.uv_m)

    def _tares_at(self, elapsed_s: float) -> bool:
        """Whether the approach zeroes the sensor at ``elapsed_s`` into it: once, at rest."""
        return not self._tared and elapsed_s >= TARE_AT_S

    def _approach_gives_up(self, travel_m: float) -> bool:
        """Whether the approach has travelled past any surface it could have met."""
        return travel_m > self.task.standoff_m + NO_CONTACT_TRAVEL_M

    def _retract(self, obs: Observation) -> Command:
        assert self._line is not None, "a retract starts with its line"
        p, v, a, done = self._line.at(obs.t_s)
        if done:
            self.finished = True
            if self.phase == Phase.RETRACT:
                self.phase = Phase.DONE
        return Command(self.phase, MotionTarget(p, v, a, self._R_from), None, -1, self.start_uv_m)

    # --- helpers ----------------------------------------------------------------------------

    def _enter(self, phase: Phase, t_s: float) -> None:
        self.phase = phase
        self._phase_t0_s = t_s
        self._line = None
        if phase == Phase.SWEEP:
            self.clock = RasterClock(t_s, self.task)

    def _surface_ahead(self, plan_t_s: float) -> SurfaceMotion:
        """The learned surface's motion at the raster's time, in the sweep's time."""
        assert self.ahead is not None, "only with a learned surface"
        motion = self.ahead.at(plan_t_s)
        rate, rate_dot = self.clock.rate, self.clock.rate_dot
        if rate == 1.0 and rate_dot == 0.0:
            return motion
        return motion._replace(
            w_0=motion.w_0 * rate, alpha_0=motion.alpha_0 * rate**2 + motion.w_0 * rate_dot
        )

    def _start_retract(self, obs: Observation, phase: Phase) -> None:
        """A line off the surface along the plane's normal (``free_motion.retract_line``), at
        the orientation held; an abort's starts ``ABORT_RELEASE_M`` back along the tool axis."""
        self.phase = phase
        start = obs.p_0S.copy()
        if phase == Phase.ABORT:
            start -= ABORT_RELEASE_M * obs.R_0S[:, 2]
        end = start - self.task.retract_m * self.prior.plane.normal
        self._line = retract_line(start, end, obs.t_s, self.task)
        self._R_from = obs.R_0S.copy()

    def _untared(self, obs: Observation) -> np.ndarray:
        """The force for the limits: the unfiltered force less what the sensor read in free air
        (the filtered estimate at the supervisor's first step, then at the approach's start)
        until the approach zeroes it. An untared sensor carries its bias and the weight of
        anything the tool model lacks (an unmodelled 1.1 kg payload reads 10.6 N across the
        tool axis); judged as read, that stops a job in free air (seed 1, trial 54 of the soak:
        a "snag" at the approach's first step). A contact still adds its whole force at once."""
        assert self._free_air_S is not None, "taken at the first step"
        return obs.force_unfiltered_S - self._free_air_S

    def _projected(self, sample: RasterSample, obs: Observation) -> MotionTarget:
        plane = self.prior.plane
        p, v, a, R = projected_target(
            plane.origin_m, plane.R_0P, sample.uv_m, sample.uv_dot_m_s, sample.uv_ddot_m_s2,
            obs.p_0S, obs.R_0S, self.R_work,
        )  # fmt: skip
        return MotionTarget(p, v, a, R)

    def _check_safety(self, obs: Observation, dt: float) -> None:
        """Stop at the first limit the step breaks (``first_breach``), with its reason.

        The limits hold for the whole contact force, not its normal part alone (a pad that
        snags on an edge or in a gap loads the tool sideways), and act on the force before the
        low-pass filter: a snag raises the true force by 2 N a millisecond, and the filter's
        lag of about 5 ms would let it rise unseen.
        """
        self._saturated_s = self._saturated_s + dt if obs.saturated else 0.0
        searching_s = -1.0 if self._search is None else obs.t_s - self._search[1]
        breach, joint, value_a, value_b = first_breach(
            self._untared(obs), obs.sensor_stale_s, self._saturated_s, obs.q_rad,
            obs.qdot_rad_s, obs.joint_range_rad, self.phase == Phase.SWEEP, searching_s,
            obs.p_0S, obs.R_0S, self.prior.plane.origin_m, self.prior.plane.R_0P, self._limits,
        )  # fmt: skip
        if breach != Breach.NONE:  # the words are made only when a limit is crossed
            self.request_abort(
                self._breach_reason(Breach(breach), joint, value_a, value_b, obs), obs
            )
        elif self.agreement is not None and self.phase == Phase.SWEEP:
            self._check_force_agreement(obs, self.agreement)

    def _check_force_agreement(self, obs: Observation, agreement: ForceAgreement) -> None:
        """Stop the sweep when the normal force the joint torques imply and the sensed one
        part, their difference low-passed, by more than ``safety.force_disagreement_factor`` x
        the set point from their difference as the contact settled (``ForceAgreement``): the
        sensor drifts. Not judged while a lost contact is searched for."""
        self.force_parting_n = agreement(obs.force_difference_n)
        factor = self.safety.force_disagreement_factor
        assert factor is not None, "with the check"
        if self._search is not None:
            self.force_parting_n = math.nan
        limit_n = factor * self.task.force_n
        if abs(self.force_parting_n) > limit_n:
            self.request_abort(
                f"the joint torques' normal force and the F/T sensor's parted by "
                f"{self.force_parting_n:.1f} N since the contact settled (limit {limit_n:.1f} N)",
                obs,
            )

    def _breach_reason(
        self, breach: Breach, joint: int, value_a: float, value_b: float, obs: Observation
    ) -> str:
        limits = self._limits
        if breach == Breach.SENSOR_STALE:
            return f"no fresh F/T sensor data for {obs.sensor_stale_s:.3f} s"
        if breach == Breach.FORCE:
            return f"force {value_a:.1f} N above the limit {limits[_FORCE_N]:.1f} N {UNFILTERED}"
        if breach == Breach.SIDEWAYS:
            return (
                f"sideways force {value_a:.1f} N above {limits[_SIDEWAYS_N]:.1f} N {UNFILTERED} "
                "(the pad snagged)"
            )
        if breach == Breach.SATURATED:
            return self._saturation_reason(value_a, value_b, obs)
        name = self.arm.joint_names[joint] if joint >= 0 else ""
        if breach == Breach.JOINT_LIMIT:
            low, high = obs.joint_range_rad[joint]
            return (
                f"joint {name} at its position limit ({obs.q_rad[joint]:.3f} rad "
                f"in [{low:.3f}, {high:.3f}])"
            )
        if breach == Breach.JOINT_SPEED:
            return (
                f"joint {name} at {abs(obs.qdot_rad_s[joint]):.2f} rad/s, above "
                f"robot.max_joint_speed_rad_s = {self.arm.max_joint_speed_rad_s}"
            )
        if breach == Breach.CONTACT_LOST:
            return f"contact lost for over {self.safety.contact_loss_s:.2f} s"
        if breach == Breach.WASH_LINE:
            return (
                f"the pad's upper edge crossed the wash line at a height of {value_a:.3f} m "
                f"(line {limits[_WASH_LINE_M]:.3f} m)"
            )
        return f"left the region at (u, v) = ({value_a:.3f}, {value_b:.3f}) m"

    def _saturation_reason(self, saturated_s: float, force_n: float, obs: Observation) -> str:
        """The joint nearest its torque limit in the torques last applied (the log's row
        before the stop) and, when a force limit was crossed meanwhile, that force."""
        share = np.abs(obs.tau_nm) / obs.torque_limit_nm
        j = int(np.argmax(share))
        reason = (
            f"joint torques at their limits for {saturated_s:.3f} s ({self.arm.joint_names[j]} "
            f"at {obs.tau_nm[j]:.1f} N m of {obs.torque_limit_nm[j]:.1f} N m)"
        )
        if force_n == 0.0:
            return reason
        return f"{reason}; the force then {force_n:.1f} N {UNFILTERED}"


class Breach(IntEnum):
    """The safety limit a control step broke first, in the order ``first_breach`` checks."""

    NONE = 0
    SENSOR_STALE = 1
    SATURATED = 2  # past its time, or as a force limit is crossed
    FORCE = 3
    SIDEWAYS = 4
    JOINT_LIMIT = 5
    JOINT_SPEED = 6
    WASH_LINE = 7  # the pad's upper edge, in contact or near it
    CONTACT_LOST = 8  # the sweep only, as the region
    REGION = 9


# The entries of the supervisor's ``_limits`` vector (``safety_limits``).
_STALE_S, _FORCE_N, _SIDEWAYS_N, _SATURATED_S, _JOINT_MARGIN_RAD, _JOINT_SPEED_RAD_S = range(6)
_CONTACT_LOSS_S, _WASH_LINE_M, _U_MIN_M, _U_MAX_M, _V_MIN_M, _V_MAX_M = range(6, 12)
_PAD_HALF_WIDTH_M = 12


def safety_limits(
    prior: PriorKnowledge, task: TaskConfig, safety: SafetyConfig, arm: ArmLimits,
    pad_width_m: float,
) -> np.ndarray:  # fmt: skip
    """The limits ``first_breach`` checks, as one vector (entries ``_STALE_S`` ...)."""
    region, margin = prior.region, safety.region_margin_m
    return np.array([
        safety.sensor_stale_s, safety.force_limit_factor * task.force_n,
        safety.sideways_limit_factor * task.force_n, SATURATION_LIMIT_S, JOINT_LIMIT_MARGIN_RAD,
        arm.max_joint_speed_rad_s, safety.contact_loss_s, prior.wash_line_m,
        region.u_min_m - margin, region.u_max_m + margin, region.v_min_m - margin,
        region.v_max_m + margin, 0.5 * pad_width_m,
    ])  # fmt: skip


@kernel(args(VEC, MAT, "float64"), inline=True)
def pad_top_m(p_0S: np.ndarray, R_0S: np.ndarray, half_width_m: float) -> float:
    """Height (world z) of the highest corner of the square pad face centred at S: the corners
    lie at +-``half_width_m`` along the tool's x and y axes, so the highest rises
    ``half_width_m (|x_z| + |y_z|)`` above S."""
    return p_0S[2] + half_width_m * (abs(R_0S[2, 0]) + abs(R_0S[2, 1]))


@kernel(
    args(VEC, "float64", "float64", VEC, VEC, MAT, "boolean", "float64", VEC, MAT, VEC, MAT, VEC)
)
def first_breach(
    force_unfiltered_S: np.ndarray, sensor_stale_s: float, saturated_s: float, q_rad: np.ndarray,
    qdot_rad_s: np.ndarray, joint_range_rad: np.ndarray, sweeping: bool, searching_s: float,
    p_0S: np.ndarray, R_0S: np.ndarray, plane_origin_0: np.ndarray, R_0P: np.ndarray,
    limits: np.ndarray,
) -> tuple[int, int, float, float]:  # fmt: skip
    """The first limit broken (a ``Breach``), the joint it concerns (or -1) and up to two
    values for its reason. A force limit crossed while the torques are at their limits is the
    saturation's, with the force as its second value. ``searching_s``: how long a lost contact
    has been searched (< 0: none). The pad's upper edge (``pad_top_m``) stays under the wash
    line (world z) in every phase of contact; the sweep adds the search's length and the
    region."""
    fx, fy, fz = force_unfiltered_S[0], force_unfiltered_S[1], force_unfiltered_S[2]
    force_n = math.sqrt(fx * fx + fy * fy + fz * fz)
    sideways_n = math.hypot(fx, fy)
    if sensor_stale_s > limits[_STALE_S]:
        return Breach.SENSOR_STALE, -1, sensor_stale_s, 0.0
    over_n = 0.0  # the force over a limit, if one is
    if force_n > limits[_FORCE_N]:
        over_n = force_n
    elif sideways_n > limits[_SIDEWAYS_N]:
        over_n = sideways_n
    if saturated_s > limits[_SATURATED_S] or (saturated_s > 0.0 and over_n > 0.0):
        # Torques at their limits no longer control the force: what it does is their doing.
        return Breach.SATURATED, -1, saturated_s, over_n
    if force_n > limits[_FORCE_N]:
        return Breach.FORCE, -1, force_n, 0.0
    if sideways_n > limits[_SIDEWAYS_N]:
        return Breach.SIDEWAYS, -1, sideways_n, 0.0
    margin_rad = limits[_JOINT_MARGIN_RAD]
    for j in range(q_rad.size):  # an angle that is not a number is out of range too
        if not joint_range_rad[j, 0] + margin_rad <= q_rad[j] <= joint_range_rad[j, 1] - margin_rad:
            return Breach.JOINT_LIMIT, j, q_rad[j], 0.0
    for j in range(qdot_rad_s.size):
        if abs(qdot_rad_s[j]) > limits[_JOINT_SPEED_RAD_S]:
            return Breach.JOINT_SPEED, j, qdot_rad_s[j], 0.0
    top_m = pad_top_m(p_0S, R_0S, limits[_PAD_HALF_WIDTH_M])  # world z: up from the rail
    if top_m > limits[_WASH_LINE_M]:
        return Breach.WASH_LINE, -1, top_m, 0.0
    if not sweeping:
        return Breach.NONE, -1, 0.0, 0.0
    if searching_s > limits[_CONTACT_LOSS_S]:
        return Breach.CONTACT_LOST, -1, searching_s, 0.0
    uvw_m = mat_vec(R_0P.T, p_0S - plane_origin_0)
    u, v = uvw_m[0], uvw_m[1]
    if not (
        limits[_U_MIN_M] <= u <= limits[_U_MAX_M] and limits[_V_MIN_M] <= v <= limits[_V_MAX_M]
    ):
        return Breach.REGION, -1, u, v
    return Breach.NONE, -1, 0.0, 0.0


@kernel(args(VEC, MAT, VEC, VEC, VEC, VEC, MAT, MAT))
def projected_target(
    origin_0: np.ndarray, R_0P: np.ndarray, uv_m: np.ndarray, uv_dot_m_s: np.ndarray,
    uv_ddot_m_s2: np.ndarray, p_0S: np.ndarray, R_0S: np.ndarray, R_work: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The raster's sample on the plane, projected onto the tool's tangent plane (Sec. 3.2),
    and the working orientation turned so its z is the tool's: only the yaw about z is imposed.
    """
    e_uv = R_0P[:, :2]
    z_0 = R_0S[:, 2]
    target = project_reference(
        origin_0 + mat_vec(e_uv, uv_m), mat_vec(e_uv, uv_dot_m_s), mat_vec(e_uv, uv_ddot_m_s2),
        R_0P[:, 2], p_0S, z_0,
    )  # fmt: skip
    x_work_0 = R_work[:, 0]
    x_0 = x_work_0 - dot(x_work_0, z_0) * z_0
    x_0 /= math.sqrt(dot(x_0, x_0))
    R = np.empty((3, 3))
    R[:, 0] = x_0
    R[:, 1] = cross(z_0, x_0)
    R[:, 2] = z_0
    return target.p_0, target.v_0, target.a_0, R
