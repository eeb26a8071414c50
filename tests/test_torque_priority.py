"""The prioritised torque (``control.torque_priority``): the posture gives way first, then the
motion along the surface, never the normal force and the pad's tilt; the torques stay within
their limits, and the raster slows while the motion is scaled down."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cabclean.arm.mjcf import ArmIndex
from cabclean.config import ControlConfig, SafetyConfig, ToolConfig
from cabclean.control.hybrid import (
    SIGMA_MOTION,
    AxisGains,
    HybridController,
    MotionTarget,
    hybrid_law,
    prioritised_torque,
)
from cabclean.control.tool import ToolModel
from cabclean.planning.raster import plan_for_task
from cabclean.planning.supervisor import (
    TORQUE_SLOW_HOLD_S,
    TORQUE_SLOW_RATE,
    Phase,
    Supervisor,
)
from cabclean.robot import ArmDynamics, RobotState
from cabclean.sim.arm import MujocoArm
from tests.test_supervisor import ARM, PAD_M, PRIOR, TASK, _observation

UR10E = Path(__file__).resolve().parents[1] / "src/cabclean/arm/robots/ur10e.xml"
FORCE_N = 20.0
GAINS = ControlConfig(
    position_ki=0.0, force_ki=0.0, moment_ki=0.0, singular_damping=1e-12, torque_priority=True
)


def test_the_motion_part_is_scaled_to_the_binding_joints_limit_and_the_kept_part_whole() -> None:
    kept, motion = np.array([5.0, -3.0, 1.0]), np.array([10.0, 4.0, -2.0])
    posture = np.array([0.0, 1.0, 0.0])
    limit = np.array([10.0, 10.0, 10.0])
    tau, motion_scale = prioritised_torque(kept, motion, posture, limit)
    # joint 0 binds: 5 + s 10 = 10; the posture is dropped, as kept + motion alone is over
    assert motion_scale == pytest.approx(0.5)
    np.testing.assert_allclose(tau, [10.0, -1.0, 0.0])


def test_the_posture_gives_way_before_the_motion() -> None:
    kept, motion = np.array([2.0, 0.0]), np.array([4.0, 1.0])
    posture = np.array([8.0, -2.0])
    tau, motion_scale = prioritised_torque(kept, motion, posture, np.array([10.0, 10.0]))
    assert motion_scale == 1.0
    np.testing.assert_allclose(tau, [10.0, 0.0])  # 6 + s 8 = 10: s = 0.5


def test_a_kept_part_over_its_limit_gives_up_all_the_motion_that_pushes_it_further() -> None:
    tau, motion_scale = prioritised_torque(
        np.array([12.0, 0.0]), np.array([1.0, 3.0]), np.zeros(2), np.array([10.0, 10.0])
    )
    assert motion_scale == 0.0
    np.testing.assert_allclose(tau, [12.0, 0.0])  # the law clips what is left (saturated)


def _diagonal_law(wrench_S: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, bool, float]:
    """The law on six joints that are S's tool axes themselves, with unit inertia, at rest and
    with no bias: its torques are the commanded wrench about S, axis by axis (Lambda = I)."""
    g = ControlConfig(position_ki=0.0, force_ki=0.0, moment_ki=0.0)
    gains = AxisGains.hybrid(g, 0.001)
    zero3, zero6, eye6 = np.zeros(3), np.zeros(6), np.eye(6)
    return hybrid_law(
        zero3, np.eye(3), eye6, zero6, zero6, eye6, zero6, zero6, zero6,
        np.array([0.02, 0.005, 0.0]), zero3, zero3, np.eye(3), True, wrench_S, FORCE_N,
        np.zeros(2), *gains, np.zeros(6), True, g.position_kd, 1e-12, zero6, 0.0, 0.0,
        limits, True,
    )  # fmt: skip


def test_the_normal_force_and_tilt_are_kept_while_the_tangential_wrench_is_scaled() -> None:
    """A tangential error of 2 cm asks kp 0.02 = 32 N along x (and 8 N along y); with 10 N at
    joint x the motion axes scale by 10/32, and the normal force (the set point and the force
    loop: 20 + 0.3 (20 - 18) N) and the moments stay as asked."""
    wrench_S = np.array([0.0, 0.0, 18.0, 0.01, -0.02, 0.0])
    tau_free, saturated_free, scale_free = _diagonal_law(wrench_S, np.full(6, 1e6))
    g = ControlConfig()
    assert (saturated_free, scale_free) == (False, 1.0)
    np.testing.assert_allclose(
        tau_free, [32.0, 8.0, FORCE_N + g.force_kp * 2.0, -g.moment_kp * 0.01,
                   g.moment_kp * 0.02, 0.0], rtol=1e-9, atol=1e-9,
    )  # fmt: skip
    limits = np.array([10.0, 10.0, 40.0, 10.0, 10.0, 10.0])
    tau, saturated, scale = _diagonal_law(wrench_S, limits)
    assert not saturated
    assert scale == pytest.approx(10.0 / 32.0)
    np.testing.assert_allclose(tau[2:5], tau_free[2:5])  # the normal force, the moments
    np.testing.assert_allclose(tau[[0, 1, 5]], scale * tau_free[[0, 1, 5]])
    assert np.all(np.abs(tau) <= limits)


def _ur10e_at_rest(seed: int) -> tuple[RobotState, ArmDynamics]:
    model = mujoco.MjModel.from_xml_path(str(UR10E))
    data = mujoco.MjData(model)
    q = np.array([0.3, -1.2, 1.4, -1.6, -1.5, 0.2])
    q += np.random.default_rng(seed).uniform(-0.3, 0.3, 6)
    data.qpos[:6] = q
    mujoco.mj_forward(model, data)
    dyn = MujocoArm(model, data, ArmIndex.from_model(model, "flange")).dynamics()
    return RobotState(0.0, q, np.zeros(6), np.zeros(6)), dyn


@pytest.mark.parametrize("seed", range(3))
def test_on_a_coupled_arm_only_the_motion_axes_acceleration_is_given_up(seed) -> None:
    """At rest, with the target at S, the torques are the kept part alone (bias, force and
    moment loops); with S 5 cm off, the motion loops add theirs. One joint limited halfway
    between the two scales the motion part by the closed-form fraction s, and what is given up,
    ``(1 - s)`` of the motion part, accelerates S (``J M^-1``) along the motion axes alone."""
    state, dyn = _ur10e_at_rest(seed)
    tool = ToolModel.from_config(ToolConfig())
    free = HybridController(GAINS, tool, np.full(6, 1e6), state.q_rad, 0.001)
    kin = free.contact_kinematics(state, dyn, FORCE_N)
    wrench_S = np.array([0.0, 0.0, 19.0, 0.1, 0.1, 0.0])
    at_S = MotionTarget(kin.p_0, np.zeros(3), np.zeros(3), kin.R_0)
    tau_kept = free.torque(state, dyn, kin, at_S, wrench_S, FORCE_N).tau_nm
    off = at_S._replace(p_0=kin.p_0 + kin.R_0 @ np.array([0.05, -0.03, 0.0]))
    tau_free = free.torque(state, dyn, kin, off, wrench_S, FORCE_N).tau_nm
    motion = tau_free - tau_kept
    pushing = np.where(np.abs(tau_free) > np.abs(tau_kept), np.abs(motion), 0.0)
    j = int(np.argmax(pushing))
    limits = np.full(6, 1e6)
    limits[j] = 0.5 * (abs(tau_kept[j]) + abs(tau_free[j]))
    held = HybridController(GAINS, tool, limits, state.q_rad, 0.001)
    output = held.torque(state, dyn, kin, off, wrench_S, FORCE_N)
    s = (np.sign(tau_free[j]) * limits[j] - tau_kept[j]) / motion[j]
    assert 0.0 < s < 1.0
    assert held.motion_scale == pytest.approx(s)
    assert not output.saturated
    assert np.all(np.abs(output.tau_nm) <= limits)
    to_S = kin.J_tool @ np.linalg.inv(dyn.M)
    given_up = to_S @ (tau_free - output.tau_nm)
    np.testing.assert_allclose(given_up, (1.0 - s) * (to_S @ motion), rtol=1e-6, atol=1e-9)
    force_axes = SIGMA_MOTION == 0.0
    assert np.max(np.abs(given_up[force_axes])) < 1e-6 * np.max(np.abs(given_up))


def test_nothing_changes_when_no_torque_passes_its_limit() -> None:
    state, dyn = _ur10e_at_rest(0)
    tool = ToolModel.from_config(ToolConfig())
    plain = HybridController(GAINS.model_copy(update={"torque_priority": False}), tool,
                             np.full(6, 1e6), state.q_rad, 0.001)  # fmt: skip
    prioritised = HybridController(GAINS, tool, np.full(6, 1e6), state.q_rad, 0.001)
    kin = plain.contact_kinematics(state, dyn, FORCE_N)
    target = MotionTarget(kin.p_0, np.zeros(3), np.zeros(3), kin.R_0)
    wrench_S = np.array([0.0, 0.0, 19.0, 0.1, 0.1, 0.0])
    a = plain.torque(state, dyn, kin, target, wrench_S, FORCE_N).tau_nm
    b = prioritised.torque(state, dyn, kin, target, wrench_S, FORCE_N).tau_nm
    assert np.array_equal(a, b)
    assert prioritised.motion_scale == 1.0


def test_a_scaled_motion_slows_the_raster_to_its_rate_and_it_recovers_after_the_hold() -> None:
    supervisor = Supervisor(PRIOR, plan_for_task(TASK, 0.1), TASK, SafetyConfig(), ARM, PAD_M)
    p_0 = np.array([0.0, 0.45, 1.15])
    t, force = 0.0, 0.0
    while supervisor.phase != Phase.SWEEP:
        command = supervisor.step(_observation(t, force, p_0))
        if command.phase in (Phase.APPROACH, Phase.CONTACT) and t > 1.0:
            force = min(force + 0.2, TASK.force_n)
        t += 0.001
    for _ in range(1000):  # 1 s scaled
        supervisor.step(_observation(t, TASK.force_n, p_0)._replace(motion_scale=0.8))
        t += 0.001
    assert supervisor.clock.rate == pytest.approx(TORQUE_SLOW_RATE)
    for _ in range(round((TORQUE_SLOW_HOLD_S + 1.0) / 0.001)):
        supervisor.step(_observation(t, TASK.force_n, p_0))
        t += 0.001
    assert supervisor.clock.rate == pytest.approx(1.0)
