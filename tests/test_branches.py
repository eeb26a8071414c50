"""The IK branch per patch chosen by link clearance, and the reconfiguration moves between them."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from cabclean.arm.branches import (
    PATH_STEP_RAD,
    BranchPlan,
    joint_path,
    plan_branches,
    tool_point_0,
    transfer_point_0,
)
from cabclean.arm.clearance import plan_clearances
from cabclean.arm.placement import ToolPose, solve_ik
from cabclean.arm.reach import arm_on_base, reach_plan, reach_problem
from cabclean.config import ControlConfig, ToolConfig, load_config
from cabclean.control.hybrid import HybridController
from cabclean.control.tool import ToolModel
from cabclean.log import TrialLog
from cabclean.metrics.job import branch_switches
from cabclean.planning.job import front_plan, plan_job
from cabclean.planning.reconfigure import JOINT_MOVE_RATE_RAD_S, JointMove
from cabclean.planning.stations import StationPlan
from cabclean.planning.supervisor import facing_orientation
from cabclean.prior import CoarsePoint, ReferencePlane, front_prior, vertical_plane
from cabclean.robot import ArmDynamics, RobotState
from cabclean.stack import log_meta

WITHIN_M = 0.03
# The deeper cab of issue 30 as the prior knows it, one station wide, on the rail 15 cm nearer.
DEEP_NARROW = [
    "prior.plan_radius_m=3.0", "prior.slope_deg=15", "prior.slope_start_m=1.3",
    "prior.width_m=0.7", "robot.rail.start_m=[-0.65,-1.5,1.02]",
    "robot.rail.end_m=[-0.65,1.5,1.02]", "robot.base_pos_m=[-0.65,0.62,1.02]",
]  # fmt: skip


@pytest.fixture(scope="module")
def deep() -> tuple[StationPlan, BranchPlan]:
    config = load_config(None, DEEP_NARROW)
    plan = front_plan(config)
    return plan, plan_branches(config, plan, front_prior(config), WITHIN_M)


def test_no_one_start_pose_per_patch_keeps_the_deep_cabs_links_clear(deep) -> None:
    # The premise: each patch's own best start pose (by joint margins) runs a link into the
    # shape somewhere on this front.
    plan, _ = deep
    config = load_config(None, DEEP_NARROW)
    links = plan_clearances(config, plan, front_prior(config), reach_plan(config, plan))
    assert min(link.clearance_m for link in links) < WITHIN_M


def test_the_planner_picks_branches_that_keep_every_link_clear(deep) -> None:
    plan, branches = deep
    assert len(branches.links) == len(plan.patches)
    assert min(link.clearance_m for link in branches.links) >= WITHIN_M
    assert [reach_problem(reach) for reach in branches.reaches] == [None] * len(plan.patches)
    assert len(branches.switches) >= 1


def test_a_switch_ends_with_the_tool_in_front_of_its_patch_facing_it(deep) -> None:
    plan, branches = deep
    config = load_config(None, DEEP_NARROW)
    arm = arm_on_base(config, plan.stations[0].base_m)
    for switch in branches.switches:
        patch = plan.patches[switch.patch]
        expected_0 = transfer_point_0(config, plan, front_prior(config), patch)
        np.testing.assert_allclose(
            tool_point_0(arm, config, switch.to_q_rad), expected_0, atol=1e-4
        )
        data = mujoco.MjData(arm.model)
        data.qpos[arm.arm.qpos_adr] = switch.to_q_rad
        mujoco.mj_kinematics(arm.model, data)
        R_0N = data.site_xmat[arm.arm.flange_site].reshape(3, 3)
        np.testing.assert_allclose(R_0N, facing_orientation(patch.plane), atol=1e-3)


def test_a_switch_starts_where_the_last_patch_left_the_arm(deep) -> None:
    # Parked at the transfer depth on the branch the patch before was walked on: its path's
    # first posture is continuous with that walk's last.
    _, branches = deep
    for switch in branches.switches:
        last_q = branches.reaches[switch.patch - 1].placement.reach.q_rad[-1]
        assert np.max(np.abs(switch.path_q_rad[0] - last_q)) < 0.5


class _Wall:
    """A flat vehicle front ``depth_m`` along the reference plane's normal."""

    def __init__(self, depth_m: float) -> None:
        self.depth_m = depth_m

    @property
    def plane(self) -> ReferencePlane:
        return vertical_plane()

    def point(self, u_m: np.ndarray, v_m: np.ndarray) -> CoarsePoint:
        u_m, v_m = np.broadcast_arrays(np.asarray(u_m, float), np.asarray(v_m, float))
        depth_m = np.full(u_m.shape, self.depth_m)
        uvd = np.stack([u_m, v_m, depth_m], axis=-1)
        normal_0 = np.broadcast_to(self.plane.normal, uvd.shape)
        return CoarsePoint(depth_m, self.plane.origin_m + uvd @ self.plane.R_0P.T, normal_0)


def test_a_reconfiguration_path_keeps_its_clearance_from_a_wall_in_front() -> None:
    # Two branches (elbow one way and the other) with the pad at the same point 25 cm in front
    # of a wall; every leg of the planned path, sampled ten times finer than the planner checks
    # it, keeps each geom's corner points (its axis ends and centre, out by its radius; the
    # bounding sphere of any other) off the wall by the clearance less what the arm can move
    # between the planner's samples (PATH_STEP_RAD on a reach of 1.4 m, half of it).
    config = load_config(None, [])
    base_0 = np.array([-0.9, 0.0, 1.02])
    arm = arm_on_base(config, base_0)
    wall = _Wall(0.0)
    pose = ToolPose(arm.tool.p_NS(config.task.force_n), facing_orientation(wall.plane))
    target_0 = wall.plane.to_world(0.0, 1.3, -0.25)
    seeds = [
        np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0]),
        np.array([0.0, -2.4, -1.6, -0.7, -1.57, 0.0]),
    ]
    ends = [solve_ik(arm.model, arm.arm, target_0, pose, seed) for seed in seeds]
    assert all(end.converged for end in ends)
    assert np.sign(ends[0].q_rad[2]) != np.sign(ends[1].q_rad[2])  # the elbow flips
    found = joint_path(arm, wall, ends[0].q_rad, ends[1].q_rad, WITHIN_M)
    assert found is not None
    path_q, least_m = found
    assert least_m >= WITHIN_M
    np.testing.assert_allclose(path_q[[0, -1]], [ends[0].q_rad, ends[1].q_rad])
    data = mujoco.MjData(arm.model)
    nearest_m = np.inf
    for a, b in itertools.pairwise(path_q):
        count = int(np.ceil(np.max(np.abs(b - a)) / (PATH_STEP_RAD / 10))) + 1
        for s in np.linspace(0.0, 1.0, count):
            data.qpos[arm.arm.qpos_adr] = a + s * (b - a)
            mujoco.mj_kinematics(arm.model, data)
            nearest_m = min(nearest_m, _nearest_to_wall_m(arm.model, data))
    assert nearest_m >= WITHIN_M - 0.5 * PATH_STEP_RAD * 1.4


def _nearest_to_wall_m(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """The least distance from the wall at x = 0 to any geom's axis ends and centre less its
    radius (capsules, cylinders), or its centre less its bounding radius (any other)."""
    nearest_m = np.inf
    for g in range(model.ngeom):
        axis_0 = data.geom_xmat[g].reshape(3, 3)[:, 2]
        if model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            half_m, radius_m = model.geom_size[g, 1], model.geom_size[g, 0]
            points = data.geom_xpos[g] + np.outer([-half_m, 0.0, half_m], axis_0)
        else:
            points, radius_m = data.geom_xpos[g][None, :], model.geom_rbound[g]
        nearest_m = min(nearest_m, float(np.min(-points[:, 0])) - radius_m)
    return nearest_m


def test_the_joint_move_rests_at_each_posture_and_ends_at_the_last() -> None:
    path_q = np.array([[9.0, 9.0], [0.5, -1.0], [0.5, 1.0]])  # the first: the parked, planned
    start_q = np.array([0.0, 0.0])  # where the arm is
    move = JointMove(path_q, start_q, 2.0)
    q, qd, qdd, done = move.at(2.0)
    np.testing.assert_allclose(q, start_q)
    assert not done
    for end_s, posture in zip(move.ends_s, path_q[1:], strict=True):
        q, qd, _, _ = move.at(float(end_s))
        np.testing.assert_allclose(q, posture, atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
    q, qd, qdd, done = move.at(float(move.ends_s[-1]) + 1.0)
    assert done
    np.testing.assert_allclose([q, qd, qdd], [path_q[-1], [0, 0], [0, 0]], atol=1e-12)
    times = np.linspace(2.0, float(move.ends_s[-1]), 2001)
    peak = max(float(np.max(np.abs(move.at(float(t))[1]))) for t in times)
    assert peak <= JOINT_MOVE_RATE_RAD_S + 1e-9


def test_the_joint_law_is_eq_1_on_the_reference_with_no_error() -> None:
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    M = A @ A.T + 6 * np.eye(6)
    bias = rng.normal(size=6)
    q, qd, qdd = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
    dyn = ArmDynamics(M, bias, np.zeros(3), np.eye(3), np.zeros((6, 6)), np.zeros(6))
    state = RobotState(0.0, q, qd, np.zeros(6))
    controller = HybridController(
        ControlConfig(), ToolModel.from_config(ToolConfig()), np.full(6, 1e6), np.zeros(6), 0.001
    )
    out = controller.joint_torque(state, dyn, q, qd, qdd)
    np.testing.assert_allclose(out.tau_nm, M @ qdd + bias, rtol=1e-12)
    assert not out.saturated
    np.testing.assert_allclose(controller.posture_q_rad, q)  # a redundant arm's posture follows


def test_the_default_job_is_planned_on_one_branch_as_before() -> None:
    job = plan_job(load_config(None, [])).job
    assert job.start_q_rad is None
    assert all(patch.reconfigure_q_rad is None for patch in job.patches)


def test_the_logs_meta_and_the_metrics_count_the_switches_planned_and_made(deep) -> None:
    # The deep front's job with its switches: the meta lists each with its postures; a log
    # that reached only the patch before the last switch counts every switch but that one.
    _, branches = deep
    planned = plan_job(load_config(None, [*DEEP_NARROW, f"safety.link_clearance_m={WITHIN_M}"]))
    meta = log_meta(planned.config, planned.job, ("j",) * 6)
    listed = meta["branch_switches"]
    before = [entry["patch"] for entry in listed]
    assert before == [switch.patch for switch in branches.switches]
    last = branches.switches[-1].path_q_rad
    np.testing.assert_allclose(listed[-1]["path_q_rad"], last, atol=1e-6)
    reached = before[-1] - 1
    columns = {"patch_index": np.array([0.0, reached]), "phase": np.zeros(2), "t_s": np.zeros(2)}
    counted = branch_switches(TrialLog(columns, meta))
    assert counted == {"planned": len(before), "made": len(before) - 1, "before_patches": before}


def test_the_default_jobs_meta_lists_no_switches() -> None:
    planned = plan_job(load_config(None, []))
    assert "branch_switches" not in log_meta(planned.config, planned.job, ("j",) * 6)
