"""The arm's links against the prior's coarse shape, along the postures the planner walked.

The reach check (``arm.reach``) walks each patch's raster on one IK branch and judges the
joints; nothing there keeps a link off the vehicle. Here each colliding geom of the arm (the
links; the rigid tool on the arm's own model collides with nothing) is measured, in every
posture of a patch's walk and its start pose, against the coarse shape along the cab's normal:
the gap between the shape and the geom's nearest point, turned onto the shape's own normal.

A capsule or cylinder counts as spheres of its radius on its axis (``AXIS_SAMPLES`` of them,
ends included), any other geom as its bounding sphere: nearer than the geom itself, never
farther. The check is the planner's warning, before a run; the true surface plays no part.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import mujoco
import numpy as np

from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.arm.reach import ArmOnBase, PatchReach, arm_on_base
from cabclean.config import TrialConfig
from cabclean.planning.stations import StationPlan
from cabclean.prior import CoarseShape

LINK_CLEARANCE_M = 0.03  # a link nearer than this to the coarse shape is named before a run
AXIS_SAMPLES = 5  # spheres along a capsule's or cylinder's axis, its ends included
_AXIAL = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))


class LinkClearance(NamedTuple):
    """The link nearest the coarse shape along one patch's walk."""

    station: int  # index in the plan, 0 first
    row: int
    column: int
    geom: str  # the arm model's geom, without the scene's prefix
    clearance_m: float  # < 0: inside the shape
    point_0: np.ndarray  # (3,) the geom's point nearest the shape (an axis sphere's centre)


def link_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Indices of the geoms of ``model`` that collide (contype or conaffinity set)."""
    return np.flatnonzero((model.geom_contype != 0) | (model.geom_conaffinity != 0))


def geom_spheres(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spheres covering ``geoms`` in ``data``'s posture (kinematics done): centres (k, 3),
    radii (k,) and the geom of each (k,)."""
    centres, radii, owners = [], [], []
    steps = np.linspace(-1.0, 1.0, AXIS_SAMPLES)
    for g in geoms:
        if int(model.geom_type[g]) in _AXIAL:
            axis_0 = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g, 1]
            centres.append(data.geom_xpos[g] + np.outer(steps, axis_0))
            radii.append(np.full(AXIS_SAMPLES, model.geom_size[g, 0]))
            owners.append(np.full(AXIS_SAMPLES, g))
        else:
            centres.append(data.geom_xpos[g][None, :])
            radii.append(np.array([model.geom_rbound[g]]))
            owners.append(np.array([g]))
    return np.vstack(centres), np.concatenate(radii), np.concatenate(owners)


def sphere_clearance_m(
    front: CoarseShape, centres_0: np.ndarray, radii_m: np.ndarray
) -> np.ndarray:
    """Each sphere's gap to the coarse shape (k,): the shape's depth under its centre less the
    centre's, along the cab's normal, times the cosine of the shape's normal to it, less the
    radius (the sphere's distance to the shape's tangent plane there)."""
    uvd_m = front.plane.to_plane(centres_0)
    shape = front.point(uvd_m[:, 0], uvd_m[:, 1])
    cosine = shape.normal_0 @ front.plane.normal
    return (shape.depth_m - uvd_m[:, 2]) * cosine - radii_m


def walk_clearance(
    arm: ArmOnBase, front: CoarseShape, reach: PatchReach, geoms: np.ndarray
) -> LinkClearance:
    """The least link clearance over the start pose and every posture of ``reach``'s walk."""
    model, data = arm.model, mujoco.MjData(arm.model)
    postures = np.vstack([reach.placement.start.q_rad[None, :], reach.placement.reach.q_rad])
    best = LinkClearance(reach.station, reach.row, reach.column, "", np.inf, np.full(3, np.nan))
    for q_rad in postures:
        data.qpos[arm.arm.qpos_adr] = q_rad
        mujoco.mj_kinematics(model, data)
        centres, radii, owners = geom_spheres(model, data, geoms)
        clearance = sphere_clearance_m(front, centres, radii)
        k = int(np.argmin(clearance))
        if clearance[k] < best.clearance_m:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(owners[k])) or ""
            best = best._replace(
                geom=name.removeprefix(ARM_PREFIX), clearance_m=float(clearance[k]),
                point_0=centres[k].copy(),
            )  # fmt: skip
    return best


def plan_clearances(
    config: TrialConfig, plan: StationPlan, front: CoarseShape, reaches: Sequence[PatchReach]
) -> list[LinkClearance]:
    """Each walked patch's least link clearance, in the order of ``reaches``
    (``arm.reach.reach_plan``'s)."""
    arms: dict[int, ArmOnBase] = {}
    out = []
    for reach in reaches:
        if reach.station not in arms:
            arms[reach.station] = arm_on_base(config, plan.stations[reach.station].base_m)
        arm = arms[reach.station]
        out.append(walk_clearance(arm, front, reach, link_geoms(arm.model)))
    return out


def clearance_warning(link: LinkClearance, within_m: float = LINK_CLEARANCE_M) -> str | None:
    """One line naming a station and row whose link comes within ``within_m`` of the coarse
    shape, or None."""
    if link.clearance_m >= within_m:
        return None
    gap_cm = 100 * abs(link.clearance_m)
    how = f"{gap_cm:.1f} cm inside" if link.clearance_m < 0 else f"within {gap_cm:.1f} cm of"
    x, y, z = link.point_0
    return (
        f"station S{link.station + 1}, row {link.row + 1} (column {link.column + 1}): the arm's "
        f"{link.geom} comes {how} the prior's shape of the vehicle at ({x:.2f}, {y:.2f}, "
        f"{z:.2f}) m (at least {100 * within_m:.0f} cm asked); move the rail or change "
        "robot.home_q"
    )


def clearance_to_dict(link: LinkClearance) -> dict[str, Any]:
    """The figures for ``plan.json``."""
    return {
        "station": link.station,
        "row": link.row,
        "column": link.column,
        "geom": link.geom,
        "clearance_m": link.clearance_m,
        "point_m": link.point_0.tolist(),
    }
