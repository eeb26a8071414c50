"""The start pose and the reach along a patch's raster (arm/placement.py), checked by forward
kinematics on the model, independently of the search."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cabclean.arm import placement
from cabclean.arm.placement import (
    MIN_JOINT_MARGIN_RAD,
    RASTER_STEP_M,
    ReachReport,
    ToolPose,
    contact_depths_m,
    reach_along_raster,
    solve_ik,
    start_seeds_rad,
)
from cabclean.cli.common import load_trial_config
from cabclean.config import TrialConfig, load_config
from cabclean.planning.job import plan_job
from cabclean.planning.raster import plan_for_task
from cabclean.planning.supervisor import facing_orientation
from cabclean.sim.scene import Cell, build_cell

REPO = Path(__file__).resolve().parents[1]
ARM7 = REPO / "configs" / "arm7_plane.yaml"


def task_pose(cell: Cell) -> ToolPose:
    return ToolPose(cell.tool.p_NS(cell.config.task.force_n), facing_orientation(cell.prior.plane))


def raster_depths_m(cell: Cell) -> tuple[float, ...]:
    approach_m = cell.prior.nearest_depth_m - cell.config.task.standoff_m
    return (approach_m, *contact_depths_m(cell.prior.nearest_depth_m))


def walk(cell: Cell) -> ReachReport:
    """The raster walked from the cell's start pose, as the set-up walks it."""
    raster = plan_for_task(cell.config.task, cell.config.tool.pad_width_m).vertices_uv_m
    return reach_along_raster(
        cell.model, cell.arm, task_pose(cell), cell.prior.plane, raster, raster_depths_m(cell),
        cell.start_q_rad,
    )  # fmt: skip


def point_S_and_tool_z(cell: Cell, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics on the model: S's world position and the tool axis at ``q_rad``."""
    data = mujoco.MjData(cell.model)
    data.qpos[cell.arm.qpos_adr] = q_rad
    mujoco.mj_kinematics(cell.model, data)
    site = cell.arm.flange_site
    R_0N = data.site_xmat[site].reshape(3, 3)
    return data.site_xpos[site] + R_0N @ task_pose(cell).p_NS_m, R_0N[:, 2]


def model_margins_rad(cell: Cell, q_rad: np.ndarray) -> np.ndarray:
    """Margins from the model's own joint ranges (inf where a joint is not limited)."""
    joints = cell.model.actuator_trnid[cell.arm.actuator_ids, 0]
    limited = cell.model.jnt_limited[joints].astype(bool)
    low = np.where(limited, cell.model.jnt_range[joints, 0], -np.inf)
    high = np.where(limited, cell.model.jnt_range[joints, 1], np.inf)
    return np.minimum(q_rad - low, high - q_rad)


def angle_rad(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


@pytest.fixture(scope="module")
def ur10e() -> Cell:
    return build_cell(*plan_job(load_config(None, ["task.scope=patch"])))


@pytest.fixture(scope="module")
def arm7() -> Cell:
    return build_cell(*plan_job(load_trial_config(ARM7, ["output.report=false"])))


def test_ik_puts_S_on_the_target_with_the_tool_along_the_normal(ur10e: Cell) -> None:
    region = ur10e.config.task.region
    pose = task_pose(ur10e)
    n = ur10e.prior.plane.normal
    for u in (region.u_min_m, region.u_max_m):
        for v in (region.v_min_m, region.v_max_m):
            target = ur10e.prior.plane.to_world(u, v, ur10e.prior.nearest_depth_m)
            result = solve_ik(ur10e.model, ur10e.arm, target, pose, ur10e.start_q_rad)
            assert result.converged
            p_S, z = point_S_and_tool_z(ur10e, result.q_rad)
            assert np.linalg.norm(p_S - target) < 1e-4
            assert angle_rad(z, n) < 1e-3


@pytest.mark.parametrize("arm", ["ur10e", "arm7"])
def test_a_solution_never_leaves_the_joint_ranges(arm: str, request: pytest.FixtureRequest) -> None:
    cell: Cell = request.getfixturevalue(arm)
    pose = task_pose(cell)
    seeds = start_seeds_rad(cell.model, cell.arm, cell.start_q_rad)
    for depth_m in (cell.prior.nearest_depth_m, 1.5):  # the second is far out of reach
        target = cell.prior.plane.to_world(0.6, 1.1, depth_m)
        for seed in seeds:
            result = solve_ik(cell.model, cell.arm, target, pose, seed, iterations=100)
            assert np.all(model_margins_rad(cell, result.q_rad) > 0)


@pytest.mark.parametrize("joint", [0, 1, 2, 6])
def test_near_a_limit_the_solver_keeps_a_margin(arm7: Cell, joint: int) -> None:
    # The seed solves the task with the joint exactly on its (narrowed) lower limit: a solver
    # that clips takes no step and sits there. Redundancy lets ours move it out of the band.
    q_rad = arm7.start_q_rad
    target, _ = point_S_and_tool_z(arm7, q_rad)
    range_rad = arm7.arm.joint_range_rad.copy()
    range_rad[joint, 0] = q_rad[joint]
    narrowed = dataclasses.replace(arm7.arm, joint_range_rad=range_rad)
    result = solve_ik(arm7.model, narrowed, target, task_pose(arm7), q_rad)
    assert result.converged
    assert result.q_rad[joint] - range_rad[joint, 0] >= 0.45
    assert np.linalg.norm(point_S_and_tool_z(arm7, result.q_rad)[0] - target) < 1e-4


def test_the_start_pose_reaches_the_default_raster_with_margin(ur10e: Cell) -> None:
    # Margins measured when set (rad): shoulder_pan 5.48, shoulder_lift 5.35, elbow 0.79,
    # wrist_1 1.34, wrist_2 4.56, wrist_3 4.71.
    report = walk(ur10e)
    assert report.failure is None
    raster = plan_for_task(ur10e.config.task, ur10e.config.tool.pad_width_m).vertices_uv_m
    depths = raster_depths_m(ur10e)
    uv_walked = report.uvd_m[:: len(depths), :2]
    assert np.all(np.linalg.norm(np.diff(uv_walked, axis=0), axis=1) <= RASTER_STEP_M + 1e-9)
    for vertex in raster:
        assert np.min(np.linalg.norm(uv_walked - vertex, axis=1)) < 1e-9
    n = ur10e.prior.plane.normal
    for uvd, q_rad in zip(report.uvd_m, report.q_rad, strict=True):
        p_S, z = point_S_and_tool_z(ur10e, q_rad)
        assert np.linalg.norm(p_S - ur10e.prior.plane.to_world(*uvd)) < 1e-4
        assert angle_rad(z, n) < 1e-3
        assert np.all(model_margins_rad(ur10e, q_rad) >= MIN_JOINT_MARGIN_RAD)
    first_depth = report.q_rad[:: len(depths)]
    assert np.max(np.abs(np.diff(first_depth, axis=0))) < 0.5  # one branch


def test_an_unlimited_hinge_has_no_margin_to_keep(tmp_path: Path) -> None:
    xml = (REPO / "src/cabclean/arm/robots/arm7.xml").read_text()
    arm = tmp_path / "arm7_free_wrist.xml"
    arm.write_text(xml.replace('range="-3.0543 3.0543"', ""))  # joint7
    config: TrialConfig = load_trial_config(ARM7, ["output.report=false", f"robot.mjcf={arm}"])
    cell = build_cell(*plan_job(config))
    assert walk(cell).margins_by_joint()["joint7"] == np.inf


# The IK's compiled step (``_limit_aware_step``) against its closed forms, on a random 6 x 7 J.
RNG_J = np.random.default_rng(7).normal(size=(6, 7))
RNG_ERROR = np.random.default_rng(8).normal(scale=1e-3, size=6)
WIDE_RANGE_RAD = np.tile([-3.0, 3.0], (7, 1))


def test_the_ik_step_away_from_every_limit_is_the_damped_least_squares_step() -> None:
    q_rad = np.zeros(7)  # 3 rad from each limit: outside every limit band, nothing held
    step = placement._limit_aware_step(RNG_J, RNG_ERROR, q_rad, WIDE_RANGE_RAD)
    damped = np.linalg.inv(RNG_J @ RNG_J.T + placement.DAMPING * np.eye(6))
    np.testing.assert_allclose(step, RNG_J.T @ damped @ RNG_ERROR, rtol=1e-9, atol=1e-15)


def test_no_ik_step_carries_a_joint_past_half_its_way_to_a_limit() -> None:
    """Random postures with joints near their limits and tasks far off: each joint's step stays
    within ``BOUNDARY_FRACTION`` of its way to either limit (less the inset), also where the
    plain step would pass it (most of these)."""
    rng = np.random.default_rng(9)
    passed_by_plain = 0
    for _ in range(200):
        J = rng.normal(size=(6, 7))
        error = rng.normal(scale=1.0, size=6)
        q_rad = rng.uniform(-2.99, 2.99, size=7)
        step = placement._limit_aware_step(J, error, q_rad, WIDE_RANGE_RAD)
        inside_rad = 3.0 - placement.LIMIT_INSET_RAD
        low = placement.BOUNDARY_FRACTION * np.minimum(-inside_rad - q_rad, 0.0)
        high = placement.BOUNDARY_FRACTION * np.maximum(inside_rad - q_rad, 0.0)
        assert np.all((step >= low - 1e-12) & (step <= high + 1e-12))
        plain = placement._weighted_step(J, np.ones(7), error)
        passed_by_plain += bool(np.any((plain < low) | (plain > high)))
    assert passed_by_plain > 100  # the bound acted


@pytest.mark.parametrize("held", [(), (0,), (2, 5)], ids=["none-held", "one-held", "two-held"])
def test_the_null_space_projector_is_numpys_svds(held: tuple[int, ...]) -> None:
    """The Jacobi eigenvectors of J^T J span what NumPy's SVD's right singular vectors do, also
    with held joints' columns zeroed (rank 6, then 6 and 5 of 7 joints)."""
    J = RNG_J.copy()
    J[:, list(held)] = 0.0
    _, singular, V_T = np.linalg.svd(J)
    rows = V_T[: int(np.sum(singular > placement.NULL_SPACE_RANK_TOL * singular[0]))]
    expected = np.eye(7) - rows.T @ rows
    projector = placement._null_space_projector(J)
    np.testing.assert_allclose(projector, expected, atol=1e-12)
    assert round(float(np.trace(projector))) == 7 - len(rows)  # the null space's dimension
