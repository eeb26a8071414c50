"""The first job's touch map as the next job's coarse shape (``planning.felt_prior``; issue 30,
item 3): the felt surface where the map was felt, the told one beyond, and the planes on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cabclean.config import ConfigError, RegionConfig, load_config
from cabclean.planning.felt_prior import FELT_CLEARANCE_M, FeltPrior, planned_front
from cabclean.planning.job import front_plan
from cabclean.prior import assumed_surface, front_prior, vertical_plane

CELL_M = 0.01
FELT_U_M = (-0.6, 0.6)  # the felt part of the front (a map of cells over it)
FELT_V_M = (0.7, 1.5)


def _plate_map(path: Path, depth_of_uv) -> Path:
    """A ``touch_map.npz`` felt everywhere on its grid, the surface ``depth_of_uv(u, v)`` on the
    cab's reference plane, its normals the surface's."""
    plane = vertical_plane()
    cols = round((FELT_U_M[1] - FELT_U_M[0]) / CELL_M)
    rows = round((FELT_V_M[1] - FELT_V_M[0]) / CELL_M)
    u = FELT_U_M[0] + (np.arange(cols) + 0.5) * CELL_M
    v = FELT_V_M[0] + (np.arange(rows) + 0.5) * CELL_M
    uu, vv = np.meshgrid(u, v)
    depth_m = depth_of_uv(uu, vv)
    slope_v, slope_u = np.gradient(depth_m, CELL_M)
    normal_P = np.stack([-slope_u, -slope_v, np.ones_like(uu)], axis=-1)
    normal_P /= np.linalg.norm(normal_P, axis=-1, keepdims=True)
    np.savez_compressed(
        path, depth_m=depth_m, surface_depth_m=depth_m,
        felt_uv_m=np.stack([uu, vv], axis=-1), normal_0=normal_P @ plane.R_0P.T,
        count=np.ones(depth_m.shape, dtype=int), last_seen_s=np.zeros(depth_m.shape),
        lag_s=np.zeros(depth_m.shape), u0_m=FELT_U_M[0], v0_m=FELT_V_M[0], cell_m=CELL_M,
        origin_m=plane.origin_m, R_0P=plane.R_0P,
    )  # fmt: skip
    return path


def _planned(tmp_path: Path, depth_of_uv) -> FeltPrior:
    path = _plate_map(tmp_path / "touch_map.npz", depth_of_uv)
    config = load_config(None, [f"prior.touch_map={path}", "prior.plan_from_touch_map=true"])
    shape = planned_front(config)
    assert isinstance(shape, FeltPrior)
    return shape


def test_the_shape_is_the_felt_surface_where_felt_and_the_told_one_beyond(tmp_path: Path) -> None:
    shape = _planned(tmp_path, lambda u, v: 0.1 + 0.0 * u)  # a plate 10 cm behind the plane
    told = front_prior(load_config(None, []))
    np.testing.assert_allclose(shape.point(0.2, 1.1).depth_m, 0.1, atol=1e-9)
    np.testing.assert_allclose(shape.point(0.2, 1.1).normal_0, vertical_plane().normal, atol=1e-9)
    far_u, far_v = 1.25, 1.9  # 7 cm and more from any felt cell
    np.testing.assert_allclose(shape.point(far_u, far_v).depth_m, told.point(far_u, far_v).depth_m)
    assert shape.outline(1.99) == told.outline(1.99)  # the map does not know where the front ends


def test_a_patch_plane_on_felt_ground_is_the_felt_slope_its_clearance_in_front(
    tmp_path: Path,
) -> None:
    slope = 0.2  # the felt surface leans back 0.2 m a metre up
    shape = _planned(tmp_path, lambda u, v: 0.05 + slope * (v - 1.0))
    area = RegionConfig(u_min_m=-0.3, u_max_m=0.3, v_min_m=0.9, v_max_m=1.3)
    plane = shape.patch_plane(area)
    expected_normal_P = np.array([0.0, -slope, 1.0]) / np.hypot(slope, 1.0)
    np.testing.assert_allclose(plane.normal, vertical_plane().R_0P @ expected_normal_P, atol=1e-6)
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 13), np.linspace(0.9, 1.3, 9))
    behind_m = (shape.point(u, v).point_0 - plane.origin_m) @ plane.normal
    assert shape.clearance_m == FELT_CLEARANCE_M
    np.testing.assert_allclose(behind_m.min(), FELT_CLEARANCE_M, atol=1e-6)


def test_the_station_plan_puts_its_middle_patches_on_the_felt_depth(tmp_path: Path) -> None:
    """The told prior's middle is at depth 0; felt 8 cm deeper, its patches' planes go there."""
    path = _plate_map(tmp_path / "touch_map.npz", lambda u, v: 0.08 + 0.0 * u)
    overrides = [f"prior.touch_map={path}"]
    told_plan = front_plan(load_config(None, overrides))
    felt_plan = front_plan(load_config(None, [*overrides, "prior.plan_from_touch_map=true"]))

    def middle_depths_m(plan) -> list[float]:
        return [
            float(patch.plane.origin_m @ vertical_plane().normal)
            for station in plan.stations for patch in station.patches
            if FELT_U_M[0] + 0.1 < patch.area.u_min_m and patch.area.u_max_m < FELT_U_M[1] - 0.1
            and FELT_V_M[0] + 0.1 < patch.area.v_min_m and patch.area.v_max_m < FELT_V_M[1] - 0.1
        ]  # fmt: skip

    felt = middle_depths_m(felt_plan)
    assert felt, "no patch lies wholly on the felt part"
    np.testing.assert_allclose(felt, 0.08 - FELT_CLEARANCE_M, atol=1e-6)
    assert max(middle_depths_m(told_plan)) < 0.03  # planned on the told shape, far from it


def test_the_felt_lean_is_carried_past_the_outermost_felt_cells(tmp_path: Path) -> None:
    """Half a pad above the top track the surface leans on as felt, not as told."""
    slope = 0.24  # about 13.5 deg
    shape = _planned(tmp_path, lambda u, v: slope * (v - 1.0))
    above_m = 0.06  # past the felt grid's top (1.5 m), within EXTEND_M of it
    v_m = FELT_V_M[1] + above_m
    np.testing.assert_allclose(shape.point(0.0, v_m).depth_m, slope * (v_m - 1.0), atol=1e-9)


def test_planning_from_a_touch_map_needs_one() -> None:
    with pytest.raises(ConfigError, match=r"prior\.plan_from_touch_map: needs prior\.touch_map"):
        planned_front(load_config(None, ["prior.plan_from_touch_map=true"]))


def test_a_patchs_touch_map_on_its_own_plane_is_refused(tmp_path: Path) -> None:
    path = _plate_map(tmp_path / "touch_map.npz", lambda u, v: 0.05 + 0.0 * u)
    with np.load(path) as data:
        moved = {key: data[key] for key in data.files}
    moved["origin_m"] = np.array([0.02, 0.0, 0.0])  # a patch's plane, in front of the cab's
    np.savez_compressed(path, **moved)
    overrides = [f"prior.touch_map={path}", "prior.plan_from_touch_map=true"]
    with pytest.raises(ConfigError, match="lies on another plane than the cab's"):
        planned_front(load_config(None, overrides))


def test_the_run_says_the_front_is_planned_on_the_map(tmp_path: Path) -> None:
    path = _plate_map(tmp_path / "touch_map.npz", lambda u, v: 0.05 + 0.0 * u)
    told = assumed_surface(
        load_config(None, [f"prior.touch_map={path}", "prior.plan_from_touch_map=true"])
    )
    assert f"planned on the surface the touch map {path} felt" in told
    assert "planned on" not in assumed_surface(load_config(None, [f"prior.touch_map={path}"]))
