"""``control.posture_follows_walk``: a redundant arm's posture target along the placement walk."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cabclean.arm.mjcf import ArmIndex
from cabclean.arm.placement import ReachReport
from cabclean.cli.common import load_trial_config
from cabclean.config import ConfigError, ControlConfig, TrialConfig
from cabclean.control.hybrid import AxisGains, hybrid_law
from cabclean.control.opspace import offset_point
from cabclean.control.posture import WalkPosture
from cabclean.planning.job import plan_job
from cabclean.sim.arm import MujocoArm
from cabclean.sim.scene import Cell, build_cell, walk_posture
from cabclean.sim.trial import TrialLoop

ROOT = Path(__file__).resolve().parents[1]
ARM7_PLANE = ROOT / "configs/arm7_plane.yaml"
FOLLOW = ["control.posture_follows_walk=true"]
# Two passes of a raster, v = 0 then v = 0.1, joined by a step up; each sample's configuration
# is its index in every joint, so a target reads where on the walk it lies.
PASSES_UV_M = np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]])
INDEX_Q_RAD = np.repeat(np.arange(4.0)[:, None], 7, axis=1)


def test_the_target_at_a_sample_is_the_walks_configuration_there() -> None:
    rng = np.random.default_rng(0)
    q_rad = rng.uniform(-2.0, 2.0, (4, 7))
    walk = WalkPosture(PASSES_UV_M, q_rad)
    for uv_m, q in zip(PASSES_UV_M, q_rad, strict=True):
        np.testing.assert_allclose(walk.at(uv_m), q, atol=1e-12)


def test_between_two_samples_the_target_lies_as_far_between_their_configurations() -> None:
    walk = WalkPosture(PASSES_UV_M, INDEX_Q_RAD)
    np.testing.assert_allclose(walk.at(np.array([0.15, 0.0])), 0.75)  # 3/4 along the pass


def test_a_point_beside_the_raster_takes_the_target_of_the_nearest_pass() -> None:
    walk = WalkPosture(PASSES_UV_M, INDEX_Q_RAD)
    # 3 cm under the second pass, 7 cm over the first: halfway along the second (from its
    # start at sample 2), not along the first
    np.testing.assert_allclose(walk.at(np.array([0.1, 0.07])), 2.5)


def test_the_walks_contact_depth_samples_make_the_target() -> None:
    uvd_m = np.array([[0.0, 0.0, -0.1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.05],
                      [0.2, 0.0, -0.1], [0.2, 0.0, 0.0], [0.2, 0.0, 0.05]])  # fmt: skip
    q_rad = np.repeat(np.arange(6.0)[:, None], 7, axis=1)
    n = np.full(7, np.inf)
    reach = ReachReport(tuple("abcdefg"), uvd_m, q_rad, n, np.zeros((7, 3)), 1.0, None)
    walk = walk_posture(reach, 0.0)
    np.testing.assert_allclose(walk.uv_m, [[0.0, 0.0], [0.2, 0.0]])
    np.testing.assert_allclose(walk.q_rad[:, 0], [1.0, 4.0])


def test_a_changed_posture_target_leaves_the_task_acceleration_unchanged() -> None:
    """Eq. 7's null-space term: whatever the posture target, J M^-1 of the torques it changes
    is zero, so the force and motion loops see the same arm."""
    model = mujoco.MjModel.from_xml_path(str(ROOT / "src/cabclean/arm/robots/arm7.xml"))
    data = mujoco.MjData(model)
    index = ArmIndex.from_model(model, "flange")
    rng = np.random.default_rng(1)
    q = np.array([0.3, 0.6, -0.2, -1.4, 0.4, 0.9, 0.1])
    data.qpos[index.qpos_adr] = q
    data.qvel[index.dof_adr] = rng.uniform(-0.3, 0.3, 7)
    mujoco.mj_forward(model, data)
    dyn = MujocoArm(model, data, index).dynamics()
    qdot = data.qvel[index.dof_adr].copy()
    kin = offset_point(dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, qdot, np.array([0, 0, 0.1]))
    gains = AxisGains.hybrid(ControlConfig(), 1e-3)
    control = ControlConfig()

    def law(posture_q: np.ndarray) -> np.ndarray:
        return hybrid_law(
            kin.p_0, kin.R_0, kin.J_tool, kin.Jdot_qdot_tool, kin.twist_tool, dyn.M, dyn.bias_q,
            q, qdot, kin.p_0 + 0.01, np.zeros(3), np.zeros(3), kin.R_0, True,
            np.array([0.0, 0.0, 18.0, 0.1, -0.1, 0.0]), 20.0, np.zeros(2), *gains,
            np.zeros(6), False, control.position_kd, 1e-12, posture_q, control.posture_kp,
            control.posture_kd, np.full(7, 1e4), False,
        )[0]  # fmt: skip

    change_nm = law(q + rng.uniform(-0.5, 0.5, 7)) - law(q)
    assert np.linalg.norm(change_nm) > 1e-3  # the target does move the arm, in the null space
    task_accel = kin.J_tool @ np.linalg.solve(dyn.M, change_nm)
    np.testing.assert_allclose(task_accel, 0.0, atol=1e-8 * np.linalg.norm(change_nm))


@pytest.fixture(scope="module")
def arm7_following() -> tuple[TrialConfig, Cell]:
    config, job = plan_job(load_trial_config(ARM7_PLANE, FOLLOW))
    return config, build_cell(config, job)


def test_a_redundant_arms_cell_targets_the_walks_configuration_at_the_raster_start(
    arm7_following: tuple[TrialConfig, Cell],
) -> None:
    config, cell = arm7_following
    assert cell.walk_posture is not None
    prior = cell.job.patches[0].prior
    start_uv_m = cell.job.patches[0].raster.vertices_uv_m[0]
    # independent: that configuration's forward kinematics put S at the raster's start, at the
    # depth where the prior expects the surface
    data = mujoco.MjData(cell.model)
    data.qpos[cell.arm.qpos_adr] = cell.walk_posture.at(start_uv_m)
    mujoco.mj_kinematics(cell.model, data)
    site = cell.arm.flange_site
    p_0S = data.site_xpos[site] + data.site_xmat[site].reshape(3, 3) @ cell.tool.p_NS(
        config.task.force_n
    )
    expected_0 = prior.plane.to_world(*start_uv_m, prior.nearest_depth_m)
    np.testing.assert_allclose(p_0S, expected_0, atol=1e-4)


def test_each_control_step_targets_the_walk_where_the_step_found_s(
    arm7_following: tuple[TrialConfig, Cell],
) -> None:
    config, cell = arm7_following
    assert cell.walk_posture is not None
    loop = TrialLoop(config, cell)
    plane = cell.job.patches[0].prior.plane
    at = [loop._col[name] for name in ("px_m", "py_m", "pz_m")]
    for _ in range(5):
        row = loop.step(interrupt=False)
        uv_m = plane.to_plane(np.array([row[k] for k in at]))[:2]  # S as the step logged it
        target_q = loop.stack.controller.posture_q_rad
        np.testing.assert_allclose(target_q, cell.walk_posture.at(uv_m), atol=1e-12)
    assert np.max(np.abs(target_q - cell.start_q_rad)) > 0.1  # not the start posture


def test_a_six_joint_arm_has_no_walk_target_with_the_key_on() -> None:
    config, job = plan_job(load_trial_config(ROOT / "configs/patch.yaml", FOLLOW))
    assert build_cell(config, job).walk_posture is None


def test_the_key_on_a_whole_front_names_itself() -> None:
    with pytest.raises(ConfigError, match=r"control\.posture_follows_walk"):
        load_trial_config(ROOT / "configs/patch.yaml", [*FOLLOW, "task.scope=front"])
