"""The touch map (issue 15, its first two items): felt points fused on a grid, and judged."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cabclean.config import RegionConfig, SurfaceConfig, ToolConfig
from cabclean.control.tool import ToolModel
from cabclean.log import PHASES, TrialLog
from cabclean.metrics.touch import (
    FOLLOWED_RELIEF_M,
    TouchTruth,
    load_touch_truth,
    touch_map_block,
)
from cabclean.planning.touch_map import TouchMap, TouchMapRecord, load_touch_map, touch_point_0
from cabclean.prior import ReferencePlane, vertical_plane
from cabclean.sim.surfaces import build_surface
from cabclean.sim.tool import PadLayout
from cabclean.sim.trial import save_touch_truth, surface_relief_m

REGION = RegionConfig(u_min_m=0.0, u_max_m=0.1, v_min_m=1.0, v_max_m=1.05)
SLOPE_U, SLOPE_V = 0.1, -0.05  # a tilted plane: depth = 0.02 + 0.1 u - 0.05 (v - 1)


def plane_depth_m(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return 0.02 + SLOPE_U * u + SLOPE_V * (v - 1.0)


def plane_normal_0() -> np.ndarray:
    normal = np.array([1.0, -SLOPE_U, -SLOPE_V])  # world x = n, y = u, z = v
    return normal / np.linalg.norm(normal)


def felt_plane(error_m: float = 0.0) -> tuple[TouchMap, np.ndarray]:
    """A map of the tilted plane felt at 400 points (``error_m`` deeper); the points (u, v)."""
    rng = np.random.default_rng(0)
    uv = np.column_stack([rng.uniform(0.0, 0.1, 400), rng.uniform(1.0, 1.05, 400)])
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    for k, (u, v) in enumerate(uv):
        point_0 = np.array([plane_depth_m(u, v) + error_m, u, v])
        touch.add(point_0, plane_normal_0(), 0.001 * k)
    return touch, uv


def test_the_felt_point_moves_with_the_force_beyond_the_set_point() -> None:
    z_0 = np.array([1.0, 0.0, 0.0])
    p_0S = np.array([0.1, 0.2, 0.3])
    assert np.allclose(touch_point_0(p_0S, z_0, 20.0, 20.0, 3000.0), p_0S)
    assert np.allclose(touch_point_0(p_0S, z_0, 23.0, 20.0, 3000.0), p_0S - [0.001, 0, 0])


def test_a_felt_plane_maps_to_its_depth_and_normal_in_every_felt_cell() -> None:
    touch, uv = felt_plane()
    assert (touch.count > 0).all() and touch.count.sum() == 400  # 5 x 10 cells, every one felt
    rows = np.floor((uv[:, 1] - 1.0) / 0.01).astype(int)
    cols = np.floor(uv[:, 0] / 0.01).astype(int)
    for row, col in {(r, c) for r, c in zip(rows, cols, strict=True)}:
        inside = (rows == row) & (cols == col)
        mean_u, mean_v = uv[inside].mean(axis=0)  # the plane is linear: its mean depth is here
        assert touch.depth_m[row, col] == pytest.approx(plane_depth_m(mean_u, mean_v), abs=1e-12)
    assert np.nanmax(np.abs(touch.normal_0 - plane_normal_0())) < 1e-12


def test_a_point_off_the_grid_is_left_out() -> None:
    touch = TouchMap(vertical_plane(), REGION)
    touch.add(np.array([0.0, 0.5, 1.02]), plane_normal_0(), 0.0)
    assert touch.count.sum() == 0 and np.isnan(touch.depth_m).all()


def test_the_saved_map_reads_back_as_it_was(tmp_path: Path) -> None:
    touch, _ = felt_plane()
    record = load_touch_map(touch.save(tmp_path / "touch_map.npz"))
    assert np.array_equal(record.felt_count, touch.count)
    assert np.allclose(record.depth_m, touch.depth_m) and record.cell_m == 0.01


def test_a_cell_keeps_the_largest_lag_felt_in_it_and_reads_it_back(tmp_path: Path) -> None:
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    for lag_s in (0.01, 0.04, 0.02):
        touch.add(np.array([0.02, 0.055, 1.025]), plane_normal_0(), 0.0, lag_s)
    assert touch.lag_s[2, 5] == 0.04 and np.count_nonzero(touch.lag_s) == 1
    record = load_touch_map(touch.save(tmp_path / "touch_map.npz"))
    np.testing.assert_array_equal(record.lag_s, touch.lag_s)


def test_a_map_saved_before_lags_were_felt_reads_back_with_none(tmp_path: Path) -> None:
    touch, _ = felt_plane()
    touch.save(tmp_path / "touch_map.npz")
    with np.load(tmp_path / "touch_map.npz") as data:
        older = {key: data[key] for key in data.files if key != "lag_s"}
    np.savez(tmp_path / "older.npz", **older)
    record = load_touch_map(tmp_path / "older.npz")
    assert record.lag_s.shape == touch.depth_m.shape and not record.lag_s.any()


def log_of_the_felt_points(uv: np.ndarray, pad_offset_m: float = 0.0) -> TrialLog:
    """A log whose sweep rows sit at the felt points, with the plane under the pad there
    (``pad_offset_m`` deeper than the plane felt)."""
    n = len(uv)
    depth = plane_depth_m(uv[:, 0], uv[:, 1])
    columns = {
        "t_s": np.arange(n) * 0.001, "phase": np.full(n, float(PHASES.index("sweep"))),
        "sensor_fz_n": np.full(n, 20.0), "px_m": depth, "py_m": uv[:, 0], "pz_m": uv[:, 1],
        "true_pad_depth_m": depth + pad_offset_m,
        **{f"true_pad_n{a}": np.full(n, c) for a, c in zip("xyz", plane_normal_0(), strict=True)},
    }  # fmt: skip
    return TrialLog(columns, {"ground_truth": True, "contact_threshold_n": 2.0})


def truth_of(
    touch: TouchMap, offset_m: float = 0.0, normal_0: np.ndarray | None = None
) -> TouchTruth:
    """``touch_truth.npz`` of the tilted plane at the map's felt points, ``offset_m`` deeper,
    its normal ``normal_0`` if given."""
    u, v = touch.felt_point_m[..., 0], touch.felt_point_m[..., 1]
    normal = plane_normal_0() if normal_0 is None else normal_0
    return TouchTruth(plane_depth_m(u, v) + offset_m, np.broadcast_to(normal, (*u.shape, 3)))


@pytest.mark.parametrize("error_m", [0.0, 0.001])
def test_the_map_is_judged_by_its_surface_against_the_truth_at_the_felt_point(
    error_m: float,
) -> None:
    touch, uv = felt_plane(error_m)
    block = touch_map_block(log_of_the_felt_points(uv), load_touch_map_of(touch), truth_of(touch))
    assert block is not None
    assert block["rms_error_m"] == pytest.approx(error_m, abs=1e-12)
    assert block["max_error_m"] == pytest.approx(error_m, abs=1e-12)
    assert block["normal_rms_error_deg"] == pytest.approx(0.0, abs=1e-5)
    assert block["covered_fraction"] == 1.0


def test_the_surface_and_the_plane_under_the_pad_are_judged_apart() -> None:
    """The truth at the felt point 2 mm deeper and its normal 2 deg off, the plane under the pad
    1 mm deeper with the felt normal: each figure shows its own."""
    touch, uv = felt_plane()
    tilted = np.array([math.cos(math.radians(2.0)), math.sin(math.radians(2.0)), 0.0])
    angle_deg = math.degrees(math.acos(float(tilted @ plane_normal_0())))
    log = log_of_the_felt_points(uv, pad_offset_m=0.001)
    block = touch_map_block(log, load_touch_map_of(touch), truth_of(touch, 0.002, tilted))
    assert block is not None
    assert block["rms_error_m"] == pytest.approx(0.002, rel=1e-9)
    assert block["max_error_m"] == pytest.approx(0.002, rel=1e-9)
    assert block["normal_rms_error_deg"] == pytest.approx(angle_deg, rel=1e-6)
    assert block["pad_rms_error_m"] == pytest.approx(0.001, rel=1e-9)
    assert block["pad_max_error_m"] == pytest.approx(0.001, rel=1e-9)
    assert block["pad_normal_rms_error_deg"] == pytest.approx(0.0, abs=1e-5)


def test_a_cell_on_relief_the_pad_cannot_follow_is_judged_apart_from_the_max() -> None:
    """One cell 5 mm off over relief above the bound: out of the max, counted apart, in the RMS."""
    touch, uv = felt_plane()
    truth = truth_of(touch)
    relief_m = np.where(touch.count > 0, 0.0, np.nan)
    relief_m[0, 0] = 2.0 * FOLLOWED_RELIEF_M
    depth_m = truth.depth_m.copy()
    depth_m[0, 0] -= 0.005  # the truth 5 mm nearer: the map 5 mm too deep there
    record = load_touch_map_of(touch)
    block = touch_map_block(log_of_the_felt_points(uv), record, TouchTruth(
        depth_m, truth.normal_0, relief_m))  # fmt: skip
    assert block is not None
    felt = int(np.sum(touch.count > 0))
    assert block["max_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert block["relief_cells"] == 1
    assert block["relief_max_error_m"] == pytest.approx(0.005, rel=1e-9)
    assert block["rms_error_m"] == pytest.approx(0.005 / math.sqrt(felt), rel=1e-9)


def test_a_truth_without_reliefs_judges_every_cells_max() -> None:
    touch, uv = felt_plane(0.001)
    block = touch_map_block(log_of_the_felt_points(uv), load_touch_map_of(touch), truth_of(touch))
    assert block is not None and block["relief_cells"] == 0
    assert block["max_error_m"] == pytest.approx(0.001, rel=1e-9)


def test_the_relief_under_the_pad_is_nil_on_a_quadratic_surface() -> None:
    """A plane, and a cylinder of 3.5 m radius (a quadratic to within microns)."""
    uv_m = np.array([[0.0, 1.0], [0.3, 1.2]])
    plane = build_surface(SurfaceConfig(kind="plane"), vertical_plane())
    cylinder_cfg = SurfaceConfig(kind="cylinder", cylinder_radius_m=3.5)
    cylinder = build_surface(cylinder_cfg, vertical_plane())
    assert surface_relief_m(plane, uv_m, 0.05).max() < 1e-9
    assert surface_relief_m(cylinder, uv_m, 0.05).max() < 1e-5


def test_the_relief_under_the_pad_at_a_12_mm_step_is_far_above_the_bound() -> None:
    """The pad over the step's edge; a pad's width beyond it, nil again."""
    cfg = SurfaceConfig(kind="plane", step_m=0.012, step_u_m=0.62)
    surface = build_surface(cfg, vertical_plane())
    over, beyond = surface_relief_m(surface, np.array([[0.62, 1.1], [0.78, 1.1]]), 0.05)
    assert over > 2.0e-3
    assert beyond < 1e-9


def test_a_run_without_the_truth_file_has_no_surface_figures() -> None:
    touch, uv = felt_plane(0.001)
    block = touch_map_block(log_of_the_felt_points(uv), load_touch_map_of(touch), None)
    assert block is not None and block["rms_error_m"] is None and block["max_error_m"] is None
    assert block["pad_rms_error_m"] == pytest.approx(0.001, rel=1e-9)


def test_an_older_log_without_the_pads_depth_keeps_its_surface_figures() -> None:
    touch, uv = felt_plane(0.001)
    log = log_of_the_felt_points(uv)
    older = TrialLog({k: v for k, v in log.columns.items() if k != "true_pad_depth_m"}, log.meta)
    block = touch_map_block(older, load_touch_map_of(touch), truth_of(touch))
    assert block is not None and block["pad_rms_error_m"] is None
    assert block["rms_error_m"] == pytest.approx(0.001, rel=1e-9)


def test_a_map_never_felt_has_no_error_figures() -> None:
    _, uv = felt_plane()
    log = log_of_the_felt_points(uv)
    stopped = TrialLog({**log.columns, "sensor_fz_n": np.zeros(len(uv))}, log.meta)  # no contact
    empty = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    for run in (log, stopped):
        block = touch_map_block(run, load_touch_map_of(empty), truth_of(empty))
        assert block is not None and block["cells_felt"] == 0
        assert block["rms_error_m"] is None and block["pad_normal_rms_error_deg"] is None


def load_touch_map_of(touch: TouchMap) -> TouchMapRecord:
    return TouchMapRecord(
        touch.depth_m, touch.normal_0, touch.count, touch.u0_m, touch.v0_m, touch.cell_m,
        touch.plane.origin_m, touch.plane.R_0P, touch.lag_s, touch.surface_depth_m,
        touch.felt_point_m[..., :2],
    )  # fmt: skip


def test_a_real_robots_log_leaves_the_map_unjudged() -> None:
    touch, uv = felt_plane()
    log = log_of_the_felt_points(uv)
    real = TrialLog(log.columns, {**log.meta, "ground_truth": False})
    assert touch_map_block(real, load_touch_map_of(touch), truth_of(touch)) is None


def test_the_exported_depth_map_is_a_heightmap_surface_of_the_felt_plane(tmp_path: Path) -> None:
    """The map of a tilted plane, a row of its cells unfelt, exported and loaded back as the
    true surface of a trial (``touch_surface.yaml``): the plane's depth at every cell centre."""
    import trimesh
    import yaml

    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    u = 0.005 + 0.01 * np.arange(10)
    v = 1.005 + 0.01 * np.arange(5)
    for row, v_m in enumerate(v):
        if row == 2:
            continue  # a row never felt: filled between its neighbours
        for u_m in u:
            touch.add(np.array([plane_depth_m(u_m, v_m), u_m, v_m]), plane_normal_0(), 0.0)
    touch.save_exports(tmp_path)
    keys = yaml.safe_load((tmp_path / "touch_surface.yaml").read_text())["surface"]
    keys["file"] = tmp_path / keys["file"]
    surface = build_surface(SurfaceConfig(**keys), vertical_plane())
    uu, vv = np.meshgrid(u, v)
    assert np.allclose(surface.depth(uu, vv), plane_depth_m(uu, vv), atol=1e-12)
    mesh = trimesh.load(tmp_path / "touch_map.ply", force="mesh")
    assert len(mesh.vertices) == 50 and np.allclose(mesh.vertices[:, 0], plane_depth_m(
        mesh.vertices[:, 1], mesh.vertices[:, 2]), atol=1e-12)  # fmt: skip


def test_a_map_felt_along_a_single_pass_fills_by_the_nearest_cell() -> None:
    """Felt cells on one line leave no triangles to interpolate in: the rest take the nearest."""
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    for u_m in 0.005 + 0.01 * np.arange(10):
        touch.add(np.array([plane_depth_m(u_m, 1.025), u_m, 1.025]), plane_normal_0(), 0.0)
    filled = touch.filled_depth_m()
    assert np.isfinite(filled).all()
    assert np.allclose(filled, filled[2][None, :])  # every row takes the felt row's depths


def test_a_cell_holds_the_mean_of_the_points_felt_in_it() -> None:
    touch, uv = felt_plane()
    rows = np.floor((uv[:, 1] - 1.0) / 0.01).astype(int)
    cols = np.floor(uv[:, 0] / 0.01).astype(int)
    inside = (rows == 2) & (cols == 7)
    np.testing.assert_allclose(touch.felt_point_m[2, 7, :2], uv[inside].mean(axis=0), atol=1e-15)


def test_the_saved_map_reads_back_its_surface_and_felt_points(tmp_path: Path) -> None:
    touch, _ = felt_plane()
    record = load_touch_map(touch.save(tmp_path / "touch_map.npz"))
    np.testing.assert_array_equal(record.surface_depth_m, touch.surface_depth_m)
    np.testing.assert_array_equal(record.felt_uv_m, touch.felt_point_m[..., :2])


def test_an_older_map_reads_back_its_felt_depths_at_the_cells_centres(tmp_path: Path) -> None:
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    touch.add(np.array([0.03, 0.052, 1.027]), plane_normal_0(), 0.0)
    touch.save(tmp_path / "touch_map.npz")
    with np.load(tmp_path / "touch_map.npz") as data:
        older = {k: data[k] for k in data.files if k not in ("surface_depth_m", "felt_uv_m")}
    np.savez(tmp_path / "older.npz", **older)
    record = load_touch_map(tmp_path / "older.npz")
    np.testing.assert_array_equal(record.surface_depth_m, record.depth_m)
    np.testing.assert_allclose(record.felt_uv_m[2, 5], [0.055, 1.025], atol=1e-15)
    assert np.isnan(record.felt_uv_m[0, 0]).all()


SPHERE_R_M = 0.2  # k1 + k2 = 10 /m, as on the cab's headlight dome's cap
SPHERE_CENTRE_P = np.array([0.05, 1.025, 0.02 + SPHERE_R_M])  # u, v, depth of its centre


def sphere_depth_m(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    rho2 = (u - SPHERE_CENTRE_P[0]) ** 2 + (v - SPHERE_CENTRE_P[1]) ** 2
    return SPHERE_CENTRE_P[2] - np.sqrt(SPHERE_R_M**2 - rho2)


def felt_sphere() -> tuple[TouchMap, float]:
    """A flat pad of the default tool's cells lying on the sphere along three passes: the
    felt point is the pad face's centre at its cells' mean squash, beyond the tangent plane
    by the mean of ``R - sqrt(R^2 - r^2)`` over the cells; the felt normal the sphere's. Also
    the sphere's quartic term, which a curvature leaves: mean r^4 / (8 R^3)."""
    tool = ToolConfig()
    offsets = (np.arange(tool.pad_cells) - (tool.pad_cells - 1) / 2) * (
        tool.pad_width_m / tool.pad_cells
    )
    r2 = (offsets[:, None] ** 2 + offsets[None, :] ** 2).ravel()
    beyond_m = float(np.mean(SPHERE_R_M - np.sqrt(SPHERE_R_M**2 - r2)))
    touch = TouchMap(
        vertical_plane(), REGION, cell_m=0.01,
        pad_spread_m2=ToolModel.from_config(tool).pad_spread_m2,
    )  # fmt: skip
    R_0P = vertical_plane().R_0P
    for v in (1.0035, 1.0235, 1.0435):  # three passes, 2 cm (two cells) apart
        for u in np.arange(0.0001, 0.1, 0.0005):
            on_sphere_P = np.array([u, v, float(sphere_depth_m(np.array(u), np.array(v)))])
            normal_P = (SPHERE_CENTRE_P - on_sphere_P) / SPHERE_R_M
            touch.add(R_0P @ (on_sphere_P + beyond_m * normal_P), R_0P @ normal_P, 0.0)
    return touch, float(np.mean(r2**2)) / (8 * SPHERE_R_M**3)


def test_the_pads_averaging_of_a_sphere_is_taken_off_the_surface_at_the_felt_point() -> None:
    touch, quartic_m = felt_sphere()
    felt = touch.count > 0
    u, v = touch.felt_point_m[..., 0], touch.felt_point_m[..., 1]
    truth_m = sphere_depth_m(u, v)
    assert np.abs(touch.depth_m - truth_m)[felt].min() > 3.5e-3  # felt 4 mm too deep
    assert np.abs(touch.surface_depth_m - truth_m)[felt].max() < 1.2 * quartic_m + 1e-6


def test_the_exported_surface_carries_each_felt_depth_to_its_cells_centre(
    tmp_path: Path,
) -> None:
    """A tilted plane felt 3 mm above each cell's centre line exports its depth at the centres."""
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    u = 0.005 + 0.01 * np.arange(10)
    v = 1.005 + 0.01 * np.arange(5)
    for v_m in v[[0, 2, 4]]:
        for u_m in u:
            felt_v_m = v_m + 0.003
            touch.add(np.array([plane_depth_m(u_m, felt_v_m), u_m, felt_v_m]), plane_normal_0(), 0)
    uu, vv = np.meshgrid(u, v)
    np.testing.assert_allclose(touch.filled_depth_m(), plane_depth_m(uu, vv), atol=1e-12)


def test_the_pads_spread_is_the_mean_square_offset_of_its_cells() -> None:
    tool = ToolConfig(pad_width_m=0.12, pad_cells=4)
    centres_xy_m = PadLayout.from_config(tool).centres_xy_m  # the simulated pad's cells
    spread_m2 = ToolModel.from_config(tool).pad_spread_m2
    assert spread_m2 == pytest.approx(np.mean(centres_xy_m[:, 0] ** 2), rel=1e-12)
    assert spread_m2 == pytest.approx(np.mean(centres_xy_m[:, 1] ** 2), rel=1e-12)


@pytest.mark.parametrize("map_plane", ["the surface's", "tilted"])
def test_the_truth_is_the_surface_where_the_map_planes_normal_meets_it(
    map_plane: str, tmp_path: Path
) -> None:
    """On a cylinder: the true point lies on the surface and on the line along the map plane's
    normal through the felt point, and the truth's normal is the surface's there."""
    surface = build_surface(SurfaceConfig(kind="cylinder", center_u_m=0.05), vertical_plane())
    plane = vertical_plane() if map_plane == "the surface's" else tilted_map_plane()
    touch = TouchMap(plane, REGION, cell_m=0.01)
    for u_m in 0.005 + 0.01 * np.arange(10):
        touch.add(plane.to_world(u_m, 1.025, 0.01), plane.R_0P[:, 2], 0.0)
    save_touch_truth(tmp_path / "truth.npz", surface, touch, 0.05)
    truth = load_touch_truth(tmp_path / "truth.npz")
    felt = touch.count > 0
    assert np.isnan(truth.depth_m[~felt]).all() and felt.sum() == 10
    uv = touch.felt_point_m[felt][:, :2]
    points_0 = plane.origin_m + np.column_stack([uv, truth.depth_m[felt]]) @ plane.R_0P.T
    on_surface_P = surface.plane.to_plane(points_0)
    np.testing.assert_allclose(
        on_surface_P[:, 2], surface.depth(on_surface_P[:, 0], on_surface_P[:, 1]), atol=1e-9
    )
    np.testing.assert_allclose(
        truth.normal_0[felt], surface.normal_0(on_surface_P[:, 0], on_surface_P[:, 1]), atol=1e-9
    )


def tilted_map_plane() -> ReferencePlane:
    """The vertical plane turned 5 deg about v (world z) and moved 1 cm along n."""
    angle = math.radians(5.0)
    R_turn = np.array(
        [[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]]
    )
    return ReferencePlane(np.array([0.01, 0.0, 0.0]), R_turn @ vertical_plane().R_0P)


def test_a_cell_felt_in_a_told_gap_is_judged_apart_from_the_rms_and_the_max() -> None:
    """The truth 20 mm deeper in the cells felt within 4 mm of u = 0.045 m (a gap's floor the pad
    bridged): those cells leave the RMS and the max, and their own RMS is reported apart."""
    touch, uv = felt_plane()
    truth = truth_of(touch)
    u_felt_m = touch.felt_point_m[..., 0]
    in_gap = (touch.count > 0) & (np.abs(u_felt_m - 0.045) < 0.004)
    assert 0 < in_gap.sum() < (touch.count > 0).sum()
    depth_m = np.where(in_gap, truth.depth_m + 0.02, truth.depth_m)
    log = log_of_the_felt_points(uv)
    gap = {"panel_gap_u_m": [0.045], "panel_gap_v_m": [], "panel_gap_width_m": 0.008}
    told = TrialLog(log.columns, {**log.meta, "excluded": gap})
    record = load_touch_map_of(touch)
    blind = touch_map_block(log, record, TouchTruth(depth_m, truth.normal_0))
    block = touch_map_block(told, record, TouchTruth(depth_m, truth.normal_0))
    assert blind is not None and blind["rms_error_m"] > 0.001
    assert block is not None
    assert block["rms_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert block["max_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert block["excluded_cells"] == int(in_gap.sum())
    assert block["excluded_rms_error_m"] == pytest.approx(0.02, rel=1e-9)
    assert block["cells_felt"] == blind["cells_felt"]
