"""The arm's start pose and its reach along the job's rasters, on the arm's own model.

The station planner (``planning/stations.py``) works from prior knowledge alone; this module
takes its plan to the arm's model: for each station the arm and tool on a fixed base at the
station's point of the rail, and for each patch the same search the single-patch trial uses
(``placement.place_arm``): a start pose from several seeds, then a walk along the whole raster
at the approach stand-off and the contact depths, on one IK branch, with every joint's margin
to its limits. The true surface plays no part.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import mujoco
import numpy as np

from cabclean.arm.holding import ContactWrench
from cabclean.arm.mjcf import ARM_PREFIX, ArmIndex, load_arm_spec
from cabclean.arm.placement import (
    MIN_JOINT_MARGIN_RAD,
    Placement,
    PlacementError,
    ToolPose,
    check_placement,
    contact_depths_m,
    place_arm,
    start_seeds_rad,
)
from cabclean.arm.tool import FLANGE_SITE, mount_rigid_tool
from cabclean.config import TrialConfig
from cabclean.control.tool import ToolModel
from cabclean.job import PatchJob
from cabclean.planning.stations import Patch, StationPlan, rail_hint
from cabclean.planning.supervisor import facing_orientation
from cabclean.prior import vertical_plane

READY_BACKOFF_M = 0.05  # the start pose is this far behind the approach start, along -n
RAIL_SHIFTS_M = (0.05, -0.05, 0.10, -0.10, 0.15, -0.15, 0.20, -0.20, 0.25, 0.30)  # tried in turn


class ArmOnBase(NamedTuple):
    """The arm and its tool alone, on a fixed base: what a reach check needs."""

    model: mujoco.MjModel
    arm: ArmIndex
    tool: ToolModel


class PatchReach(NamedTuple):
    """The walk of one patch from its station."""

    station: int  # index in the plan, 0 first
    row: int
    column: int
    placement: Placement


def arm_on_base(config: TrialConfig, base_pos_m: np.ndarray) -> ArmOnBase:
    """The configured arm with its tool, its base at ``base_pos_m`` turned by the base yaw."""
    spec = mujoco.MjSpec()
    spec.option.timestep = config.sim.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    arm_spec, mount = load_arm_spec(config.robot.mjcf, config.robot.flange)
    mount_rigid_tool(arm_spec.body(mount.body_name), mount.pos, mount.quat, config.tool)
    yaw = math.radians(config.robot.base_yaw_deg)
    frame = spec.worldbody.add_frame(
        pos=np.asarray(base_pos_m, dtype=float).tolist(),
        quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
    )
    spec.attach(arm_spec, prefix=ARM_PREFIX, frame=frame)
    model = spec.compile()
    return ArmOnBase(
        model,
        ArmIndex.from_model(model, ARM_PREFIX + FLANGE_SITE),
        ToolModel.from_config(config.tool),
    )


def home_q(model: mujoco.MjModel, arm: ArmIndex, config: TrialConfig) -> np.ndarray:
    """The first seed of the start-pose search: ``robot.home_q``, the 'home' key, or zeros."""
    n = len(arm.qpos_adr)
    if config.robot.home_q is not None:
        if len(config.robot.home_q) != n:
            raise PlacementError(f"robot.home_q: {len(config.robot.home_q)} angles for {n} joints")
        return np.array(config.robot.home_q, dtype=float)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, ARM_PREFIX + "home")
    if key < 0:
        return np.zeros(n)
    return model.key_qpos[key][arm.qpos_adr].copy()


def start_placement(
    model: mujoco.MjModel,
    arm: ArmIndex,
    tool: ToolModel,
    patch: PatchJob,
    config: TrialConfig,
    branch_q_rad: np.ndarray | None = None,
) -> Placement:
    """The start pose with the pad facing the first patch's plane ``READY_BACKOFF_M`` behind
    its approach start, on ``model`` (the world's copy of the arm, or the arm alone), and its
    walk along the patch's raster.

    The start pose must reach that patch's whole raster on its own IK branch, at the approach
    stand-off and at the contact depths ``contact_depths_m``, with every joint at least
    ``MIN_JOINT_MARGIN_RAD`` from its limits: otherwise the placement is at fault, and the
    PlacementError says where and which joint. With ``branch_q_rad``, the start pose the IK
    solve from that posture reaches, on its branch, not the best of the search's seeds (a
    station run apart keeps the job's branch, which the serial job's arm carries through the
    transfers).
    """
    placement = patch_placement(model, arm, tool, patch, config, branch_q_rad)
    check_placement(placement)
    return placement


def patch_placement(
    model: mujoco.MjModel,
    arm: ArmIndex,
    tool: ToolModel,
    patch: PatchJob,
    config: TrialConfig,
    branch_q_rad: np.ndarray | None = None,
) -> Placement:
    """The best start pose for the first patch and its walk along the patch's raster, as
    ``start_placement`` searches it (from ``branch_q_rad`` alone, if given), unchecked
    (PlacementError when no seed converges)."""
    prior = patch.prior
    pose = ToolPose(tool.p_NS(config.task.force_n), facing_orientation(prior.plane))
    raster_uv_m = patch.raster.vertices_uv_m
    approach_depth_m = prior.expected_start_depth_m - config.task.standoff_m
    start_u_m, start_v_m = (float(x) for x in raster_uv_m[0])
    start_uvd_m = (start_u_m, start_v_m, approach_depth_m - READY_BACKOFF_M)
    seeds = (
        start_seeds_rad(model, arm, home_q(model, arm, config))
        if branch_q_rad is None
        else np.asarray(branch_q_rad, dtype=float)[None, :]
    )
    depths_m = (approach_depth_m, *contact_depths_m(prior.nearest_depth_m))
    wrench = contact_wrench(config, tool)
    return place_arm(
        model, arm, pose, prior.plane, raster_uv_m, depths_m, start_uvd_m, seeds, wrench
    )


def contact_wrench(config: TrialConfig, tool: ToolModel) -> ContactWrench:
    """The wrench the pad presses with at the set point (``arm.holding``)."""
    force_n = config.task.force_n
    return ContactWrench(tool.p_NS(force_n), force_n, config.tool.pad_friction * force_n)


def reach_patch(
    config: TrialConfig, arm: ArmOnBase, patch: Patch, seeds_rad: np.ndarray
) -> Placement:
    """The best start pose for ``patch`` and its walk along the patch's raster.

    The patch's plane is tangent to the coarse shape at its centre and the shape is convex, so
    contact lies at depth 0 or beyond along the plane's normal (``contact_depths_m(0)``); the
    approach starts ``task.standoff_m`` in front of the coarse shape under the first vertex.
    """
    pose = ToolPose(arm.tool.p_NS(config.task.force_n), facing_orientation(patch.plane))
    raster_uv_m = patch.raster.vertices_uv_m
    approach_depth_m = patch.start_depth_m - config.task.standoff_m
    start_u_m, start_v_m = (float(x) for x in raster_uv_m[0])
    start_uvd_m = (start_u_m, start_v_m, approach_depth_m - READY_BACKOFF_M)
    depths_m = (approach_depth_m, *contact_depths_m(0.0))
    return place_arm(
        arm.model, arm.arm, pose, patch.plane, raster_uv_m, depths_m, start_uvd_m, seeds_rad,
        contact_wrench(config, arm.tool),
    )  # fmt: skip


def reach_plan(config: TrialConfig, plan: StationPlan) -> list[PatchReach]:
    """Every patch of ``plan`` walked from its station, in plan order."""
    reaches = []
    for index, station in enumerate(plan.stations):
        arm = arm_on_base(config, station.base_m)
        seeds = start_seeds_rad(arm.model, arm.arm, home_q(arm.model, arm.arm, config))
        for patch in station.patches:
            placement = reach_patch(config, arm, patch, seeds)
            reaches.append(PatchReach(index, patch.row, patch.column, placement))
    return reaches


def reach_problem(reach: PatchReach, min_margin_rad: float = MIN_JOINT_MARGIN_RAD) -> str | None:
    """One line naming what keeps a patch from being cleaned from its station, or None."""
    where = (
        f"station S{reach.station + 1} cannot clean the patch in row {reach.row + 1} of column "
        f"{reach.column + 1}"
    )
    walk = reach.placement.reach
    if walk.failure is not None:
        u, v, depth = walk.failure.uvd_m
        joint = f" ({walk.failure.joint})" if walk.failure.joint else ""
        return (
            f"robot.rail.start_m: {where}: {walk.failure.reason} at (u, v) = ({u:.2f}, {v:.2f}) m "
            f"of its plane, depth {depth:.3f} m{joint}; move the rail or lower surface.wash_line_m"
        )
    worst = int(np.argmin(walk.min_margin_rad))
    if walk.min_margin_rad[worst] < min_margin_rad:
        return (
            f"robot.rail.start_m: {where}: {walk.joint_names[worst]} comes within "
            f"{walk.min_margin_rad[worst]:.2f} rad of its limit (at least {min_margin_rad} rad "
            "asked); move the rail or lower surface.wash_line_m"
        )
    return None


def reaching_rail_hint(config: TrialConfig, plan: StationPlan, reach: PatchReach) -> str:
    """The rail that would reach the patch ``reach`` could not: the first of ``RAIL_SHIFTS_M``
    along the cab's normal (nearer first) from which its raster is walked without a problem,
    as ``stations.rail_hint`` words it; nothing if none is."""
    station = plan.stations[reach.station]
    patch = next(p for p in station.patches if (p.row, p.column) == (reach.row, reach.column))
    normal_0 = vertical_plane().normal
    for shift_m in RAIL_SHIFTS_M:
        arm = arm_on_base(config, station.base_m + shift_m * normal_0)
        seeds = start_seeds_rad(arm.model, arm.arm, home_q(arm.model, arm.arm, config))
        placement = reach_patch(config, arm, patch, seeds)
        if reach_problem(reach._replace(placement=placement)) is None:
            return rail_hint(plan.rail, normal_0, shift_m)
    return ""


def reach_to_dict(reach: PatchReach) -> dict[str, Any]:
    """The walk's figures for ``plan.json``."""
    walk = reach.placement.reach
    failure = walk.failure
    return {
        "station": reach.station,
        "row": reach.row,
        "column": reach.column,
        "reached": failure is None,
        "failure": None if failure is None else failure._asdict(),
        "min_margin_rad": _finite_or_none(walk.margin_rad),  # None: no joint has limits
        "margins_rad": {name: _finite_or_none(m) for name, m in walk.margins_by_joint().items()},
        "start_q_rad": reach.placement.start.q_rad.tolist(),
    }


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None
