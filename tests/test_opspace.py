"""Joint- and operational-space dynamics (Eq. 1-4) against MuJoCo and finite differences.

The Jacobians served by ``MujocoArm.dynamics`` and moved to a point on the tool by
``offset_point`` (rows in tool axes) are checked against central differences of forward
kinematics; the task-space
terms of ``task_dynamics`` against the identities that define them.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cabclean.arm.mjcf import ArmIndex
from cabclean.config import ControlConfig
from cabclean.control.opspace import (
    least_norm_solution,
    offset_point,
    operational_bias,
    task_dynamics,
)
from cabclean.robot import ArmDynamics
from cabclean.sim.arm import MujocoArm

ROBOTS = Path(__file__).resolve().parents[1] / "src/cabclean/arm/robots"
ROBOT_NAMES = ("ur10e", "arm7")
SEEDS = range(4)
P_TOOL_N = np.array([0.02, -0.01, 0.17])  # a point on the tool, off its axis, flange coords
H = 1e-6  # finite-difference step (rad, s)
TINY_DAMPING = 1e-12
UR10E_HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])


class Arm:
    """A bare arm model with its own data, posed by hand."""

    def __init__(self, name: str) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(ROBOTS / f"{name}.xml"))
        self.data = mujoco.MjData(self.model)
        self.index = ArmIndex.from_model(self.model, "flange")
        self.robot = MujocoArm(self.model, self.data, self.index)
        self.n = len(self.index.dof_adr)

    def dynamics(self, q: np.ndarray, qdot: np.ndarray | None = None) -> ArmDynamics:
        self.data.qpos[self.index.qpos_adr] = q
        self.data.qvel[self.index.dof_adr] = 0.0 if qdot is None else qdot
        mujoco.mj_forward(self.model, self.data)
        return self.robot.dynamics()

    def flange_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.index.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        site = self.index.flange_site
        return self.data.site_xpos[site].copy(), self.data.site_xmat[site].reshape(3, 3).copy()

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration inside the joint ranges, well away from any singularity."""
        low = np.maximum(self.index.joint_range_rad[:, 0], -np.pi) + 0.1
        high = np.minimum(self.index.joint_range_rad[:, 1], np.pi) - 0.1
        while True:
            q = rng.uniform(low, high)
            if np.linalg.svd(self.dynamics(q).J_0N, compute_uv=False)[-1] > 0.05:
                return q


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def arm(request: pytest.FixtureRequest) -> Arm:
    return Arm(request.param)


@pytest.fixture(scope="module")
def ur10e() -> Arm:
    return Arm("ur10e")


@pytest.fixture(scope="module")
def arm7() -> Arm:
    return Arm("arm7")


def rotation_rate(R_plus: np.ndarray, R_minus: np.ndarray, step: float) -> np.ndarray:
    """World-frame angular velocity from two orientations ``step`` apart (rotation vector)."""
    return Rotation.from_matrix(R_plus @ R_minus.T).as_rotvec() / step


def tool_jacobian(arm: Arm, q: np.ndarray) -> np.ndarray:
    """The controller's Jacobian: that of ``P_TOOL_N``, rows in tool axes."""
    dyn = arm.dynamics(q)
    return offset_point(
        dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, np.zeros(arm.n), P_TOOL_N
    ).J_tool


def world_twist(arm: Arm, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """World-frame twist of ``P_TOOL_N`` from the tool-axes one ``offset_point`` gives."""
    dyn = arm.dynamics(q, qdot)
    kin = offset_point(dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, qdot, P_TOOL_N)
    return np.concatenate([kin.R_0 @ kin.twist_tool[:3], kin.R_0 @ kin.twist_tool[3:]])


# --- Jacobians --------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_flange_jacobian_matches_finite_differences(arm: Arm, seed: int) -> None:
    q = arm.random_configuration(np.random.default_rng(seed))
    J = arm.dynamics(q).J_0N
    J_fd = np.zeros_like(J)
    for i in range(arm.n):
        dq = np.zeros(arm.n)
        dq[i] = H
        p_plus, R_plus = arm.flange_pose(q + dq)
        p_minus, R_minus = arm.flange_pose(q - dq)
        J_fd[:3, i] = (p_plus - p_minus) / (2 * H)
        J_fd[3:, i] = rotation_rate(R_plus, R_minus, 2 * H)
    np.testing.assert_allclose(J, J_fd, atol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_offset_point_jacobian_matches_finite_differences(arm: Arm, seed: int) -> None:
    q = arm.random_configuration(np.random.default_rng(seed))
    dyn = arm.dynamics(q)
    kin = offset_point(dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, np.zeros(arm.n), P_TOOL_N)

    def point(q_: np.ndarray) -> np.ndarray:
        p, R = arm.flange_pose(q_)
        return p + R @ P_TOOL_N

    J_fd = np.zeros((3, arm.n))
    for i in range(arm.n):
        dq = np.zeros(arm.n)
        dq[i] = H
        J_fd[:, i] = (point(q + dq) - point(q - dq)) / (2 * H)
    R = dyn.R_0N
    np.testing.assert_allclose(kin.p_0, point(q), atol=1e-12)
    np.testing.assert_allclose(kin.J_tool[:3], R.T @ J_fd, atol=1e-6)
    np.testing.assert_allclose(kin.J_tool[3:], R.T @ dyn.J_0N[3:], atol=1e-12)  # one rigid body


@pytest.mark.parametrize("seed", SEEDS)
def test_offset_point_bias_acceleration_is_time_derivative_of_twist(arm: Arm, seed: int) -> None:
    """``Jdot qdot = d/dt (J qdot)`` along ``q(t) = q + qdot t`` (qdot held constant).

    The derivative is that of the world-frame twist, then seen in tool axes.
    """
    rng = np.random.default_rng(seed)
    q = arm.random_configuration(rng)
    qdot = rng.uniform(-1.5, 1.5, arm.n)
    dyn = arm.dynamics(q, qdot)
    kin = offset_point(dyn.p_0N, dyn.R_0N, dyn.J_0N, dyn.Jdot_qdot_0N, qdot, P_TOOL_N)
    step = 1e-5
    rate_0 = (world_twist(arm, q + step * qdot, qdot) - world_twist(arm, q - step * qdot, qdot)) / (
        2 * step
    )
    R = dyn.R_0N
    expected_tool = np.concatenate([R.T @ rate_0[:3], R.T @ rate_0[3:]])
    np.testing.assert_allclose(kin.Jdot_qdot_tool, expected_tool, atol=1e-6)


# --- operational-space inertia, dynamically consistent inverse, null space ------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_lambda_inverts_task_space_mobility(arm: Arm, seed: int) -> None:
    q = arm.random_configuration(np.random.default_rng(seed))
    J = tool_jacobian(arm, q)
    M = arm.robot.dynamics().M
    task = task_dynamics(M, J, TINY_DAMPING)
    np.testing.assert_allclose(J @ np.linalg.solve(M, J.T) @ task.Lambda, np.eye(6), atol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_jbar_is_a_generalised_inverse_of_j(arm: Arm, seed: int) -> None:
    q = arm.random_configuration(np.random.default_rng(seed))
    J = tool_jacobian(arm, q)
    task = task_dynamics(arm.robot.dynamics().M, J, TINY_DAMPING)
    np.testing.assert_allclose(J @ task.Jbar, np.eye(6), atol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_null_space_torque_gives_no_task_acceleration(arm7: Arm, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = arm7.random_configuration(rng)
    J = tool_jacobian(arm7, q)
    M = arm7.robot.dynamics().M
    task = task_dynamics(M, J, TINY_DAMPING)
    tau = rng.uniform(-50.0, 50.0, arm7.n)
    task_accel = J @ np.linalg.solve(M, task.null_T @ tau)
    unprojected_accel = J @ np.linalg.solve(M, tau)
    np.testing.assert_allclose(task_accel, 0.0, atol=1e-9 * np.linalg.norm(unprojected_accel))
    assert np.linalg.norm(task.null_T @ tau) > 1e-3  # the projector does not kill everything


def test_a_six_joint_arm_has_no_null_space_projector(ur10e: Arm) -> None:
    q = ur10e.random_configuration(np.random.default_rng(0))
    task = task_dynamics(ur10e.robot.dynamics().M, tool_jacobian(ur10e, q), TINY_DAMPING)
    assert task.null_T.shape == (0, 0)


def test_damped_inverse_stays_bounded_at_straight_elbow(ur10e: Arm) -> None:
    damping = ControlConfig().singular_damping
    bound = 1.0 / (2.0 * np.sqrt(damping))  # the peak of s / (s^2 + damping)
    for elbow in (1e-2, 1e-4, 0.0):
        q = UR10E_HOME.copy()
        q[2] = elbow
        dyn = ur10e.dynamics(q)
        task = task_dynamics(dyn.M, dyn.J_0N, damping)
        assert np.all(np.isfinite(task.Lambda)) and np.all(np.isfinite(task.Jbar))
        assert np.linalg.norm(task.Lambda, 2) <= bound * (1 + 1e-9)
    # the last pose is singular indeed: the exact inverse does not exist there
    assert np.linalg.svd(dyn.J_0N, compute_uv=False)[-1] < 1e-9


def test_damped_inverse_equals_exact_inverse_away_from_singularity(ur10e: Arm) -> None:
    dyn = ur10e.dynamics(UR10E_HOME)
    exact = np.linalg.inv(dyn.J_0N @ np.linalg.solve(dyn.M, dyn.J_0N.T))
    task = task_dynamics(dyn.M, dyn.J_0N, 1e-10)
    np.testing.assert_allclose(task.Lambda, exact, rtol=1e-6, atol=1e-6 * np.abs(exact).max())


def test_default_damping_changes_lambda_little_at_home(ur10e: Arm) -> None:
    dyn = ur10e.dynamics(UR10E_HOME)
    exact = np.linalg.inv(dyn.J_0N @ np.linalg.solve(dyn.M, dyn.J_0N.T))
    damped = task_dynamics(dyn.M, dyn.J_0N, ControlConfig().singular_damping).Lambda
    assert np.linalg.norm(damped - exact, 2) <= 0.05 * np.linalg.norm(exact, 2)


# --- Coriolis and gravity in operational space -------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_operational_bias_maps_back_to_gravity_at_rest(ur10e: Arm, seed: int) -> None:
    q = ur10e.random_configuration(np.random.default_rng(seed))
    dyn = ur10e.dynamics(q)
    task = task_dynamics(dyn.M, dyn.J_0N, TINY_DAMPING)
    mu_p = operational_bias(task.Jbar, task.Lambda, dyn.bias_q, dyn.Jdot_qdot_0N)
    np.testing.assert_allclose(dyn.J_0N.T @ mu_p, ur10e.data.qfrc_bias, atol=1e-6)
    assert np.linalg.norm(ur10e.data.qfrc_bias) > 1.0  # gravity does load the arm


@pytest.mark.parametrize("seed", SEEDS)
def test_operational_space_dynamics_reproduce_joint_dynamics(ur10e: Arm, seed: int) -> None:
    """``J^T (Lambda xddot + mu + p) = M qddot + C + g`` with ``xddot = J qddot + Jdot qdot``."""
    rng = np.random.default_rng(seed)
    q = ur10e.random_configuration(rng)
    qdot, qddot = rng.uniform(-1.5, 1.5, ur10e.n), rng.uniform(-3.0, 3.0, ur10e.n)
    dyn = ur10e.dynamics(q, qdot)
    task = task_dynamics(dyn.M, dyn.J_0N, TINY_DAMPING)
    mu_p = operational_bias(task.Jbar, task.Lambda, dyn.bias_q, dyn.Jdot_qdot_0N)
    xddot = dyn.J_0N @ qddot + dyn.Jdot_qdot_0N
    tau = dyn.J_0N.T @ (task.Lambda @ xddot + mu_p)
    np.testing.assert_allclose(tau, dyn.M @ qddot + ur10e.data.qfrc_bias, atol=1e-6)


@pytest.mark.parametrize("joints", [6, 7])
def test_least_norm_solution_solves_and_lies_in_the_row_space(joints: int) -> None:
    """J x = v, and x has no part in J's null space: it is the least-norm solution, the one
    NumPy's SVD least squares gives."""
    rng = np.random.default_rng(joints)
    J, v = rng.normal(size=(6, joints)), rng.normal(size=6)
    x = least_norm_solution(J, v)
    np.testing.assert_allclose(J @ x, v, atol=1e-10)
    null_space = np.linalg.svd(J)[2][6:]  # the rows of V^T beyond J's rank
    np.testing.assert_allclose(null_space @ x, 0.0, atol=1e-10)
    np.testing.assert_allclose(x, np.linalg.lstsq(J, v, rcond=None)[0], atol=1e-10)


def test_least_norm_solution_refuses_a_jacobian_that_lost_rank() -> None:
    J = np.zeros((6, 6))
    J[:5, :5] = np.eye(5)  # the sixth row all zero: J J^T is singular
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        least_norm_solution(J, np.ones(6))
