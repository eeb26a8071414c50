"""The job the robot executes: its patches in order, each with its prior, raster and station.

A job is the station plan made executable (Sec. 3.2): for every patch, what its supervisor is
told (the patch's own plane and region, the wash line, where the surface starts along the
plane's normal) and its raster, with the rail position of its station. The single patch of
``task.scope: patch`` is a job of one patch and no rail.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cabclean.config import RailConfig, RegionConfig, TrialConfig
from cabclean.planning.learned_surface import LearnedSurface, SurfaceAhead, surface_ahead
from cabclean.planning.raster import RasterPlan
from cabclean.planning.stations import TRANSFER_CLEARANCE_M, Rail, StationPlan, plan_stations
from cabclean.prior import FrontPrior, PriorKnowledge, ReferencePlane, front_prior
from cabclean.rail import rail_axis_0


class PatchJob(NamedTuple):
    """One patch as its supervisor runs it."""

    station: int  # index of its station in the job, 0 first
    row: int  # 0: the top row
    column: int  # 0: the column of lowest u
    prior: PriorKnowledge  # the patch's plane, raster region, wash line and nearest depth
    raster: RasterPlan
    area: RegionConfig  # what it cleans, on the cab's reference plane (the soil map's)
    rail_position_m: float | None  # where its station is on the rail; None: a fixed base
    ahead: SurfaceAhead | None = None  # the learned surface's motion along its raster, if any


class JobPlan(NamedTuple):
    """The patches in the order they are cleaned, and the area they clean together.

    Between stations the tool travels at ``transfer_depth_m`` along the cab plane's normal,
    ``stations.TRANSFER_CLEARANCE_M`` in front of the coarse shape's nearest point over the
    target.
    """

    patches: tuple[PatchJob, ...]
    target: RegionConfig  # the area judged for coverage, on the cab's reference plane
    rail_axis_0: np.ndarray | None  # (3,) unit vector of the rail in the world; None: no rail
    cab_plane: ReferencePlane
    transfer_depth_m: float

    @property
    def stations(self) -> int:
        return 1 + max(patch.station for patch in self.patches)

    @property
    def passes_before(self) -> tuple[int, ...]:
        """For each patch, the raster passes of the patches before it: a job-wide pass index."""
        counts = np.cumsum([0] + [patch.raster.passes for patch in self.patches[:-1]])
        return tuple(int(count) for count in counts)


def single_patch_job(prior: PriorKnowledge, raster: RasterPlan) -> JobPlan:
    """The job of one patch on the reference plane, from a fixed base (it has no transfer)."""
    patch = PatchJob(0, 0, 0, prior, raster, prior.region, None)
    transfer_depth_m = prior.nearest_depth_m - TRANSFER_CLEARANCE_M
    return JobPlan((patch,), prior.region, None, prior.plane, transfer_depth_m)


def job_rail(config: TrialConfig) -> RailConfig:
    """The rail a whole-front job rides: ``robot.rail``, else the default rail."""
    return config.robot.rail or RailConfig()


def front_plan(config: TrialConfig) -> StationPlan:
    """The station plan of the whole front from the configuration's prior knowledge."""
    rail = job_rail(config)
    planning_rail = Rail(
        rail.start_m, rail.end_m, rail.max_speed_m_s, rail.max_accel_m_s2,
        keys=("robot.rail.start_m", "robot.rail.end_m"),
    )  # fmt: skip
    return plan_stations(front_prior(config), planning_rail, config.task, config.tool.pad_width_m)


def front_job(plan: StationPlan, front: FrontPrior, rail: RailConfig) -> JobPlan:
    """The whole front's job from its station plan, in plan order.

    Every patch's plane is tangent to the convex coarse shape, so the surface is expected to
    start at depth 0 along its normal (``stations`` module docstring), and under the raster's
    first vertex where the coarse shape lies there (``Patch.start_depth_m``).
    """
    patches = []
    for index, station in enumerate(plan.stations):
        for patch in station.patches:
            prior = PriorKnowledge(
                patch.plane, patch.region, front.wash_line_m, 0.0, patch.start_depth_m
            )
            rail_m = station.rail_position_m
            patches.append(
                PatchJob(index, patch.row, patch.column, prior, patch.raster, patch.area, rail_m)
            )
    return JobPlan(
        tuple(patches), plan.target, rail_axis_0(rail), front.plane, plan.transfer_depth_m
    )


def with_learned_surface(job: JobPlan, surface: LearnedSurface, lead_s: float) -> JobPlan:
    """The job with each patch's raster carried onto a learned surface (issue 15), ``lead_s``
    ahead: the turn its moment loops are fed forward (``planning.learned_surface``)."""
    patches = tuple(
        patch._replace(ahead=surface_ahead(surface, patch.prior.plane, patch.raster, lead_s))
        for patch in job.patches
    )
    return job._replace(patches=patches)
