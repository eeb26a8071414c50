"""The station plan on the arm's model: every patch walked from its station, checked by FK."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from cabclean.arm.clearance import LINK_CLEARANCE_M, clearance_warning, plan_clearances
from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.arm.placement import MIN_JOINT_MARGIN_RAD
from cabclean.arm.reach import PatchReach, arm_on_base, reach_plan, reach_problem
from cabclean.config import RailConfig, load_config
from cabclean.planning.felt_prior import planned_front
from cabclean.planning.job import front_plan
from cabclean.planning.stations import (
    COVERAGE_CELL_M,
    Rail,
    StationPlan,
    coverage_cells,
    plan_stations,
    uncovered_strips,
)
from cabclean.prior import CoarsePoint, CoarseShape, ReferencePlane, front_prior

NARROW_FRONT = ["prior.width_m=0.7"]  # one station of four patches, bottom edge to wash line


@pytest.fixture(scope="module")
def narrow() -> tuple[StationPlan, list[PatchReach]]:
    config = load_config(None, NARROW_FRONT)
    rail = RailConfig()
    plan = plan_stations(
        front_prior(config), Rail(rail.start_m, rail.end_m), config.task, config.tool.pad_width_m
    )
    return plan, reach_plan(config, plan)


def test_every_patch_from_the_bottom_edge_to_the_wash_line_is_reached(narrow) -> None:
    plan, reaches = narrow
    assert len(reaches) == len(plan.patches) == 4
    assert [reach_problem(reach) for reach in reaches] == [None] * 4


def test_taller_patches_halve_the_narrow_fronts_rows_and_are_each_reached() -> None:
    # The target 1.49 m high shares 2 cm seams: ceil((1.49 - 0.02) / (0.78 - 0.02)) = 2 rows
    # of (1.49 + 0.02) / 2 = 0.755 m on the cab's plane; each raster region (in its own plane)
    # within the key, every patch walked from the station. The top patch's plane leans back
    # less than the front's top, so its capped region leaves the target's two top corners
    # uncovered, one 5 mm cell each: within the verdict's widest strip.
    config = load_config(None, [*NARROW_FRONT, "task.patch_max_height_m=0.78"])
    plan = front_plan(config)
    assert [len(station.patches) for station in plan.stations] == [2]
    for patch in plan.patches:
        assert patch.area.v_max_m - patch.area.v_min_m == pytest.approx(0.755)
        assert 0.4 < patch.region.v_max_m - patch.region.v_min_m <= 0.78
    cells = coverage_cells(planned_front(config), plan.target, plan.patches, plan.pad_width_m)
    for strip in uncovered_strips(cells):
        assert "top" in strip.edges
        assert strip.box.u_max_m - strip.box.u_min_m == pytest.approx(COVERAGE_CELL_M)
        assert strip.box.v_max_m - strip.box.v_min_m == pytest.approx(COVERAGE_CELL_M)
    assert [reach_problem(reach) for reach in reach_plan(config, plan)] == [None, None]


def test_the_walks_put_the_pad_on_each_patch_plane_facing_it(narrow) -> None:
    # Forward kinematics of the walk's own configurations, on a model built for the check: the
    # pad face S lies at the sample's (u, v, depth) of the patch's plane, the tool axis along
    # its normal, and every joint keeps 0.2 rad from its limits.
    plan, reaches = narrow
    config = load_config(None, NARROW_FRONT)
    arm = arm_on_base(config, plan.stations[0].base_m)
    data = mujoco.MjData(arm.model)
    p_NS = arm.tool.p_NS(config.task.force_n)
    low, high = arm.arm.joint_range_rad.T
    for reach, patch in zip(reaches, plan.stations[0].patches, strict=True):
        walk = reach.placement.reach
        assert walk.failure is None
        for uvd_m, q_rad in zip(walk.uvd_m, walk.q_rad, strict=True):
            data.qpos[arm.arm.qpos_adr] = q_rad
            mujoco.mj_kinematics(arm.model, data)
            R_0N = data.site_xmat[arm.arm.flange_site].reshape(3, 3)
            p_0S = data.site_xpos[arm.arm.flange_site] + R_0N @ p_NS
            assert np.linalg.norm(p_0S - patch.plane.to_world(*uvd_m)) < 1e-4
            assert R_0N[:, 2] @ patch.plane.normal > np.cos(1e-3)
        margins = np.minimum(walk.q_rad - low, high - walk.q_rad)
        assert margins.min() >= MIN_JOINT_MARGIN_RAD


class _Bump:
    """The prior's shape with a flat bump ``bump_depth_m`` deep (along the cab's normal) within
    ``BUMP_RADIUS_M`` of plane coordinates ``centre_uv_m``: a piece of vehicle in the arm's way."""

    BUMP_RADIUS_M = 0.1

    def __init__(self, shape: CoarseShape, centre_uv_m: np.ndarray, bump_depth_m: float) -> None:
        self.shape, self.centre_uv_m, self.bump_depth_m = shape, centre_uv_m, bump_depth_m

    @property
    def plane(self) -> ReferencePlane:
        return self.shape.plane

    def point(self, u_m: np.ndarray, v_m: np.ndarray) -> CoarsePoint:
        u_m, v_m = np.asarray(u_m, dtype=float), np.asarray(v_m, dtype=float)
        near = np.hypot(u_m - self.centre_uv_m[0], v_m - self.centre_uv_m[1]) < self.BUMP_RADIUS_M
        far = self.shape.point(u_m, v_m)
        depth_m = np.where(near, self.bump_depth_m, far.depth_m)
        normal_0 = np.where(near[..., None], self.plane.normal, far.normal_0)
        uvd = np.stack([u_m, v_m, depth_m], axis=-1)
        return CoarsePoint(depth_m, self.plane.origin_m + uvd @ self.plane.R_0P.T, normal_0)


def test_the_narrow_fronts_links_keep_their_clearance_from_the_prior(narrow) -> None:
    plan, reaches = narrow
    config = load_config(None, NARROW_FRONT)
    links = plan_clearances(config, plan, front_prior(config), reaches)
    assert len(links) == 4
    assert min(link.clearance_m for link in links) >= LINK_CLEARANCE_M
    assert [clearance_warning(link) for link in links] == [None] * 4


def test_a_vehicle_reaching_the_elbow_is_named_with_its_station_and_row(narrow) -> None:
    # The elbow's cylinder (75 mm radius) in the first patch's start pose (the walk left out:
    # the bump stands in the wrist's way there), by forward kinematics on a model built for
    # the check; the bump's face 2 cm behind its axis.
    plan, reaches = narrow
    config = load_config(None, NARROW_FRONT)
    arm = arm_on_base(config, plan.stations[0].base_m)
    data = mujoco.MjData(arm.model)
    data.qpos[arm.arm.qpos_adr] = reaches[0].placement.start.q_rad
    mujoco.mj_kinematics(arm.model, data)
    elbow = mujoco.mj_name2id(
        arm.model, mujoco.mjtObj.mjOBJ_GEOM, ARM_PREFIX + "upper_arm_elbow_col"
    )
    front = front_prior(config)
    u_m, v_m, depth_m = front.plane.to_plane(data.geom_xpos[elbow])
    radius_m = float(arm.model.geom_size[elbow, 0])
    placement = reaches[0].placement
    start_only = replace(placement, reach=replace(placement.reach, q_rad=placement.reach.q_rad[:0]))
    bump = _Bump(front, np.array([u_m, v_m]), depth_m + 0.02)
    link = plan_clearances(config, plan, bump, [reaches[0]._replace(placement=start_only)])[0]
    assert link.geom in {"upper_arm_elbow_col", "forearm_elbow_col"}  # the elbow's two
    assert link.clearance_m <= 0.02 - radius_m + 1e-9
    warning = clearance_warning(link)
    assert warning is not None
    assert warning.startswith(f"station S1, row {reaches[0].row + 1} ")
    assert "cm inside the prior's shape" in warning
