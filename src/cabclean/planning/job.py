"""The job planner: the robot's job composed from what it knows, above the world.

From ``prior.*``, ``task.*`` and ``robot.*`` alone (never the true ``surface.*``, but for the
wash line, a rule of the depot told as it is) it makes the ``JobPlan`` (``cabclean.job``): the
single patch of ``task.scope: patch`` on the reference plane, or the station plan of the whole
front (Sec. 3.2) on the rail, either fed forward with ``prior.touch_map``'s learned surface.
``runner`` hands it to the simulator, ``hardware`` to a real arm.
"""

from __future__ import annotations

from typing import NamedTuple

from cabclean.arm.base_search import place_base
from cabclean.arm.branches import BranchPlan, plan_branches
from cabclean.config import RailConfig, TrialConfig
from cabclean.job import JobPlan, PatchJob, PlanTimes
from cabclean.planning.felt_prior import planned_front
from cabclean.planning.learned_surface import LearnedSurface, load_learned_surface, surface_ahead
from cabclean.planning.raster import RasterPlan, plan_for_task
from cabclean.planning.reconfigure import JointMove
from cabclean.planning.stations import (
    TRANSFER_CLEARANCE_M,
    PatchLimits,
    Rail,
    StationPlan,
    coarse_normal_0,
    plan_stations,
    transition_s,
)
from cabclean.prior import CoarseShape, PriorKnowledge, expected_nearest_depth_m, vertical_plane
from cabclean.rail import rail_axis_0
from cabclean.scan_gaps import FOUND_WITHIN_M, ScanGaps, scan_gaps


class PlannedJob(NamedTuple):
    """The job and the configuration the robot's cell is set up with for it."""

    config: TrialConfig  # ``robot.rail`` and ``robot.base_pos_m`` at the job's first station
    job: JobPlan


def plan_job(config: TrialConfig) -> PlannedJob:
    """The job of ``task.scope`` and the configuration its cell starts from.

    ``patch``: ``task.region`` on the reference plane from the configured base (or the one
    ``robot.base_pos_m: auto`` places: ``arm.base_search``), the surface expected at
    ``prior.expected_nearest_depth_m``. ``front``: the station plan of the whole
    front (``front_plan``) on ``robot.rail`` or the default rail, the base starting at the first
    station, from the coarse shape of ``prior.*`` or of ``prior.scan``, with
    ``prior.touch_map``'s felt surface in it if asked (``planned_front``); with
    ``safety.link_clearance_m`` set, each patch on the IK branch that keeps every link that far
    off the shape, switched by reconfiguration moves (``arm.branches``).
    """
    if config.task.scope == "patch":
        prior = PriorKnowledge(
            vertical_plane(), config.task.region, config.surface.wash_line_m,
            expected_nearest_depth_m(config),
        )  # fmt: skip
        raster = plan_for_task(config.task, config.tool.pad_width_m, single=True)
        estimate = PlanTimes(
            raster.duration_s - raster.turn_s, raster.turn_s, transition_s(config.task), 0.0, 0.0
        )
        job = single_patch_job(prior, raster)._replace(estimate=estimate)
        job = _with_known_gaps(_with_touch_map(job, config), config)
        if config.robot.base_pos_m != "auto":
            return PlannedJob(config, job)
        base = place_base(config, job.patches[0])
        robot = config.robot.model_copy(update={"base_pos_m": tuple(base.base_m.tolist())})
        job = job._replace(base_placed=base.sentence())
        return PlannedJob(config.model_copy(update={"robot": robot}), job)
    rail = job_rail(config)
    front = planned_front(config)
    plan = front_plan(config, front)
    robot = config.robot.model_copy(
        update={"rail": rail, "base_pos_m": tuple(plan.stations[0].base_m.tolist())}
    )
    cell_config = config.model_copy(update={"robot": robot})
    job = front_job(plan, front, rail)
    if config.safety.link_clearance_m is not None:
        job = with_branches(job, plan_branches(config, plan, front, config.safety.link_clearance_m))
    return PlannedJob(cell_config, _with_known_gaps(_with_touch_map(job, config), config))


def with_branches(job: JobPlan, branches: BranchPlan) -> JobPlan:
    """The job started on the branch plan's start pose, with its reconfiguration moves, their
    time (``planning.reconfigure.JointMove``) in the estimate's free moves."""
    patches = list(job.patches)
    for switch in branches.switches:
        patches[switch.patch] = patches[switch.patch]._replace(reconfigure_q_rad=switch.path_q_rad)
    path_s = sum(
        JointMove(s.path_q_rad, s.path_q_rad[0], 0.0).duration_s for s in branches.switches
    )
    estimate = job.estimate
    if estimate is not None:
        estimate = estimate._replace(move_s=estimate.move_s + path_s)
    return job._replace(patches=tuple(patches), start_q_rad=branches.start_q_rad, estimate=estimate)


def _with_known_gaps(job: JobPlan, config: TrialConfig) -> JobPlan:
    """The job told of the panel gaps it knows of (``known_gaps``)."""
    found = scan_gaps(config, job.target) if config.prior.scan_gaps else None
    gap_u_m, gap_v_m, width_m = known_gaps(config, found)
    return job._replace(gap_u_m=gap_u_m, gap_v_m=gap_v_m, gap_width_m=width_m)


def known_gaps(
    config: TrialConfig, found: ScanGaps | None
) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """The panel gaps ``prior.panel_gap_u_m``, ``_v_m`` and ``_width_m`` and those ``found``
    in the scan across its target (``prior.scan_gaps``), the strips then ``FOUND_WITHIN_M``
    wider either side: their u, their v and the strips' width."""
    prior = config.prior
    gap_u_m, gap_v_m = tuple(prior.panel_gap_u_m), tuple(prior.panel_gap_v_m)
    if found is None:
        return gap_u_m, gap_v_m, prior.panel_gap_width_m
    return (
        gap_u_m + found.u_m, gap_v_m + found.v_m,
        prior.panel_gap_width_m + 2.0 * FOUND_WITHIN_M,
    )  # fmt: skip


def _with_touch_map(job: JobPlan, config: TrialConfig) -> JobPlan:
    """The job fed forward with ``prior.touch_map``'s learned surface, when one is given."""
    if config.prior.touch_map is None:
        return job
    surface = load_learned_surface(config.prior.touch_map)
    return with_learned_surface(job, surface, config.control.learned_normal_lead_s)


def single_patch_job(prior: PriorKnowledge, raster: RasterPlan) -> JobPlan:
    """The job of one patch on the reference plane, from a fixed base (it has no transfer)."""
    patch = PatchJob(0, 0, 0, prior, raster, prior.region, None)
    transfer_depth_m = prior.nearest_depth_m - TRANSFER_CLEARANCE_M
    return JobPlan((patch,), prior.region, None, prior.plane, transfer_depth_m)


def job_rail(config: TrialConfig) -> RailConfig:
    """The rail a whole-front job rides: ``robot.rail``, else the default rail."""
    return config.robot.rail or RailConfig()


def front_plan(config: TrialConfig, front: CoarseShape | None = None) -> StationPlan:
    """The station plan of the whole front from the configuration's prior knowledge, on its
    coarse shape ``front`` (default: ``planned_front(config)``)."""
    rail = job_rail(config)
    planning_rail = Rail(
        rail.start_m, rail.end_m, rail.max_speed_m_s, rail.max_accel_m_s2,
        keys=("robot.rail.start_m", "robot.rail.end_m"),
    )  # fmt: skip
    front = planned_front(config) if front is None else front
    limits = PatchLimits(config.task.patch_max_width_m, config.task.patch_max_height_m)
    return plan_stations(front, planning_rail, config.task, config.tool.pad_width_m, limits)


def front_job(plan: StationPlan, front: CoarseShape, rail: RailConfig) -> JobPlan:
    """The whole front's job from its station plan, in plan order.

    Every patch's plane has the coarse shape behind it by the shape's clearance, so the surface
    is expected to start at depth 0 or beyond along its normal (``stations`` module docstring),
    and under the raster's first vertex where the coarse shape less its clearance lies there
    (``Patch.start_depth_m``), with the coarse shape's normal there (``coarse_normal_0``).
    """
    patches = []
    for index, station in enumerate(plan.stations):
        for patch in station.patches:
            start_normal_0 = coarse_normal_0(front, patch.plane, patch.raster.vertices_uv_m[0])
            prior = PriorKnowledge(
                patch.plane, patch.region, front.wash_line_m, 0.0, patch.start_depth_m,
                start_normal_0,
            )  # fmt: skip
            rail_m = station.rail_position_m
            patches.append(
                PatchJob(index, patch.row, patch.column, prior, patch.raster, patch.area, rail_m)
            )
    return JobPlan(
        tuple(patches), plan.target, rail_axis_0(rail), front.plane, plan.transfer_depth_m,
        plan.times,
    )  # fmt: skip


def with_learned_surface(job: JobPlan, surface: LearnedSurface, lead_s: float) -> JobPlan:
    """The job with each patch's raster carried onto a learned surface (issue 15), ``lead_s``
    ahead: the turn its moment loops are fed forward (``planning.learned_surface``)."""
    patches = tuple(
        patch._replace(ahead=surface_ahead(surface, patch.prior.plane, patch.raster, lead_s))
        for patch in job.patches
    )
    return job._replace(patches=patches)
