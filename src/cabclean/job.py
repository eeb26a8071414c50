"""The job the robot executes: its patches in order, each with its prior, raster and station.

A job is the station plan made executable (Sec. 3.2): for every patch, what its supervisor is
told (the patch's own plane and region, the wash line, where the surface starts along the
plane's normal) and its raster, with the rail position of its station. The single patch of
``task.scope: patch`` is a job of one patch and no rail. The job planner
(``planning.job.plan_job``) makes it from what the robot knows; the stack runs it, on the
simulator's arm or a real one alike.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cabclean.config import RegionConfig
from cabclean.planning.learned_surface import SurfaceAhead
from cabclean.planning.raster import RasterPlan
from cabclean.prior import PriorKnowledge, ReferencePlane


class PlanTimes(NamedTuple):
    """The job's estimated robot time, split by what the arm does as ``metrics.job`` measures
    it: passes, turns (the steps between passes), transitions (approach, contact, force ramp,
    settle, lift-off), free moves, rail moves."""

    sweep_s: float  # the passes
    turn_s: float  # the steps between them
    transition_s: float
    move_s: float
    rail_move_s: float

    @property
    def total_s(self) -> float:
        return self.sweep_s + self.turn_s + self.transition_s + self.move_s + self.rail_move_s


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
    reconfigure_q_rad: np.ndarray | None = None  # (k, n) postures of a joint-space move onto
    # another IK branch before it (``arm.branches``), from the parked posture; None: none


class JobPlan(NamedTuple):
    """The patches in the order they are cleaned, and the area they clean together.

    Between stations the tool travels at ``transfer_depth_m`` along the cab plane's normal,
    ``planning.stations.TRANSFER_CLEARANCE_M`` in front of the coarse shape's nearest point over the
    target.
    """

    patches: tuple[PatchJob, ...]
    target: RegionConfig  # the area judged for coverage, on the cab's reference plane
    rail_axis_0: np.ndarray | None  # (3,) unit vector of the rail in the world; None: no rail
    cab_plane: ReferencePlane
    transfer_depth_m: float
    estimate: PlanTimes | None = None  # the planner's time for the job; None: not estimated
    gap_u_m: tuple[float, ...] = ()  # panel gaps known before the job, on the cab's plane
    gap_v_m: tuple[float, ...] = ()
    gap_width_m: float = 0.0  # their width: strips excluded from the target
    base_placed: str | None = None  # how ``robot.base_pos_m: auto`` placed the base, if it did
    start_q_rad: np.ndarray | None = None  # the first patch's start pose, if planned by branch

    @property
    def stations(self) -> int:
        return 1 + max(patch.station for patch in self.patches)

    @property
    def passes_before(self) -> tuple[int, ...]:
        """For each patch, the raster passes of the patches before it: a job-wide pass index."""
        counts = np.cumsum([0] + [patch.raster.passes for patch in self.patches[:-1]])
        return tuple(int(count) for count in counts)
