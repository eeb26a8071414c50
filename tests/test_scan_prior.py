"""A scan or a mesh as the prior (issue 30, items 1 and 5).

The scans here are the true surface (``sim.surfaces``) sampled on a grid, with noise along the
cab's normal and holes cut out, as a depot's depth camera or LiDAR would give them. What the
planner makes of them is judged against that truth: the fitted shape, the outline, the patch
planes and the clearance of every free move.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cabclean.config import ConfigError, TrialConfig, load_config
from cabclean.metrics.scan import load_scan_truth, scan_error_m
from cabclean.planning.job import front_plan, plan_job
from cabclean.planning.stations import (
    TRANSFER_CLEARANCE_M,
    PatchLimits,
    Rail,
    StationPlan,
    at_depth,
    nearest_depth_m,
    plan_stations,
)
from cabclean.planning.touch_map import grid_faces
from cabclean.prior import FrontPrior, assumed_surface, front_prior, vertical_plane
from cabclean.prior_scan import ScanPrior, front_shape, scan_prior
from cabclean.runner import save_scan_truth
from cabclean.sim.scene import build_spec
from cabclean.sim.surfaces import Surface, SurfaceError, build_surface

DEEPER_CAB = [  # issue 30's benchmark: the cab deeper at the top than the default prior
    "surface.cab_front.plan_radius_m=3.0",
    "surface.cab_front.slope_deg=15",
    "surface.cab_front.slope_start_m=1.3",
]
NEARER_RAIL = [  # and the rail 15 cm nearer that reaches it
    "robot.rail.start_m=[-0.65,-1.5,1.02]",
    "robot.rail.end_m=[-0.65,1.5,1.02]",
    "robot.base_pos_m=[-0.65,0.62,1.02]",
]
SCAN_STEP_M = 0.01
PAD_HALF_M = 0.05


def true_surface(overrides: list[str]) -> Surface:
    return build_surface(load_config(None, overrides).surface, vertical_plane())


def scan_points_0(
    surface: Surface, noise_m: float = 0.0, hole_fraction: float = 0.0, seed: int = 0
) -> np.ndarray:
    """The true surface on a grid of ``SCAN_STEP_M``, with Gaussian range noise along the cab's
    normal and round holes (5 to 15 cm across) until ``hole_fraction`` of the points is gone."""
    rng = np.random.default_rng(seed)
    extent = surface.extent
    u, v = np.meshgrid(
        np.arange(extent.u_min_m, extent.u_max_m + 1e-9, SCAN_STEP_M),
        np.arange(extent.v_min_m, extent.v_max_m + 1e-9, SCAN_STEP_M),
    )
    u, v = u.ravel(), v.ravel()
    kept = np.ones(len(u), dtype=bool)
    while 1.0 - kept.mean() < hole_fraction:
        centre_u, centre_v = rng.uniform(extent.u_min_m, extent.u_max_m), rng.uniform(0.5, 2.0)
        radius_m = rng.uniform(0.025, 0.075)
        kept &= (u - centre_u) ** 2 + (v - centre_v) ** 2 > radius_m**2
    points_0 = surface.point_0(u[kept], v[kept])
    points_0 += rng.normal(0.0, noise_m, len(points_0))[:, None] * surface.plane.normal
    return points_0


def write_scan(path: Path, points_0: np.ndarray) -> Path:
    np.save(path, points_0)
    return path


def scan_config(scan: Path, overrides: list[str] = ()) -> TrialConfig:  # type: ignore[assignment]
    return load_config(None, [*DEEPER_CAB, *NEARER_RAIL, *overrides, f"prior.scan={scan}"])


@pytest.fixture(scope="module")
def deeper_cab() -> Surface:
    return true_surface(DEEPER_CAB)


@pytest.fixture(scope="module")
def clean_scan(tmp_path_factory: pytest.TempPathFactory, deeper_cab: Surface) -> Path:
    return write_scan(tmp_path_factory.mktemp("scan") / "clean.npy", scan_points_0(deeper_cab))


@pytest.fixture(scope="module")
def rough_scan(tmp_path_factory: pytest.TempPathFactory, deeper_cab: Surface) -> Path:
    """Issue 30's rough scan: 5 mm of noise and 25 % holes."""
    points_0 = scan_points_0(deeper_cab, noise_m=0.005, hole_fraction=0.25, seed=3)
    return write_scan(tmp_path_factory.mktemp("scan") / "rough.npy", points_0)


def _shape(scan: Path, overrides: list[str] = ()) -> ScanPrior:  # type: ignore[assignment]
    return scan_prior(scan_config(scan, overrides))


def _depth_error_m(shape: ScanPrior, surface: Surface, target_step_m: float = 0.01) -> np.ndarray:
    """The shape's depth less the truth's over the default target area."""
    u, v = np.meshgrid(np.arange(-1.3, 1.3, target_step_m), np.arange(0.5, 1.99, target_step_m))
    return np.asarray(shape.point(u, v).depth_m - surface.depth(u, v))


# --- reading ---------------------------------------------------------------------------------
def test_a_missing_scan_is_an_error_naming_prior_scan(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^prior\.scan: no such file"):
        plan_job(scan_config(tmp_path / "absent.npy"))


def test_an_array_that_is_no_point_cloud_is_an_error_naming_prior_scan(tmp_path: Path) -> None:
    scan = write_scan(tmp_path / "flat.npy", np.zeros((500, 2)))
    with pytest.raises(ConfigError, match=r"^prior\.scan: 'flat\.npy' holds an array of shape"):
        plan_job(scan_config(scan))


def test_an_unreadable_scan_is_an_error_naming_prior_scan(tmp_path: Path) -> None:
    scan = tmp_path / "broken.ply"
    scan.write_bytes(b"ply\nformat nonsense\n\x00\x01")
    with pytest.raises(ConfigError, match=r"^prior\.scan: cannot read"):
        plan_job(scan_config(scan))


@pytest.mark.parametrize("suffix", [".ply", ".xyz"])
def test_a_point_cloud_as_ply_or_xyz_gives_the_npy_shape(
    tmp_path: Path, clean_scan: Path, suffix: str
) -> None:
    points_0 = np.load(clean_scan)
    other = tmp_path / f"cloud{suffix}"
    if suffix == ".ply":
        trimesh.PointCloud(points_0).export(other)
    else:
        np.savetxt(other, points_0, fmt="%.6f")
    u, v = np.meshgrid(np.linspace(-1.2, 1.2, 9), np.linspace(0.6, 1.9, 7))
    expected = _shape(clean_scan).point(u, v).depth_m  # a point rounded over a cell's edge
    assert _shape(other).point(u, v).depth_m == pytest.approx(expected, abs=1e-4)


def test_a_mesh_gives_the_shape_of_its_surface(tmp_path: Path, deeper_cab: Surface) -> None:
    u, v = np.meshgrid(np.linspace(-1.35, 1.35, 136), np.linspace(0.45, 3.7, 163))
    vertices = deeper_cab.point_0(u, v).reshape(-1, 3)
    faces = grid_faces(*u.shape)
    mesh = tmp_path / "front.stl"
    trimesh.Trimesh(vertices, faces).export(mesh)
    error_m = _depth_error_m(_shape(mesh), deeper_cab)
    assert np.sqrt(np.mean(error_m**2)) < 0.001


def test_the_scan_pose_puts_a_scan_in_its_own_frame_into_the_world(
    tmp_path: Path, clean_scan: Path
) -> None:
    # The scanner's frame: 2 m in front of the cab, turned 90 deg about z. A world point p is
    # R (p_scan) + t with R = Rz(90 deg), so p_scan = R^T (p - t).
    t_m = np.array([-2.0, 0.1, 0.0])
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    in_scanner = (np.load(clean_scan) - t_m) @ R
    scan = write_scan(tmp_path / "posed.npy", in_scanner)
    posed = _shape(scan, ["prior.scan_pose=[-2.0,0.1,0.0,0,0,90]"])
    u, v = np.meshgrid(np.linspace(-1.2, 1.2, 9), np.linspace(0.6, 1.9, 7))
    assert posed.point(u, v).depth_m == pytest.approx(
        _shape(clean_scan).point(u, v).depth_m, abs=1e-5
    )


# --- the shape, its uncertainty and its outline ---------------------------------------------
def test_the_shape_of_a_clean_scan_lies_within_a_millimetre_rms_of_the_truth(
    clean_scan: Path, deeper_cab: Surface
) -> None:
    error_m = _depth_error_m(_shape(clean_scan), deeper_cab)
    assert np.sqrt(np.mean(error_m**2)) < 0.001


def test_the_shape_of_a_rough_scan_lies_within_its_uncertainty_of_the_truth(
    rough_scan: Path, deeper_cab: Surface
) -> None:
    shape = _shape(rough_scan)
    in_front_m = -_depth_error_m(shape, deeper_cab)  # the truth nearer the robot than the shape
    assert in_front_m.max() < shape.clearance_m


def test_the_uncertainty_of_a_noisy_scan_grows_with_its_noise(
    clean_scan: Path, rough_scan: Path
) -> None:
    # The 99th percentile of Gaussian noise of 5 mm is 2.33 x 5 = 11.6 mm.
    assert _shape(clean_scan).clearance_m < 0.005
    assert 0.009 < _shape(rough_scan).clearance_m < 0.016


def test_a_given_uncertainty_sets_the_transfer_depth(clean_scan: Path) -> None:
    config = scan_config(clean_scan, ["prior.scan_uncertainty_m=0.03"])
    plan = front_plan(config)
    nearest_m = nearest_depth_m(front_shape(config), plan.target)
    assert plan.transfer_depth_m == pytest.approx(nearest_m - TRANSFER_CLEARANCE_M - 0.03)


def test_the_outline_of_a_narrower_front_is_the_scans(tmp_path: Path) -> None:
    narrow = true_surface([*DEEPER_CAB, "surface.cab_front.width_m=2.2"])
    scan = write_scan(tmp_path / "narrow.npy", scan_points_0(narrow))
    target = front_plan(scan_config(scan)).target  # prior.width_m stays 2.7 m
    assert (target.u_min_m, target.u_max_m) == pytest.approx((-1.05, 1.05), abs=0.005)


def test_the_silhouette_gives_the_width_at_each_height(tmp_path: Path, deeper_cab: Surface) -> None:
    points_0 = scan_points_0(deeper_cab)
    u, v = vertical_plane().to_plane(points_0)[:, :2].T
    cut = (v < 0.8) & (np.abs(u) > 1.0)  # the bottom corners rounded off
    scan = write_scan(tmp_path / "corners.npy", points_0[~cut])
    silhouette = _shape(scan).silhouette_uv_m(2.0)
    low = silhouette[silhouette[:, 1] < 0.75]
    high = silhouette[(silhouette[:, 1] > 0.9) & (silhouette[:, 1] < 1.9)]
    assert np.abs(low[:, 0]).max() == pytest.approx(1.0, abs=0.01)
    assert np.abs(high[:, 0]).min() == pytest.approx(1.35, abs=0.01)


def test_holes_at_the_ends_of_a_few_rows_leave_the_outline_as_it_was(
    tmp_path: Path, deeper_cab: Surface
) -> None:
    """Four rows' ends (10 cm) gone at each side, at different heights: the target is the
    clean scan's, where the ends' own extents would narrow it by 5 cm a side."""
    points_0 = scan_points_0(deeper_cab)
    u, v = vertical_plane().to_plane(points_0)[:, :2].T
    holes = ((u < -1.25) & (np.abs(v - 1.2) < 0.05)) | ((u > 1.25) & (np.abs(v - 1.6) < 0.05))
    clean = front_plan(scan_config(write_scan(tmp_path / "clean.npy", points_0))).target
    holed = front_plan(scan_config(write_scan(tmp_path / "holed.npy", points_0[~holes]))).target
    assert holed == clean


# --- the plan --------------------------------------------------------------------------------
def test_without_a_scan_the_front_is_the_closed_form_of_prior() -> None:
    assert isinstance(front_shape(TrialConfig()), FrontPrior)


def test_every_patch_plane_has_the_scanned_shape_behind_it_by_its_uncertainty(
    rough_scan: Path,
) -> None:
    shape = _shape(rough_scan)
    for patch in front_plan(scan_config(rough_scan)).patches:
        area = patch.area
        u, v = np.meshgrid(
            np.linspace(area.u_min_m, area.u_max_m, 15), np.linspace(area.v_min_m, area.v_max_m, 15)
        )
        behind_m = patch.plane.to_plane(shape.point(u, v).point_0)[..., 2]
        # 10 um: the planner places the plane on the map sampled 5 mm apart (PLANE_SAMPLE_M),
        # and a map curving 1/m dips ~3 um between its samples
        assert behind_m.min() >= shape.clearance_m - 1e-5


def _free_move_clearances_m(plan: StationPlan, surface: Surface, config: TrialConfig) -> dict:
    """The least clearance to the true surface, along the cab's normal, of the pad's centre and
    corners on every free move of ``plan``: each approach's start, the move from a lift-off to
    the next patch of its station, and the transfer (back, along the rail, across, in). A
    lift-off starts on the true surface under the raster's last vertex."""
    cab, task = vertical_plane(), config.task
    offsets = [np.zeros(3)] + [(i, j) for i in (-1, 1) for j in (-1, 1)]

    def clearance_m(a_0: np.ndarray, b_0: np.ndarray, R_0P: np.ndarray) -> float:
        points_0 = a_0 + np.linspace(0.0, 1.0, 51)[:, None] * (b_0 - a_0)
        least = np.inf
        for offset in offsets:
            corner = offset if isinstance(offset, np.ndarray) else PAD_HALF_M * (
                offset[0] * R_0P[:, 0] + offset[1] * R_0P[:, 1]
            )  # fmt: skip
            u, v, depth = cab.to_plane(points_0 + corner).T
            least = min(least, float((surface.depth(u, v) - depth).min()))
        return least

    found: dict[str, list[float]] = {
        "approach": [], "top row's approach": [], "within a station": [], "transfer": []
    }  # fmt: skip
    lift_off: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # end, base, R_0P
    for station in plan.stations:
        for index, patch in enumerate(station.patches):
            first = patch.raster.vertices_uv_m[0]
            start_0 = patch.plane.to_world(*first, patch.start_depth_m - task.standoff_m)
            approach = "top row's approach" if patch.row == 0 else "approach"
            found[approach].append(clearance_m(start_0, start_0, patch.plane.R_0P))
            if lift_off is not None:
                end_0, base_0, R_0P = lift_off
                if index > 0:
                    found["within a station"].append(clearance_m(end_0, start_0, R_0P))
                else:
                    park_0 = at_depth(cab, end_0, plan.transfer_depth_m)
                    moved_0 = park_0 + station.base_m - base_0
                    front_0 = at_depth(cab, start_0, plan.transfer_depth_m)
                    legs = [(end_0, park_0), (park_0, moved_0), (moved_0, front_0),
                            (front_0, start_0)]  # fmt: skip
                    found["transfer"].append(min(clearance_m(a, b, R_0P) for a, b in legs))
            last_u, last_v, _ = cab.to_plane(patch.plane.to_world(*patch.raster.vertices_uv_m[-1]))
            contact_0 = surface.point_0(last_u, last_v)
            end_0 = contact_0 - task.retract_m * patch.plane.normal
            lift_off = (end_0, station.base_m, patch.plane.R_0P)
    return {move: min(values) for move, values in found.items()}


def test_a_rough_scan_plans_free_moves_clear_of_the_true_surface(
    rough_scan: Path, deeper_cab: Surface
) -> None:
    config = scan_config(rough_scan)
    clearances = _free_move_clearances_m(front_plan(config), deeper_cab, config)
    assert min(clearances.values()) > 0.0, clearances


def test_a_rough_scan_starts_every_approach_a_standoff_in_front_of_the_truth(
    rough_scan: Path, deeper_cab: Surface
) -> None:
    # The top row's pads reach the target's top pressed onto a shape the scan's uncertainty
    # behind their planes; on the 15 deg lean the approach, rising along the falling normal,
    # then starts nearer for the pad's upper edge to stay under the wash line: by 13 mm here at
    # the pad's nearest corner, within half the standoff.
    config = scan_config(rough_scan)
    clearances = _free_move_clearances_m(front_plan(config), deeper_cab, config)
    assert clearances["approach"] > config.task.standoff_m - 0.01
    assert clearances["top row's approach"] > 0.5 * config.task.standoff_m


def test_a_prior_deeper_than_the_cab_brings_the_transfer_onto_it(deeper_cab: Surface) -> None:
    """The clearance check itself can fail: told the cab lies 10 cm deeper than it does, the
    planner sends the tool through it."""
    config = load_config(None, [*DEEPER_CAB, *NEARER_RAIL])
    deep = front_prior(config)
    shifted = Surface(deeper_cab.kind, deeper_cab.plane, deeper_cab.extent, _Shifted(deeper_cab))
    rail = Rail((-0.65, -1.5, 1.02), (-0.65, 1.5, 1.02))
    plan = plan_stations(deep, rail, config.task, config.tool.pad_width_m)
    assert min(_free_move_clearances_m(plan, shifted, config).values()) < 0.0


class _Shifted:
    """A surface 10 cm nearer the robot than ``surface``."""

    def __init__(self, surface: Surface) -> None:
        self.surface = surface

    def depth(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.surface.depth(u, v) - 0.10

    def gradient(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.surface.field.gradient(u, v)


def test_every_approach_on_a_steep_lean_starts_with_the_pad_under_the_wash_line() -> None:
    # A prior of the deeper cab's shape: leaning back 15 deg from 1.3 m, the approach start
    # task.standoff_m along the patch's normal lies 1.4 cm above the first pass.
    config = load_config(None, ["prior.plan_radius_m=3.0", "prior.slope_deg=15",
                                "prior.slope_start_m=1.3"])  # fmt: skip
    for patch in front_plan(config).patches:
        first = patch.raster.vertices_uv_m[0]
        start_0 = patch.plane.to_world(*first, patch.start_depth_m - config.task.standoff_m)
        upper_edge_m = start_0[2] + PAD_HALF_M * abs(patch.plane.R_0P[2, 1])  # tool x down e_v
        assert upper_edge_m <= config.surface.wash_line_m


def test_the_robot_is_told_the_scan(clean_scan: Path) -> None:
    assert assumed_surface(scan_config(clean_scan)) == (
        f"the shape and outline fitted to the scan {clean_scan.name} (prior.scan), its "
        "uncertainty from its scatter"
    )


# --- the simulator's checks against the truth (item 5) and the judge -------------------------
@pytest.mark.parametrize(
    ("override", "key"),
    [("prior.width_m=3.0", "prior.width_m"), ("prior.bottom_m=0.35", "prior.bottom_m")],
)
def test_an_outline_off_the_true_surface_is_an_error_naming_its_key(
    override: str, key: str
) -> None:
    config = load_config(None, [override])
    planned = plan_job(config)
    with pytest.raises(SurfaceError, match=rf"^{key}: the target area of the outline"):
        build_spec(planned.config, planned.job)


def test_the_scan_error_is_the_shapes_rms_and_largest_depth_error(
    tmp_path: Path, deeper_cab: Surface
) -> None:
    behind = scan_points_0(deeper_cab) + 0.002 * deeper_cab.plane.normal  # 2 mm too deep
    scan = write_scan(tmp_path / "behind.npy", behind)
    config = scan_config(scan)
    save_scan_truth(tmp_path / "scan_truth.npz", scan_prior(config), deeper_cab,
                    front_plan(config).target)  # fmt: skip
    error = scan_error_m(load_scan_truth(tmp_path / "scan_truth.npz"))
    assert error["rms"] == pytest.approx(0.002, abs=0.001)
    assert error["max"] >= error["rms"]


# --- out of reach ----------------------------------------------------------------------------
def test_a_patch_out_of_reach_names_a_rail_that_reaches_it() -> None:
    config = load_config(None, DEEPER_CAB)
    front, task, pad_m = front_prior(config), config.task, config.tool.pad_width_m
    limits = PatchLimits(reach_m=1.25)
    with pytest.raises(ConfigError, match=r"a rail (\d\.\d\d) m nearer the cab") as raised:
        plan_stations(front, Rail((-0.8, -1.5, 1.02), (-0.8, 1.5, 1.02)), task, pad_m, limits)
    found = re.search(r"a rail (\d\.\d\d) m nearer", str(raised.value))
    assert found is not None
    shift_m = float(found.group(1))
    nearer = Rail((-0.8 + shift_m, -1.5, 1.02), (-0.8 + shift_m, 1.5, 1.02))
    assert plan_stations(front, nearer, task, pad_m, limits).patches
