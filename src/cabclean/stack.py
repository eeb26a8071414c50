"""The robot's software stack: F/T estimate, supervisor and controller, one step a call (Sec. 3).

Robot-agnostic: each control step it takes the ``Robot`` protocol's signals (``RobotState`` with
the raw F/T reading, ``ArmDynamics``), the rail's coordinate and an abort request, and returns
the joint torques (and the rail's target between stations) with what a log needs. It sequences
the job (``cabclean.job``): one supervisor per patch, a rail move between stations. The
simulator's loop (``sim/trial.py``) drives it between ``mj_step1`` and ``mj_step2``; a hardware
driver would drive the same object. It sits above ``control/`` and
``planning/``, which it composes, and never sees the world, the judge or the report.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cabclean.config import ControlConfig, SafetyConfig, TaskConfig, TrialConfig
from cabclean.control.hybrid import ControlOutput, HybridController, HybridLawState, MotionTarget
from cabclean.control.identification import PayloadEstimate
from cabclean.control.posture import WalkPosture
from cabclean.control.sensing import ContactWrenchEstimator, EstimatorState, FramesAtLoad
from cabclean.control.tool import ToolModel
from cabclean.control.torque_force import ForceAgreement, TorqueForce
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.job import JobPlan, PatchJob, PlanTimes
from cabclean.linalg import mat_vec
from cabclean.log import BASE_COLUMNS, PHASES, log_columns
from cabclean.planning.free_motion import FreeLine, free_line
from cabclean.planning.gap_feel import GapFeel
from cabclean.planning.identification import PayloadIdentification
from cabclean.planning.learned_surface import SurfaceAhead
from cabclean.planning.pace import EdgeWatch, felt_lag_s
from cabclean.planning.raster import RasterPlan
from cabclean.planning.reconfigure import JointMove
from cabclean.planning.recovery import (
    Action,
    Place,
    RasterPath,
    Stop,
    gentle_task,
    next_action,
    skipped_stretch_m,
)
from cabclean.planning.stations import RAIL_SETTLE_S, at_depth
from cabclean.planning.supervisor import (
    ArmLimits,
    Command,
    Observation,
    Phase,
    SteadyLine,
    SteadySweep,
    StopPoint,
    Supervisor,
    free_motion_contact,
    line_targets,
    pad_top_m,
)
from cabclean.planning.touch_map import TouchGrids, TouchMap
from cabclean.prior import PriorKnowledge, ReferencePlane, assumed_surface
from cabclean.robot import ArmDynamics, RobotState
from cabclean.stop_reasons import stop_kind

RAIL_IN_POSITION_M = 0.0005  # the rail has arrived within this of its target for RAIL_SETTLE_S
_NO_REFERENCE = np.full(2, np.nan)  # a transfer follows no raster


class StackStep(NamedTuple):
    """One control step's result: the torques to apply and what the log records."""

    command: Command  # the supervisor's phase, target, force set point and raster reference
    wrench_S: np.ndarray  # (6,) filtered wrench the pad applies, about S, tool axes
    force_unfiltered_S: np.ndarray  # (3,) its force before the low-pass: the force limits'
    p_0S: np.ndarray  # (3,) contact frame S, placed by the last step's set point
    R_0S: np.ndarray  # (3, 3)
    pad_top_m: float  # height of the pad face's highest corner: the wash line's
    control: ControlOutput  # the saturated joint torques to apply, and whether they saturated
    patch_index: int  # the job's patch this step belongs to
    rail_target_m: float | None  # where the rail is to go (None: no move asked)


class SteadyStep(NamedTuple):
    """The state a steady sweep step runs on (``CleaningStack.steady_step``), for a compiled
    step that takes it as ``step`` would (``sim.fast_sweep``)."""

    supervisor: SteadySweep
    estimator: EstimatorState
    law: HybridLawState
    touch: TouchGrids  # the touch map's, which the step fuses what it feels into
    patch_index: int
    patch_started_s: float
    force_n: float  # the set point the sweep holds, which places S
    contact_threshold_n: float  # the touch map feels from this force on
    edge_speed_m_s: float  # ``felt_lag_s``'s least speed
    edge_lag_accel_m_s2: float  # and its acceleration limit (inf: none)
    pad_stiffness_n_m: float
    joint_range_rad: np.ndarray  # (n, 2)


class SteadyMove(NamedTuple):
    """The state a steady line step runs on (``CleaningStack.steady_line``), for a compiled
    step that takes it as ``step`` would (``sim.fast_moves``)."""

    supervisor: SteadyLine
    estimator: EstimatorState
    law: HybridLawState  # with the pure motion law's gains, or the hybrid law's in contact
    patch_index: int
    patch_started_s: float
    joint_range_rad: np.ndarray  # (n, 2)
    loads: StepLoads
    ride: RailRide  # a transfer's targets riding with the rail (``NO_RIDE``: none)


class RailRide(NamedTuple):
    """A transfer's targets riding with the base for a compiled step (``_Transfer.step``): the
    base's ride from ``from_m`` along ``axis_0`` added to each, the rail heading for ``to_m``.
    On the rail (``_Transfer``'s rail stage: the park's end held), or with the rail's move
    overlapped (the park, the traverse, the wait at its end); ``counting``: the step counts
    how long the rail has been within ``in_position_m`` of its target, and a wait ends once
    that is ``settle_s``."""

    from_m: float
    to_m: float
    axis_0: np.ndarray  # (3,)
    in_position_s: float  # how long it has been within ``in_position_m``, to the last step
    in_position_m: float
    settle_s: float
    counting: bool


NO_RIDE = RailRide(0.0, 0.0, np.zeros(3), 0.0, 0.0, math.inf, False)  # a step on no rail


class StepLoads(NamedTuple):
    """What the pad's load places at each of the next steps: the load of a step is the set
    point of the step before (``CleaningStack.step``), the estimator's maps and S are the
    load's (``ContactWrenchEstimator.frames_at``, ``HybridController.contact_point_at``)."""

    frames: tuple[FramesAtLoad, ...]
    contact_points: tuple[tuple[float, np.ndarray], ...]
    gravity_map_F: np.ndarray  # (k, 6, 3) the frames' maps, a step's to a row
    shift_SF: np.ndarray  # (k, 6, 6)
    p_NS: np.ndarray  # (k, 3) S on the flange

    @staticmethod
    def of(
        estimator: ContactWrenchEstimator, controller: HybridController, loads_n: list[float]
    ) -> StepLoads:
        """The maps and S at the loads ``loads_n``, each found as its step would find it."""
        frames, point = estimator.frames, controller.contact_point
        all_frames, points = [], []
        for load_n in loads_n:
            frames = frames if load_n == frames.force_n else estimator.frames_at(load_n)
            point = point if load_n == point[0] else controller.contact_point_at(load_n)
            all_frames.append(frames)
            points.append(point)
        return StepLoads(
            tuple(all_frames), tuple(points),
            np.array([f.gravity_map_F for f in all_frames]),
            np.array([f.shift_SF for f in all_frames]), np.array([p for _, p in points]),
        )  # fmt: skip


class PatchCounts(NamedTuple):
    """What the supervisors count in their sweeps, summed over patches."""

    contact_loss_events: int  # contacts lost and searched for
    contact_lost_s: float  # time spent searching
    slowed_s: float  # time below the raster's speed, for edges felt before (planning.pace)

    def metrics(self) -> dict[str, dict[str, float]]:
        """``metrics.json``'s ``contact_loss`` and ``pace``: what the log does not show."""
        return {
            "contact_loss": {
                "events": self.contact_loss_events,
                "searched_s": round(self.contact_lost_s, 4),
            },
            "pace": {"slowed_s": round(self.slowed_s, 4)},
        }


class _Transfer:
    """The way from one station's last patch to the next station's first, in three stages, or
    to a patch on another IK branch (``PatchJob.reconfigure_q_rad``).

    ``park``: a free move straight back along the cab's normal to the job's transfer depth, in
    front of the whole coarse shape; ``rail``: the tool held there relative to the base while
    the base rides the rail, until in position for ``RAIL_SETTLE_S`` (none when ``rail_to_m``
    is None); ``traverse``: a free move at the transfer depth to the point in front of the next
    patch's approach start, from where that patch's own move goes straight in along the normal.
    With ``reconfigure_q_rad`` a joint-space move there onto the new branch (``joint``) takes
    the traverse's place. With ``task.rail_overlap`` (and no joint move) the rail rides from
    the park's end, the tool at the transfer depth in front of the whole coarse shape: the
    traverse runs on the moving base, its line relative to the base where it stood
    (``rail_at_m``), and the tool waits at its end (``Phase.RAIL``) until the rail is in
    position; the approach, the only move towards the surface, comes after.
    """

    def __init__(
        self, job: JobPlan, obs: Observation, rail_to_m: float | None, next_start_0: np.ndarray,
        task: TaskConfig, reconfigure_q_rad: np.ndarray | None = None,
        rail_at_m: float | None = None,
    ) -> None:  # fmt: skip
        self.job = job
        self.rail_to_m = rail_to_m
        self.task = task
        self.reconfigure_q_rad = reconfigure_q_rad
        self.joint_move: JointMove | None = None
        self.R_hold_0 = obs.R_0S.copy()
        self.stage = "park"
        depth_m = job.transfer_depth_m
        self.front_0 = at_depth(job.cab_plane, next_start_0, depth_m)
        self.line = self._line(obs.p_0S, at_depth(job.cab_plane, obs.p_0S, depth_m), obs.t_s)
        self.rail_from_m = 0.0
        self.in_position_s = 0.0
        self.overlapped = task.rail_overlap and rail_to_m is not None and reconfigure_q_rad is None
        if self.overlapped:
            assert rail_at_m is not None, "a rail move starts from where the rail is"
            self.rail_from_m = rail_at_m

    @property
    def rail_commanded(self) -> bool:
        """Whether the rail is told to ride to ``rail_to_m`` this step."""
        return self.stage == "rail" or (self.overlapped and self.stage == "traverse")

    def _line(self, start_0: np.ndarray, end_0: np.ndarray, t_s: float) -> FreeLine:
        return free_line(start_0, end_0, t_s, self.task)

    def step(
        self, obs: Observation, rail_position_m: float | None, dt_s: float
    ) -> tuple[Command, bool]:
        """The command of this step, and whether the transfer has ended."""
        if self.overlapped:
            return self._overlapped_step(obs, rail_position_m, dt_s)
        zero = np.zeros(3)
        if self.stage == "joint":
            assert self.joint_move is not None, "a joint stage has its move"
            done = self.joint_move.at(obs.t_s)[3]
            target = MotionTarget(obs.p_0S.copy(), zero, zero, obs.R_0S.copy())
            return Command(Phase.MOVE, target, None, -1, _NO_REFERENCE), done
        if self.stage == "rail":
            assert rail_position_m is not None and self.rail_to_m is not None, "on a rail"
            axis_0 = self.job.rail_axis_0
            assert axis_0 is not None, "a job with stations has a rail axis"
            p_0 = self.line.end_0 + (rail_position_m - self.rail_from_m) * axis_0
            if self._rail_settled(rail_position_m, dt_s):
                self._after_rail(obs._replace(p_0S=p_0))
            target = MotionTarget(p_0, zero, zero, self.R_hold_0)
            return Command(Phase.RAIL, target, None, -1, _NO_REFERENCE), False
        p_0, v_0, a_0, done = self.line.at(obs.t_s)
        ended = done and self.stage == "traverse"
        if done and self.stage == "park":
            self._parked(obs, rail_position_m)
        target = MotionTarget(p_0, v_0, a_0, self.R_hold_0)
        return Command(Phase.MOVE, target, None, -1, _NO_REFERENCE), ended

    def _overlapped_step(
        self, obs: Observation, rail_position_m: float | None, dt_s: float
    ) -> tuple[Command, bool]:
        """A step of the park, of the traverse on the moving base, or of the wait at the
        traverse's end for the rail (``Phase.RAIL``); ended once both are done."""
        assert rail_position_m is not None and self.rail_to_m is not None, "on a rail"
        axis_0 = self.job.rail_axis_0
        assert axis_0 is not None, "a job with stations has a rail axis"
        settled = self.stage == "traverse" and self._rail_settled(rail_position_m, dt_s)
        p_0, v_0, a_0, done = self.line.at(obs.t_s)
        waiting = done and self.stage == "traverse"
        if done and self.stage == "park":
            self.stage = "traverse"
            ridden_0 = (self.rail_to_m - self.rail_from_m) * axis_0
            self.line = self._line(self.line.end_0, self.front_0 - ridden_0, obs.t_s)
        offset_0 = (rail_position_m - self.rail_from_m) * axis_0
        target = MotionTarget(p_0 + offset_0, v_0, a_0, self.R_hold_0)
        phase = Phase.RAIL if waiting and not settled else Phase.MOVE
        return Command(phase, target, None, -1, _NO_REFERENCE), waiting and settled

    def steady_targets(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The targets of the park's or the traverse's line at ``times_s`` up to its end, and
        their set points (none: 0; ``supervisor.line_targets``), as ``step`` gives them; on the
        rail, the park's end held, and with the rail's move overlapped, the traverse's end
        while the rail rides on (``waiting``), each with the ride added in the step
        (``steady_ride``); None in a joint move."""
        if self.stage not in ("park", "traverse", "rail"):
            return None
        if self.stage == "rail":  # the park's end, the ride added in the step (``steady_ride``)
            zero = np.zeros(3)
            held = (MotionTarget(self.line.end_0, zero, zero, self.R_hold_0), 0.0)
            return line_targets(times_s, lambda _: held)
        if self.waiting(float(times_s[0])):  # the line's end, as its ``at`` gives it
            return line_targets(
                times_s, lambda t_s: (MotionTarget(*self.line.at(t_s)[:3], self.R_hold_0), 0.0)
            )

        def target_at(t_s: float) -> tuple[MotionTarget, float] | None:
            p_0, v_0, a_0, done = self.line.at(t_s)
            return None if done else (MotionTarget(p_0, v_0, a_0, self.R_hold_0), 0.0)

        return line_targets(times_s, target_at)

    def waiting(self, t_s: float) -> bool:
        """Whether at ``t_s`` the tool waits at the overlapped traverse's end for the rail."""
        return self.overlapped and self.stage == "traverse" and self.line.at(t_s)[3]

    def steady_ride(self) -> RailRide:
        """The ride of a compiled step on the rail or with the rail's move overlapped
        (``NO_RIDE`` in any other stage)."""
        if self.stage != "rail" and not self.overlapped:
            return NO_RIDE
        axis_0 = self.job.rail_axis_0
        assert axis_0 is not None and self.rail_to_m is not None, "a rail move on a rail"
        return RailRide(
            self.rail_from_m, self.rail_to_m, axis_0, self.in_position_s, RAIL_IN_POSITION_M,
            RAIL_SETTLE_S, counting=self.stage != "park",
        )  # fmt: skip

    def _rail_settled(self, rail_position_m: float, dt_s: float) -> bool:
        """Whether the rail has been within ``RAIL_IN_POSITION_M`` of its target for
        ``RAIL_SETTLE_S``, counting this step."""
        assert self.rail_to_m is not None, "a rail move has a target"
        near = abs(rail_position_m - self.rail_to_m) < RAIL_IN_POSITION_M
        self.in_position_s = self.in_position_s + dt_s if near else 0.0
        return self.in_position_s >= RAIL_SETTLE_S

    def _parked(self, obs: Observation, rail_position_m: float | None) -> None:
        """Parked: the rail move next, else the joint move or the traverse."""
        if self.rail_to_m is not None:
            self.stage, self.rail_from_m = (
                "rail",
                0.0 if rail_position_m is None else rail_position_m,
            )
        else:
            self._after_rail(obs)

    def _after_rail(self, obs: Observation) -> None:
        if self.reconfigure_q_rad is None:
            self.stage = "traverse"
            self.line = self._line(obs.p_0S, self.front_0, obs.t_s)
            return
        self.stage = "joint"
        self.joint_move = JointMove(self.reconfigure_q_rad, obs.q_rad, obs.t_s)

    def joint_reference(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The joint move's posture, rates and accelerations at ``t_s``; None out of it."""
        if self.stage != "joint" or self.joint_move is None:
            return None
        q, qd, qdd, _ = self.joint_move.at(t_s)
        return q, qd, qdd


class CleaningStack:
    """Estimator (Eq. 8-11), supervisor (Sec. 3.3) and hybrid controller (Eq. 5-7) as one.

    It runs a job patch by patch, one supervisor each; between the patches of two stations it
    makes the transfer (``_Transfer``): back to a safe depth, the rail move, across to the next
    patch. After a stop it may recover from (``task.recovery``), a new supervisor goes on with
    the rest of the patch's raster (``planning.recovery``); ``recoveries`` and ``skipped`` list
    what was done, JSON-ready. With ``control.identify_payload`` it first finds the tool's load
    and the sensor's bias at the start pose (``planning.identification``), which the estimator
    then uses.
    """

    def __init__(
        self,
        job: JobPlan,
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
        walk_posture: WalkPosture | None = None,
    ) -> None:
        """``torque_limit_nm`` and ``joint_range_rad`` (n, 2) are the robot's; the controller
        keeps ``safety.torque_limit_fraction`` of the torques and the start posture as the
        posture target of a redundant arm, or with ``walk_posture`` the first patch's walk's
        configuration at S's place on its plane (``control.posture``)."""
        self.job = job
        self.task, self.safety, self.arm = task, safety, arm
        self.tool = tool
        self.dt_s = dt_s
        self.touch_map = TouchMap(  # the surface as felt (issue 15)
            job.cab_plane, job.target, pad_spread_m2=tool.pad_spread_m2
        )
        self.touch_map.mark_gaps(job.gap_u_m, job.gap_v_m)  # known before (prior.panel_gap_*)
        self.patch_index = 0
        self.patch_started_s = 0.0
        self.last_patch_index = len(job.patches) - 1  # the job ends after this one
        self.supervisor = self._supervisor(0)
        self.recoveries: list[dict[str, Any]] = []  # every stop recovered from, in order
        self.skipped: list[dict[str, Any]] = []  # each skip's stretches, on the cab's plane
        self._recovery_from(0)
        self.controller = HybridController(
            control, tool, torque_limit_nm * safety.torque_limit_fraction, start_q_rad, dt_s
        )
        self.estimator = ContactWrenchEstimator(tool, control.filter_cutoff_hz, dt_s)
        self.torque_force = (  # the force from the joint torques, against the sensor's
            None
            if safety.force_disagreement_factor is None
            else TorqueForce(
                joint_range_rad.shape[0], self.controller.friction, dt_s,
                round(control.disturbance_observer_delay_s / dt_s),
            )
        )  # fmt: skip
        self.force_check_peak_n = 0.0  # the largest parting the check has seen in a sweep
        self.joint_range_rad = joint_range_rad
        lag_accel_m_s2 = task.edge_lag_accel_m_s2
        self._lag_accel_m_s2 = math.inf if lag_accel_m_s2 is None else lag_accel_m_s2
        self.force_n = 0.0  # the set point commanded last: it places S (the pad's squash)
        self._last_force_n: float | None = None  # None: the last law was pure motion
        self._transfer: _Transfer | None = None
        self._moving: _Transfer | None = None
        self._next: Supervisor | None = None  # the next station's first patch, during a transfer
        self._abort_reason: str | None = None
        self._earlier_patches = PatchCounts(0, 0.0, 0.0)
        self._identify = control.identify_payload  # until the first step starts it
        self._identification: PayloadIdentification | None = None
        self.identified: PayloadEstimate | None = None  # what the start-up poses found
        self._walk_posture = walk_posture

    def _supervisor(self, index: int) -> Supervisor:
        patch = self.job.patches[index]
        return self._supervisor_of(patch.prior, patch.raster, self.task, patch.ahead)

    def _supervisor_of(
        self, prior: PriorKnowledge, raster: RasterPlan, task: TaskConfig,
        ahead: SurfaceAhead | None,
    ) -> Supervisor:  # fmt: skip
        edges = EdgeWatch(self.touch_map, prior.plane, task, self.tool.pad_width_m)
        gap = GapFeel(self.touch_map, task, self.tool.pad_width_m) if task.gap_feel else None
        agreement = (
            None if self.safety.force_disagreement_factor is None else ForceAgreement(self.dt_s)
        )
        return Supervisor(
            prior, raster, task, self.safety, self.arm, self.tool.pad_width_m, ahead, edges,
            self.tool.pad_stiffness_n_m, gap, agreement,
        )  # fmt: skip

    def _recovery_from(self, index: int) -> None:
        """Patch ``index``'s sweep has stopped nowhere yet: its supervisor runs its raster."""
        self._path = RasterPath(self.job.patches[index].raster)
        self._origin_m = 0.0  # where the supervisor's raster starts on the patch's, ...
        self._backwards = False  # ... and whether it runs back along it (from the other side)
        self._then_m: float | None = None  # after its lift-off, go on from here
        self._place: Place | None = None
        self._depth_m = 0.0  # where the surface was felt at the last stop, along n

    @property
    def patch_counts(self) -> PatchCounts:
        """The sweeps' counts over the patches so far, this one included."""
        earlier, supervisor = self._earlier_patches, self.supervisor
        return PatchCounts(
            earlier.contact_loss_events + supervisor.contact_loss_events,
            earlier.contact_lost_s + supervisor.contact_lost_s,
            earlier.slowed_s + supervisor.slowed_s,
        )

    @property
    def finished(self) -> bool:
        last = self.patch_index == self.last_patch_index
        stopped = self.supervisor.phase == Phase.ABORT
        return self._abort_reason is not None or (self.supervisor.finished and (last or stopped))

    def start_at(
        self, index: int, t_s: float, earlier: PatchCounts,
        recoveries: Sequence[dict[str, Any]] = (), skipped: Sequence[dict[str, Any]] = (),
    ) -> None:  # fmt: skip
        """Begin the job at patch ``index`` at ``t_s``, the patches before it finished with the
        sweeps' counts ``earlier``, the ``recoveries`` made and the strips ``skipped``: a job
        resumed from its checkpoint (``sim.checkpoint``), the robot where that patch began and
        the touch map holding what they felt."""
        self._start_patch(index, t_s)
        self._earlier_patches = earlier
        self.recoveries, self.skipped = list(recoveries), list(skipped)

    def run_apart(self, patches: range) -> None:
        """Clean ``patches`` alone, the first from time 0, and end after the last: one station
        of the job run apart from the others (``cabclean.parallel_job``), the robot at that
        station's start and the touch map holding nothing its predecessors felt."""
        self._start_patch(patches.start, 0.0)
        self.last_patch_index = patches.stop - 1

    @property
    def completed(self) -> bool:
        """Every patch cleaned and lifted off from, with no stop."""
        return self.finished and self.abort_reason is None and self.supervisor.phase == Phase.DONE

    def status(self, reason: str | None) -> str:
        """How the job ended, ``reason`` its stop (None: none): ``completed``,
        ``completed_with_skips`` (every patch done, some strip skipped) or ``aborted``."""
        if reason is not None or not self.completed:
            return "aborted"
        return "completed_with_skips" if self.skipped else "completed"

    @property
    def abort_reason(self) -> str | None:
        """Why the job stopped early; in a job of many patches, which patch it was at."""
        reason = self._abort_reason or self.supervisor.abort_reason
        if reason is None or len(self.job.patches) == 1:
            return reason
        patch = self.job.patches[self.patch_index]
        return (
            f"patch {self.patch_index + 1} (station S{patch.station + 1}, row {patch.row + 1}, "
            f"column {patch.column + 1}): {reason}"
        )

    def steady_step(self, t_s: float) -> SteadyStep | None:
        """The state of the step at ``t_s`` if it is one of the steady sweep's: a patch's, no
        stop, the supervisor's steady (``Supervisor.steady_step``), the set point held and the
        estimator and controller at its load; else None."""
        if self._transfer is not None or self._abort_reason is not None:
            return None
        if self._walk_posture is not None:  # the compiled law holds its posture target
            return None
        if self.torque_force is not None:  # the compiled sweep has no momentum observer
            return None
        supervisor = self.supervisor.steady_step(t_s)
        if supervisor is None or self.force_n != supervisor.held_force_n:
            return None
        if self._last_force_n != self.force_n:
            return None
        estimator = self.estimator.steady_step(self.force_n)
        law = self.controller.steady_step(self.force_n)
        if estimator is None or law is None:
            return None
        return self._steady(supervisor, estimator, law)

    def steady_line(self, times_s: np.ndarray) -> SteadyMove | None:
        """The state of the steps at ``times_s`` if the first is a steady line step of the
        patch's supervisor (``Supervisor.steady_line``: a free move, the approach, the
        contact's ramp and settle, a lift-off) or of a transfer's park, traverse or wait on the
        rail (``_Transfer.steady_targets``), the law the same since the last step and the
        estimator primed; else None."""
        if self._abort_reason is not None or self._identify:
            return None
        if self._walk_posture is not None or self.torque_force is not None:
            return None
        contact = self._transfer is None and self.supervisor.phase == Phase.CONTACT
        if (self._last_force_n is not None) != contact:  # the law changes: Python's step
            return None
        estimator = self.estimator.primed_state()
        law = self.controller.steady_law(motion=not contact)
        if estimator is None or law is None:
            return None
        supervisor = (
            self.supervisor.steady_line(times_s)
            if self._transfer is None
            else self._transfer_line(self._transfer, times_s)
        )
        if supervisor is None:
            return None
        loads_n = [self.force_n, *supervisor.set_points_n[:-1].tolist()]
        ride = NO_RIDE if self._transfer is None else self._transfer.steady_ride()
        return SteadyMove(
            supervisor, estimator, law, self.patch_index, self.patch_started_s,
            self.joint_range_rad, StepLoads.of(self.estimator, self.controller, loads_n), ride,
        )  # fmt: skip

    def _transfer_line(self, transfer: _Transfer, times_s: np.ndarray) -> SteadyLine | None:
        """``steady_line``'s part of the transfer: a line of its park or traverse, or its wait
        on the rail, checked as a free move on the force as read (``_transfer_step``), and
        logged with no reference."""
        table = transfer.steady_targets(times_s)
        if table is None:
            return None
        waits = transfer.stage == "rail" or transfer.waiting(float(times_s[0]))
        phase = Phase.RAIL if waits else Phase.MOVE
        return self.supervisor.line_state(*table)._replace(
            phase=phase, free_air_S=np.zeros(3), ref_uv_m=_NO_REFERENCE
        )

    def line_steps_taken(
        self, line: SteadyMove, steps: int, t_s: float, saturated_s: float, saturated: bool,
        in_position_s: float,
    ) -> None:  # fmt: skip
        """``steps`` steady line steps of ``line`` were taken on its arrays elsewhere, the last
        at ``t_s``: its time to the supervisor (``Supervisor.line_steps_taken``, not in a
        transfer) with how long the torques were then at a limit, and whether its were; on the
        rail, how long it has been in position; its set point, and its load to the estimator
        and the controller."""
        last = steps - 1
        if self._transfer is None:
            self.supervisor.line_steps_taken(t_s, saturated_s)
        elif line.ride is not NO_RIDE:
            self._transfer.in_position_s = in_position_s
        self.controller.steady_steps_taken(saturated)
        self.controller.loaded(line.loads.contact_points[last])
        self.estimator.loaded(line.loads.frames[last])
        self.estimator.steady_steps_taken()
        if self._last_force_n is not None:  # in contact: the set point the step logged
            self.force_n = self._last_force_n = float(line.supervisor.set_points_n[last])

    def sweep_state(self) -> SteadyStep:
        """The state of ``steady_step`` whatever the next step, for compiling the kernel that
        runs on it ahead of a run."""
        return self._steady(
            self.supervisor.sweep_state(), self.estimator.sweep_state(),
            self.controller.sweep_state(),
        )  # fmt: skip

    def _steady(
        self, supervisor: SteadySweep, estimator: EstimatorState, law: HybridLawState
    ) -> SteadyStep:
        task, tool = self.task, self.tool
        return SteadyStep(
            supervisor, estimator, law, self.touch_map.grids, self.patch_index,
            self.patch_started_s, self.force_n, task.contact_threshold_n, task.edge_speed_m_s,
            self._lag_accel_m_s2, tool.pad_stiffness_n_m, self.joint_range_rad,
        )  # fmt: skip

    def steady_steps_taken(
        self, t_s: float, saturated_s: float, saturated: bool, target_rate: float,
        slowed_s: float,
    ) -> None:  # fmt: skip
        """Steady sweep steps were taken on ``steady_step``'s arrays elsewhere (a compiled
        sweep), the last at ``t_s``: the torques then at their limits for ``saturated_s`` (and
        in its law if ``saturated``), the raster's clock heading for ``target_rate``,
        ``slowed_s`` spent slowed."""
        self.supervisor.steady_steps_taken(t_s, saturated_s, target_rate, slowed_s)
        self.controller.steady_steps_taken(saturated)
        self.estimator.steady_steps_taken()

    def step(
        self,
        state: RobotState,
        dyn: ArmDynamics,
        abort_reason: str | None,
        rail_position_m: float | None = None,
    ) -> StackStep:
        """One control step; with ``abort_reason`` the supervisor stops and retracts (once).

        ``rail_position_m`` is the rail's measured coordinate (None without a rail).
        """
        self._moving = None  # the transfer whose joint move this step follows, if any
        wrench_S = self.estimator(state.reading_F, dyn.R_0N, self.force_n, state.reading_t_s)
        force_S = self.estimator.contact_force_S(dyn.J_0N, state.qdot_rad_s, dyn.R_0N)
        kin = self.controller.contact_kinematics(state, dyn, self.force_n)
        difference_n = math.nan
        if self.torque_force is not None:
            difference_n = self.torque_force(
                dyn.M, dyn.bias_q, state.qdot_rad_s, self.controller.last_tau_nm, kin.J_tool,
                float(wrench_S[2]),
            )  # fmt: skip
        obs = Observation(
            state.t_s, kin.p_0, kin.R_0, wrench_S, force_S, self.estimator.stale_s,
            self.controller.saturated, state.q_rad, state.qdot_rad_s, self.joint_range_rad,
            self.controller.last_tau_nm, self.controller.torque_limit_nm,
            self.controller.motion_scale, difference_n,
        )  # fmt: skip
        patch_index = self.patch_index
        if abort_reason is not None:
            self._identify = False  # a stop ends the start-up poses: the supervisor retracts
        if self._identify:
            command = self._identification_step(obs, state.reading_F, dyn.R_0N)
        elif self._transfer is not None:
            self._moving = self._transfer
            command = self._transfer_step(obs, abort_reason, rail_position_m)
        else:
            if abort_reason is not None:
                self.supervisor.request_abort(abort_reason, obs)
            command = self.supervisor.step(obs)
            parting_n = abs(self.supervisor.force_parting_n)
            if parting_n > self.force_check_peak_n:  # NaN (no check in this phase) is not
                self.force_check_peak_n = parting_n
            self._after_patch(obs, rail_position_m)
        if command.tare:
            self.estimator.tare()
        force_n = command.force_n
        if command.phase == Phase.SWEEP and force_n is not None:
            self._feel(obs, kin.p_0, command.target.v_0, command.target.a_0)

        if (force_n is None) != (self._last_force_n is None):
            self.controller.reset_integrators()  # a change of law starts its loops afresh
        self._last_force_n = force_n
        joint = None if self._moving is None else self._moving.joint_reference(state.t_s)
        if joint is not None:
            output = self.controller.joint_torque(state, dyn, *joint)
        else:
            if self._walk_posture is not None:  # a single patch's: no transfers
                plane = self.job.patches[self.patch_index].prior.plane
                self.controller.posture_q_rad = self._walk_posture.at(plane.to_plane(kin.p_0)[:2])
            output = self.controller.torque(
                state, dyn, kin, command.target, None if force_n is None else wrench_S,
                0.0 if force_n is None else force_n, self.estimator.unfiltered_S,
                command.gain_share, command.tilt_held,
            )  # fmt: skip
        self.force_n = 0.0 if force_n is None else force_n
        transfer = self._transfer
        on_rail = transfer is not None and transfer.rail_commanded
        rail_target_m = transfer.rail_to_m if transfer is not None and on_rail else None
        return StackStep(
            command, wrench_S, obs.force_unfiltered_S, kin.p_0, kin.R_0,
            pad_top_m(kin.p_0, kin.R_0, 0.5 * self.tool.pad_width_m), output, patch_index,
            rail_target_m,
        )  # fmt: skip

    def _identification_step(
        self, obs: Observation, reading_F: np.ndarray, R_0N: np.ndarray
    ) -> Command:
        """A step of the start-up poses; once they end the estimator takes what they found,
        the first patch's time budget starts, and its supervisor takes over."""
        if self._identification is None:
            self._identification = PayloadIdentification(obs.p_0S, obs.R_0S, obs.t_s)
        identification = self._identification
        target = identification.step(obs.t_s, reading_F, R_0N)
        if target is not None:
            return Command(Phase.MOVE, target, None, -1, _NO_REFERENCE)
        self._identify = False
        self.identified = identification.estimate
        if self.identified is not None:
            self.estimator.identified(self.identified)
        self.patch_started_s = obs.t_s
        return self.supervisor.step(obs)

    def _feel(self, obs: Observation, p_0S: np.ndarray, v_0: np.ndarray, a_0: np.ndarray) -> None:
        """Add the point the pad touches, its normal (the tool axis) and the lag felt there
        (``pace.felt_lag_s``, moving at ``v_0``, accelerating at ``a_0``) to the touch map."""
        measured_n = float(obs.wrench_S[2])
        if measured_n < self.task.contact_threshold_n:
            return
        lag_s = felt_lag_s(obs.wrench_S, v_0, a_0, self.task.edge_speed_m_s, self._lag_accel_m_s2)
        self.touch_map.add_felt(
            p_0S, obs.R_0S, measured_n, self.force_n, self.tool.pad_stiffness_n_m, obs.t_s,
            lag_s,
        )  # fmt: skip

    def _after_patch(self, obs: Observation, rail_position_m: float | None) -> None:
        """Once a patch is lifted off from, start the next: at once, or after a rail move. A
        stop's retract ended, recover from it if it may be (``_recover``)."""
        if self.supervisor.finished and self.supervisor.phase == Phase.ABORT:
            self._recover()
        if (
            self.supervisor.finished
            and self.supervisor.phase == Phase.DONE
            and self._then_m is not None
        ):
            then_m, self._then_m = self._then_m, None  # a try from the other side lifted off
            self._go_on(self._path.rest(then_m, then_m, self.task), then_m)
        if not self.supervisor.finished or self.supervisor.phase != Phase.DONE or self.finished:
            return
        here, there = self.job.patches[self.patch_index : self.patch_index + 2]
        same_base = there.station == here.station or there.rail_position_m is None
        if same_base and there.reconfigure_q_rad is None:
            self._start_patch(self.patch_index + 1, obs.t_s)
            return
        if not same_base and rail_position_m is None:
            self._abort_reason = "the job needs a rail, and the robot reports none"
            return
        self._next = self._supervisor(self.patch_index + 1)
        self._transfer = _Transfer(
            self.job, obs, None if same_base else there.rail_position_m, self._next.p_start_0,
            self.task, there.reconfigure_q_rad, rail_position_m,
        )  # fmt: skip

    def _recover(self) -> None:
        """Go on with the patch after its supervisor's stop, as ``planning.recovery`` answers
        it: again from before where it stopped or from the other side, slower and gentler, or
        past it; or nothing more when nothing is left of the raster. The job stays stopped when
        it has no answer."""
        supervisor = self.supervisor
        point, reason = supervisor.stop, supervisor.abort_reason
        assert point is not None and reason is not None, "a stop retracted from"
        travelled_m = RasterPath(supervisor.plan).along_m(point.plan_t_s)
        along_m = self._origin_m + (-travelled_m if self._backwards else travelled_m)
        stop = Stop(stop_kind(reason), PHASES[point.phase], along_m, self._backwards)
        action = next_action(stop, self._place, self.task.recovery, self.tool.pad_width_m)
        if action is None:
            return
        supervisor.hand_over_stop()
        self._place, self._then_m = action.place, None
        plane = self.job.patches[self.patch_index].prior.plane
        self._depth_m = float(plane.to_plane(point.p_0S)[2])
        self._record(stop, reason, point, action)
        if action.back_to_m is None:
            rest = self._path.rest(action.resume_m, action.slow_until_m, self.task)
            self._go_on(rest, action.resume_m)
            return
        from_m = min(action.resume_m, self._path.length_m)
        self._go_on(self._path.back(from_m, action.back_to_m, self.task), from_m, True)
        self._then_m = action.resume_m

    def _go_on(self, raster: RasterPlan | None, origin_m: float, backwards: bool = False) -> None:
        """The patch's next supervisor: ``raster``, from ``origin_m`` along the patch's raster
        (``backwards``: back along it), approached gently where the surface was felt last; with
        no ``raster`` (nothing left) the patch is done."""
        self._origin_m, self._backwards = origin_m, backwards
        if raster is None:
            return
        prior = replace(
            self.job.patches[self.patch_index].prior, start_depth_m=self._depth_m,
            start_normal_0=None,
        )  # fmt: skip  # a re-approach mid-raster faces the plane
        self._earlier_patches = self.patch_counts
        self.supervisor = self._supervisor_of(prior, raster, gentle_task(self.task), None)

    def _record(self, stop: Stop, reason: str, point: StopPoint, action: Action) -> None:
        """Add the recovery to ``recoveries`` and a skip's strips to ``skipped``: where on the
        cab's plane, which patch and pass, why, and what was done."""
        index, prior = self.patch_index, self.job.patches[self.patch_index].prior
        pass_index = self.job.passes_before[index] + self._path.pass_at(stop.along_m)
        u_m, v_m = self.job.cab_plane.to_plane(point.p_0S)[:2].tolist()
        event = {
            "patch": index, "pass": pass_index, "phase": stop.phase, "u_m": round(u_m, 4),
            "v_m": round(v_m, 4), "cause": stop.kind, "reason": reason, "action": action.kind,
            "try": None if action.kind in ("skip", "re-tare") else action.place.tries,
        }  # fmt: skip
        self.recoveries.append(event)
        if action.kind != "skip":
            return
        width_m, length_m = self.tool.pad_width_m, self._path.length_m
        from_m, to_m = skipped_stretch_m(action.place)
        landed = to_m <= length_m  # a pad comes down at the far end (else none: the path ends)
        to_m = min(to_m, length_m + 0.5 * width_m)  # the pad's edge at the path's end
        wiped_m = 0.5 * width_m * (2 if landed else 1)  # into the stretch, by the pads at its ends
        outlines = []
        for outline in self._path.stretch_outlines_uv_m(from_m, to_m, 0.5 * width_m):
            points_0 = [prior.plane.to_world(u, v, self._depth_m) for u, v in outline.tolist()]
            outlines.append(self.job.cab_plane.to_plane(np.array(points_0))[:, :2])
        self.skipped.append({
            "patch": index, "pass": pass_index, "reason": reason,
            "area_m2": round(sum(polygon_area_m2(uv_m) for uv_m in outlines), 6),
            "left_m2": round(max(to_m - from_m - wiped_m, 0.0) * width_m, 6),
            "outlines_uv_m": [uv_m.round(4).tolist() for uv_m in outlines],
        })  # fmt: skip

    def force_check_metrics(self) -> dict[str, dict[str, float]]:
        """``metrics.json``'s ``force_check`` with ``safety.force_disagreement_factor``: the
        largest parting of the joint torques' normal force from the sensor's in the sweeps
        (since the run's start or resume); {} without the check."""
        if self.torque_force is None:
            return {}
        return {"force_check": {"largest_parting_n": round(self.force_check_peak_n, 4)}}

    def recovery_metrics(self) -> dict[str, dict[str, Any]]:
        """``metrics.json``'s ``recoveries`` (count, by cause, each) and ``skipped`` (each skip's
        stretches of pass the pad never travelled: their outlines, area and the share of it
        the pads stopped at either end did not reach, ``left_m2``, and their sums)."""
        return recovery_metrics(self.recoveries, self.skipped)

    def _start_patch(self, index: int, t_s: float, supervisor: Supervisor | None = None) -> None:
        self._earlier_patches = self.patch_counts
        self.patch_index = index
        self.patch_started_s = t_s
        self.supervisor = supervisor or self._supervisor(index)
        self._recovery_from(index)

    def _transfer_step(
        self, obs: Observation, abort_reason: str | None, rail_position_m: float | None
    ) -> Command:
        """One step of the transfer between stations; a force on the tool stops the job."""
        transfer = self._transfer
        assert transfer is not None, "in a transfer"
        command, ended = transfer.step(obs, rail_position_m, self.dt_s)
        limit_n = self.safety.force_limit_factor * self.task.force_n
        reason = abort_reason or free_motion_contact(obs.force_unfiltered_S, limit_n)
        if reason is not None:
            self._abort_reason = reason
            self._transfer = None
        elif ended:
            self._transfer = None
            self._start_patch(self.patch_index + 1, obs.t_s, self._next)
        return command


class LogRows:
    """The log row of each control step (``cabclean.log.log_columns`` order) from the stack's
    output: what a simulated and a real robot's log share. Ground-truth columns stay NaN; the
    simulator fills its own."""

    def __init__(self, job: JobPlan, n_joints: int) -> None:
        columns = log_columns(n_joints)
        self.col = {name: i for i, name in enumerate(columns)}
        self.row = np.full(len(columns), np.nan)
        self._planes = [patch.prior.plane for patch in job.patches]
        self._first_pass = job.passes_before

    def patch_frame(self, patch_index: int) -> tuple[ReferencePlane, int]:
        """A patch's plane, which its rows' ``pos_*`` lie on, and its first pass's index in
        the job."""
        return self._planes[patch_index], self._first_pass[patch_index]

    def fill(self, out: StackStep, state: RobotState, force_n: float) -> np.ndarray:
        """The row of this step (valid until the next call); ``force_n``: the set point."""
        command = out.command
        local_pass = command.pass_index
        first_pass = self._first_pass[out.patch_index]
        plane = self._planes[out.patch_index]
        fill_row(
            self.row, state.t_s, int(command.phase), out.patch_index,
            -1 if local_pass < 0 else local_pass + first_pass, force_n, out.wrench_S,
            out.force_unfiltered_S, out.p_0S, out.R_0S, out.pad_top_m, command.ref_uv_m,
            plane.origin_m, plane.R_0P, state.q_rad, out.control.tau_nm,
        )  # fmt: skip
        return self.row


# Where ``fill_row`` writes: the first column of each block of ``log.BASE_COLUMNS``.
_T_S, _PHASE, _PATCH, _PASS, _SETPOINT, _WRENCH, _RAW_F, _P, _Z, _X, _TOP, _REF_UV, _POS_UVW = (
    BASE_COLUMNS.index(name)
    for name in (
        "t_s", "phase", "patch_index", "pass_index", "setpoint_n", "sensor_fx_n",
        "sensor_raw_fx_n", "px_m", "zx", "xx", "pad_top_m", "ref_u_m", "pos_u_m",
    )
)  # fmt: skip
_JOINTS = len(BASE_COLUMNS)  # then q0_rad ... and tau0_nm ...


@kernel(
    args(
        VEC, "float64", "int64", "int64", "int64", "float64", VEC, VEC, VEC, MAT, "float64",
        VEC, VEC, MAT, VEC, VEC,
    ),
)  # fmt: skip
def fill_row(
    row: np.ndarray, t_s: float, phase: int, patch_index: int, pass_index: int,
    setpoint_n: float, wrench_S: np.ndarray, force_unfiltered_S: np.ndarray, p_0S: np.ndarray,
    R_0S: np.ndarray, pad_top_m: float, ref_uv_m: np.ndarray, plane_origin_0: np.ndarray,
    R_0P: np.ndarray, q_rad: np.ndarray, tau_nm: np.ndarray,
) -> None:  # fmt: skip
    """The stack's columns of one log row, in place; ``pos_*`` are S on the patch's plane."""
    row[_T_S], row[_PHASE], row[_PATCH] = t_s, phase, patch_index
    row[_PASS], row[_SETPOINT] = pass_index, setpoint_n
    row[_WRENCH : _WRENCH + 6] = wrench_S
    row[_RAW_F : _RAW_F + 3] = force_unfiltered_S
    row[_P : _P + 3] = p_0S
    row[_Z : _Z + 3] = R_0S[:, 2]
    row[_X : _X + 3] = R_0S[:, 0]
    row[_TOP] = pad_top_m
    row[_REF_UV : _REF_UV + 2] = ref_uv_m
    row[_POS_UVW : _POS_UVW + 3] = mat_vec(R_0P.T, p_0S - plane_origin_0)
    n = q_rad.size
    row[_JOINTS : _JOINTS + n] = q_rad
    row[_JOINTS + n : _JOINTS + 2 * n] = tau_nm


def polygon_area_m2(uv_m: np.ndarray) -> float:
    """The area of the polygon with corners ``uv_m`` (k, 2), in order (the shoelace)."""
    u, v = uv_m[:, 0], uv_m[:, 1]
    return 0.5 * abs(float(np.dot(u, np.roll(v, -1)) - np.dot(v, np.roll(u, -1))))


def control_period_s(config: TrialConfig) -> float:
    """The control step: ``1 / control.rate_hz``, a whole number of physics steps."""
    return 1.0 / config.control.rate_hz


def _estimate_dict(times: PlanTimes) -> dict[str, float]:
    """The planner's time by phase under ``metrics.job.time_split_s``'s keys (``rail_s``,
    ``total_s``)."""
    return {
        "sweep_s": times.sweep_s, "turn_s": times.turn_s, "transition_s": times.transition_s,
        "move_s": times.move_s, "rail_s": times.rail_move_s, "total_s": times.total_s,
    }  # fmt: skip


def recovery_metrics(
    recoveries: Sequence[dict[str, Any]], skipped: Sequence[dict[str, Any]]
) -> dict[str, dict[str, Any]]:
    """``CleaningStack.recovery_metrics`` of the stops recovered from and the strips skipped,
    in order."""
    causes = Counter(str(event["cause"]) for event in recoveries)
    return {
        "recoveries": {
            "count": len(recoveries), "by_cause": dict(sorted(causes.items())),
            "events": list(recoveries),
        },
        "skipped": {
            "count": len(skipped),
            "area_m2": round(sum(area["area_m2"] for area in skipped), 6),
            "left_m2": round(sum(area["left_m2"] for area in skipped), 6),
            "areas": list(skipped),
        },
    }  # fmt: skip


def log_meta(
    config: TrialConfig, job: JobPlan, joint_names: Sequence[str], ground_truth: bool = True
) -> dict[str, Any]:
    """What the judge needs beside the time series: planes, regions, rasters, set point.

    ``plane`` and ``region`` are the cab's reference plane and the area judged for coverage;
    ``patches`` describes each patch of the job (its station, its own plane, raster region and
    raster, the area it cleans on the cab's plane). A single patch also keeps its raster as
    ``raster_uv_m``; a raster whose corners are blended (``task.turn_blend``) also its path's
    polyline, ``path_uv_m``. ``prior_assumed`` says what the robot assumed of the surface
    (``prior.assumed_surface``). ``excluded``, when the job was told of panel gaps, holds them:
    the strips excluded from the target (``metrics.excluded``).
    """
    meta: dict[str, Any] = {
        "format": 1,
        "ground_truth": ground_truth,
        "timestep_s": config.sim.timestep_s,
        "control_period_s": control_period_s(config),
        "log_every": config.sim.log_every,
        "scope": config.task.scope,
        "plane": _plane_dict(job.cab_plane),
        "region": job.target.model_dump(),
        "wash_line_m": config.surface.wash_line_m,
        "pad_width_m": config.tool.pad_width_m,
        "force_setpoint_n": config.task.force_n,
        "force_limit_n": config.safety.force_limit_factor * config.task.force_n,
        "contact_threshold_n": config.task.contact_threshold_n,
        "speed_m_s": config.task.speed_m_s,
        "robot": "ur10e" if config.robot.mjcf is None else Path(config.robot.mjcf).stem,
        "joint_names": list(joint_names),
        "surface_kind": config.surface.kind,
        "prior_assumed": assumed_surface(config),
        "touch_map_fed_forward": (
            None if config.prior.touch_map is None else str(config.prior.touch_map)
        ),
        "stations": job.stations,
        "estimate_s": None if job.estimate is None else _estimate_dict(job.estimate),
        "patches": [
            _patch_meta(index, patch, first_pass)
            for index, (patch, first_pass) in enumerate(
                zip(job.patches, job.passes_before, strict=True)
            )
        ],
    }
    if len(job.patches) == 1:
        meta["raster_uv_m"] = job.patches[0].raster.vertices_uv_m.tolist()
        if job.patches[0].raster.blended:
            meta["path_uv_m"] = job.patches[0].raster.path_uv_m().round(6).tolist()
    switches = [_switch_meta(i, patch) for i, patch in enumerate(job.patches)]
    if any(switches):
        meta["branch_switches"] = [switch for switch in switches if switch]
    if job.gap_u_m or job.gap_v_m:
        meta["excluded"] = {
            "panel_gap_u_m": list(job.gap_u_m), "panel_gap_v_m": list(job.gap_v_m),
            "panel_gap_width_m": job.gap_width_m,
        }  # fmt: skip
    return meta


def _switch_meta(index: int, patch: PatchJob) -> dict[str, Any]:
    """The reconfiguration move before patch ``index`` (``arm.branches``); {} when none."""
    path_q_rad = patch.reconfigure_q_rad
    if path_q_rad is None:
        return {}
    return {
        "patch": index, "station": patch.station, "row": patch.row,
        "path_q_rad": np.asarray(path_q_rad).round(6).tolist(),
    }  # fmt: skip


def _patch_meta(index: int, patch: PatchJob, first_pass_index: int) -> dict[str, Any]:
    entry = {
        "index": index, "station": patch.station, "row": patch.row, "column": patch.column,
        "rail_position_m": patch.rail_position_m, "plane": _plane_dict(patch.prior.plane),
        "region": patch.prior.region.model_dump(), "area": patch.area.model_dump(),
        "raster_uv_m": patch.raster.vertices_uv_m.tolist(), "first_pass_index": first_pass_index,
    }  # fmt: skip
    if patch.raster.blended:
        entry["path_uv_m"] = patch.raster.path_uv_m().round(6).tolist()
    return entry


def _plane_dict(plane: ReferencePlane) -> dict[str, Any]:
    return {"origin_m": plane.origin_m.tolist(), "R_0P": plane.R_0P.tolist()}
